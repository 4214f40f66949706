//! Every **[convention]** of SEMANTICS.md as one serializable value.
//!
//! The JSON uses SEMANTICS.md's names and values verbatim
//! (`{"grid_mode": "tcnn", "weight_layout": "importer_transposed"}`); absent keys take the
//! defaults and unknown keys are an error, so a typo cannot silently select a default.

use serde::{Deserialize, Serialize};

pub use nerf_asset_format::WeightLayout;

/// Section 2: how `bbox_min_xzy` / `bbox_max_xzy` components are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BboxOrder {
    #[default]
    Xyz,
    Xzy,
}

/// Section 4: position warp into the unit cube.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Warp {
    #[default]
    Bound,
    Bbox,
}

/// Section 4: per-level vertex scaling and indexing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridMode {
    #[default]
    UniformHash,
    Tcnn,
}

/// Section 5: activation applied to the spatial features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureActivation {
    #[default]
    None,
    Sigmoid,
}

/// Section 6: order of the direction encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DirEncoding {
    #[default]
    Sin3cos3,
    Interleaved,
}

/// Section 7: how diffuse and view-dependent colour combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorMode {
    #[default]
    Additive,
    LogitSum,
    Deferred,
}

/// Section 8: element order of the u8 grids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridOrder {
    #[default]
    C,
    F,
}

/// Section 8: where grid nodes sit in the bbox.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridAlign {
    #[default]
    Node,
    Cell,
}

/// All conventions; `Conventions::default()` is SEMANTICS.md's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Conventions {
    pub bbox_order: BboxOrder,
    pub weight_layout: WeightLayout,
    pub warp: Warp,
    pub grid_mode: GridMode,
    pub feature_activation: FeatureActivation,
    pub dir_encoding: DirEncoding,
    pub dir_pi: bool,
    pub color_mode: ColorMode,
    pub grid_order: GridOrder,
    pub grid_align: GridAlign,
}

impl Conventions {
    /// Parses a Conventions JSON document (absent keys take defaults).
    pub fn from_json(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// Pretty JSON with every key, suitable for `--conventions FILE`.
    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(self).expect("Conventions serializes infallibly")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_uses_semantics_names_verbatim() {
        let c = Conventions::from_json(
            r#"{"grid_mode": "tcnn", "weight_layout": "importer_transposed"}"#,
        )
        .unwrap();
        assert_eq!(c.grid_mode, GridMode::Tcnn);
        assert_eq!(c.weight_layout, WeightLayout::ImporterTransposed);
        assert_eq!(c.warp, Warp::Bound);
        let all = Conventions {
            bbox_order: BboxOrder::Xzy,
            weight_layout: WeightLayout::Readme,
            warp: Warp::Bbox,
            grid_mode: GridMode::UniformHash,
            feature_activation: FeatureActivation::Sigmoid,
            dir_encoding: DirEncoding::Interleaved,
            dir_pi: true,
            color_mode: ColorMode::LogitSum,
            grid_order: GridOrder::F,
            grid_align: GridAlign::Cell,
        };
        let text = all.to_json_pretty();
        for needle in [
            "\"xzy\"",
            "\"bbox\"",
            "\"uniform_hash\"",
            "\"sigmoid\"",
            "\"interleaved\"",
            "\"logit_sum\"",
            "\"f\"",
            "\"cell\"",
            "\"readme\"",
        ] {
            assert!(text.contains(needle), "{needle} missing from {text}");
        }
        assert_eq!(Conventions::from_json(&text).unwrap(), all);
        assert_eq!(
            Conventions::from_json(r#"{"color_mode": "deferred"}"#)
                .unwrap()
                .color_mode,
            ColorMode::Deferred
        );
        assert_eq!(
            Conventions::from_json(r#"{"dir_encoding": "sin3cos3"}"#).unwrap(),
            Conventions::default()
        );
    }

    #[test]
    fn unknown_keys_and_values_are_errors() {
        assert!(Conventions::from_json(r#"{"grid_mod": "tcnn"}"#).is_err());
        assert!(Conventions::from_json(r#"{"grid_mode": "dense"}"#).is_err());
    }
}
