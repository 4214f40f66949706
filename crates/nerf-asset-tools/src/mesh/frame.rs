//! Frames for exported meshes (SEMANTICS.md section 2): the asset frame is Z-up, glTF is Y-up.

use std::fmt;
use std::str::FromStr;

/// The up axis of an exported OBJ/PLY file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Up {
    /// The asset frame as stored (Z-up).
    #[default]
    Z,
    /// Y-up: `(x, y, z) -> (x, z, -y)`, i.e. `Rx(-90deg)`, the rotation glTF applies.
    Y,
}

impl Up {
    /// Maps an asset-frame position into this frame.
    pub fn apply(self, p: [f32; 3]) -> [f32; 3] {
        match self {
            Up::Z => p,
            Up::Y => asset_to_gltf(p),
        }
    }
}

impl FromStr for Up {
    type Err = String;
    fn from_str(s: &str) -> Result<Up, String> {
        match s.to_ascii_lowercase().as_str() {
            "z" => Ok(Up::Z),
            "y" => Ok(Up::Y),
            other => Err(format!("unknown up axis {other:?}, expected z or y")),
        }
    }
}

impl fmt::Display for Up {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Up::Z => "z",
            Up::Y => "y",
        })
    }
}

/// SEMANTICS.md section 2: asset (x, y, z) -> glTF (x, z, -y), before the node transform.
pub fn asset_to_gltf([x, y, z]: [f32; 3]) -> [f32; 3] {
    [x, z, -y]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn y_up_is_rx_minus_90() {
        // Asset up (+Z) becomes glTF up (+Y); asset +Y (depth) becomes glTF -Z.
        assert_eq!(asset_to_gltf([0.0, 0.0, 1.0]), [0.0, 1.0, 0.0]);
        assert_eq!(asset_to_gltf([0.0, 1.0, 0.0]), [0.0, 0.0, -1.0]);
        assert_eq!(asset_to_gltf([1.0, 0.0, 0.0]), [1.0, 0.0, 0.0]);
        assert_eq!(Up::Z.apply([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0]);
        assert_eq!("Y".parse::<Up>(), Ok(Up::Y));
        assert!("x".parse::<Up>().is_err());
    }
}
