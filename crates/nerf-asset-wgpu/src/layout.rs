//! Host-side mirrors of the WGSL uniform structs and the packing of model data into words.
//!
//! The table is f16 packed two per u32 word (decoded with `unpack2x16float`, so no
//! `shader-f16` feature is needed); the u8 grids are packed four per word (a 512^3 density
//! grid is exactly 128 MiB, the default binding limit).

use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use nerf_asset_core::{
    reference, ColorMode, DirEncoding, FeatureActivation, GridAlign, GridMode, GridOrder, Model,
    Warp,
};

/// Mirror of `struct Params` in nerf.wgsl (per model).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct ModelParams {
    pub levels: u32,
    pub table_size: u32,
    pub features: u32,
    pub table_pow2: u32,
    pub grid_mode: u32,
    pub warp: u32,
    pub feature_act: u32,
    pub dir_enc: u32,
    pub dir_pi: u32,
    pub color_mode: u32,
    pub grid_order: u32,
    pub grid_align: u32,
    pub n_spatial: u32,
    pub n_vdep: u32,
    pub n_feat: u32,
    pub freqs: u32,
    pub split: u32,
    pub q_tau: u32,
    pub spatial_out: u32,
    pub vdep_out: u32,
    pub dens_shape: [u32; 4],
    pub dist_shape: [u32; 4],
    pub bbox_min: [f32; 4],
    pub bbox_max: [f32; 4],
    pub scal: [f32; 4],
    /// Skip blocks (nerf-asset-core `blocks`): xyz blocks per axis, w the word offset of
    /// their bits in the distance-grid buffer. `Wgpu::prepare` always sets them; a host that
    /// leaves them zero (the browser page) must not set `FLAG_BLOCK_SKIP`.
    pub blocks: [u32; 4],
}

/// Mirror of `struct Job` in nerf.wgsl (per dispatch).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct JobParams {
    pub count: u32,
    pub offset: u32,
    pub level: u32,
    pub flags: u32,
    pub width: u32,
    pub height: u32,
    pub spp_side: u32,
    pub aux: u32,
    pub shape: [u32; 4],
    pub eye: [f32; 4],
    pub forward: [f32; 4],
    pub right: [f32; 4],
    pub up: [f32; 4],
    pub background: [f32; 4],
    pub tone: [f32; 4],
}

fn v4(v: Vec3, w: f32) -> [f32; 4] {
    [v.x, v.y, v.z, w]
}

fn shape4(s: [usize; 3]) -> [u32; 4] {
    [s[0] as u32, s[1] as u32, s[2] as u32, 0]
}

/// The codes of the `Params` enum fields and `Job.flags` shared with nerf.wgsl (substituted
/// into the shader by [`wgsl_constants`]; no number is written twice).
pub mod codes {
    pub const GRID_MODE_UNIFORM_HASH: u32 = 0;
    pub const GRID_MODE_TCNN: u32 = 1;
    pub const WARP_BOUND: u32 = 0;
    pub const WARP_BBOX: u32 = 1;
    pub const FEATURE_ACT_NONE: u32 = 0;
    pub const FEATURE_ACT_SIGMOID: u32 = 1;
    pub const DIR_ENC_SIN3COS3: u32 = 0;
    pub const DIR_ENC_INTERLEAVED: u32 = 1;
    pub const COLOR_MODE_ADDITIVE: u32 = 0;
    pub const COLOR_MODE_LOGIT_SUM: u32 = 1;
    pub const COLOR_MODE_DEFERRED: u32 = 2;
    pub const GRID_ORDER_C: u32 = 0;
    pub const GRID_ORDER_F: u32 = 1;
    pub const GRID_ALIGN_NODE: u32 = 0;
    pub const GRID_ALIGN_CELL: u32 = 1;
    pub const FLAG_DISTANCE_SKIP: u32 = 1;
    pub const FLAG_OCCUPANCY_SKIP: u32 = 2;
    /// Empty skip blocks answer the march's occupancy test (needs `Params.blocks`).
    pub const FLAG_BLOCK_SKIP: u32 = 4;
    /// Density cells per skip-block side (nerf-asset-core `blocks::BLOCK`).
    pub const SKIP_BLOCK: u32 = nerf_asset_core::blocks::BLOCK as u32;

    /// Every code by its WGSL name.
    pub const ALL: &[(&str, u32)] = &[
        ("GRID_MODE_UNIFORM_HASH", GRID_MODE_UNIFORM_HASH),
        ("GRID_MODE_TCNN", GRID_MODE_TCNN),
        ("WARP_BOUND", WARP_BOUND),
        ("WARP_BBOX", WARP_BBOX),
        ("FEATURE_ACT_NONE", FEATURE_ACT_NONE),
        ("FEATURE_ACT_SIGMOID", FEATURE_ACT_SIGMOID),
        ("DIR_ENC_SIN3COS3", DIR_ENC_SIN3COS3),
        ("DIR_ENC_INTERLEAVED", DIR_ENC_INTERLEAVED),
        ("COLOR_MODE_ADDITIVE", COLOR_MODE_ADDITIVE),
        ("COLOR_MODE_LOGIT_SUM", COLOR_MODE_LOGIT_SUM),
        ("COLOR_MODE_DEFERRED", COLOR_MODE_DEFERRED),
        ("GRID_ORDER_C", GRID_ORDER_C),
        ("GRID_ORDER_F", GRID_ORDER_F),
        ("GRID_ALIGN_NODE", GRID_ALIGN_NODE),
        ("GRID_ALIGN_CELL", GRID_ALIGN_CELL),
        ("FLAG_DISTANCE_SKIP", FLAG_DISTANCE_SKIP),
        ("FLAG_OCCUPANCY_SKIP", FLAG_OCCUPANCY_SKIP),
        ("FLAG_BLOCK_SKIP", FLAG_BLOCK_SKIP),
        ("SKIP_BLOCK", SKIP_BLOCK),
    ];
}

/// WGSL `const` declarations of the hash primes (core's [`reference::HASH_PRIMES`]) and of
/// every [`codes`] entry.
pub fn wgsl_constants() -> String {
    let p = reference::HASH_PRIMES;
    let mut s = format!(
        "const PRIME_X: u32 = {}u;\nconst PRIME_Y: u32 = {}u;\nconst PRIME_Z: u32 = {}u;\n",
        p[0], p[1], p[2]
    );
    for (name, v) in codes::ALL {
        s += &format!("const {name}: u32 = {v}u;\n");
    }
    s
}

/// The `Params` words that encode conventions (the [`codes`] nerf.wgsl switches on).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConventionWords {
    pub grid_mode: u32,
    pub warp: u32,
    pub feature_act: u32,
    pub dir_enc: u32,
    pub dir_pi: u32,
    pub color_mode: u32,
    pub grid_order: u32,
    pub grid_align: u32,
}

impl ConventionWords {
    pub fn new(c: &nerf_asset_core::Conventions) -> ConventionWords {
        use codes::*;
        ConventionWords {
            grid_mode: match c.grid_mode {
                GridMode::UniformHash => GRID_MODE_UNIFORM_HASH,
                GridMode::Tcnn => GRID_MODE_TCNN,
            },
            warp: match c.warp {
                Warp::Bound => WARP_BOUND,
                Warp::Bbox => WARP_BBOX,
            },
            feature_act: match c.feature_activation {
                FeatureActivation::None => FEATURE_ACT_NONE,
                FeatureActivation::Sigmoid => FEATURE_ACT_SIGMOID,
            },
            dir_enc: match c.dir_encoding {
                DirEncoding::Sin3cos3 => DIR_ENC_SIN3COS3,
                DirEncoding::Interleaved => DIR_ENC_INTERLEAVED,
            },
            dir_pi: c.dir_pi as u32,
            color_mode: match c.color_mode {
                ColorMode::Additive => COLOR_MODE_ADDITIVE,
                ColorMode::LogitSum => COLOR_MODE_LOGIT_SUM,
                ColorMode::Deferred => COLOR_MODE_DEFERRED,
            },
            grid_order: match c.grid_order {
                GridOrder::C => GRID_ORDER_C,
                GridOrder::F => GRID_ORDER_F,
            },
            grid_align: match c.grid_align {
                GridAlign::Node => GRID_ALIGN_NODE,
                GridAlign::Cell => GRID_ALIGN_CELL,
            },
        }
    }

    /// The word of the `Params` field `name`, if it encodes a convention.
    pub fn get(&self, name: &str) -> Option<u32> {
        Some(match name {
            "grid_mode" => self.grid_mode,
            "warp" => self.warp,
            "feature_act" => self.feature_act,
            "dir_enc" => self.dir_enc,
            "dir_pi" => self.dir_pi,
            "color_mode" => self.color_mode,
            "grid_order" => self.grid_order,
            "grid_align" => self.grid_align,
            _ => return None,
        })
    }
}

impl ModelParams {
    pub fn new(m: &Model) -> ModelParams {
        let w = ConventionWords::new(&m.conventions);
        ModelParams {
            levels: m.levels as u32,
            table_size: m.table_size as u32,
            features: m.features as u32,
            table_pow2: (m.table_size as u32).is_power_of_two() as u32,
            grid_mode: w.grid_mode,
            warp: w.warp,
            feature_act: w.feature_act,
            dir_enc: w.dir_enc,
            dir_pi: w.dir_pi,
            color_mode: w.color_mode,
            grid_order: w.grid_order,
            grid_align: w.grid_align,
            n_spatial: m.spatial.len() as u32,
            n_vdep: m.vdep.len() as u32,
            n_feat: m.n_spatial_features as u32,
            freqs: m.viewdir_pos_freq as u32,
            split: m.split_diffuse_vdep as u32,
            q_tau: m.q_tau,
            spatial_out: m.spatial_outputs() as u32,
            vdep_out: m.vdep_outputs() as u32,
            dens_shape: shape4(m.density.shape),
            dist_shape: shape4(m.distance.shape),
            bbox_min: v4(m.bbox_min, m.warp_bound),
            bbox_max: v4(m.bbox_max, m.dt),
            scal: [m.distance.max, m.distance_spacing, m.density.max, 0.0],
            blocks: [0; 4],
        }
    }
}

/// f16 values two per word, element `e` in the low half when `e` is even.
pub fn pack_f16(table: &[half::f16]) -> Vec<u32> {
    table
        .chunks(2)
        .map(|c| c[0].to_bits() as u32 | (c.get(1).map_or(0, |h| h.to_bits() as u32) << 16))
        .collect()
}

/// u8 values four per word, little-endian within the word. At least one word.
pub fn pack_u8(data: &[u8]) -> Vec<u32> {
    let mut out: Vec<u32> = data
        .chunks(4)
        .map(|c| {
            let mut b = [0u8; 4];
            b[..c.len()].copy_from_slice(c);
            u32::from_le_bytes(b)
        })
        .collect();
    if out.is_empty() {
        out.push(0);
    }
    out
}

/// All layer weights and biases (spatial then vdep) in one array, plus the meta words:
/// `res[L]`, `dense[L]`, then per layer `n_in, n_out, w_off, b_off`.
pub fn pack_network(m: &Model) -> (Vec<f32>, Vec<u32>) {
    let mut weights = Vec::new();
    let mut meta: Vec<u32> = m.res.clone();
    meta.extend(m.res.iter().map(|&r| {
        reference::level_is_dense(m.conventions.grid_mode, r, m.table_size as u32) as u32
    }));
    for layer in m.spatial.iter().chain(m.vdep.iter()) {
        let w_off = weights.len() as u32;
        weights.extend_from_slice(&layer.w);
        let b_off = weights.len() as u32;
        weights.extend_from_slice(&layer.b);
        meta.extend([layer.n_in as u32, layer.n_out as u32, w_off, b_off]);
    }
    (weights, meta)
}

/// The widest private vector a model needs: encoding, every layer, the vdep input.
pub fn max_width(m: &Model) -> usize {
    let layers = m.spatial.iter().chain(m.vdep.iter());
    layers
        .flat_map(|l| [l.n_in, l.n_out])
        .chain([
            m.encoded_len(),
            m.n_spatial_features + 6 * m.viewdir_pos_freq,
        ])
        .max()
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_structs_are_16_byte_multiples() {
        assert_eq!(std::mem::size_of::<ModelParams>() % 16, 0);
        assert_eq!(std::mem::size_of::<ModelParams>(), 80 + 6 * 16);
        assert_eq!(std::mem::size_of::<JobParams>(), 48 + 6 * 16);
    }

    #[test]
    fn packing_is_little_endian_halves_and_bytes() {
        let t = [
            half::f16::from_f32(1.0),
            half::f16::from_f32(-2.0),
            half::f16::from_f32(0.5),
        ];
        let w = pack_f16(&t);
        assert_eq!(w, vec![0x3c00 | (0xc000 << 16), 0x3800]);
        assert_eq!(pack_u8(&[1, 2, 3, 4, 5]), vec![0x0403_0201, 5]);
        assert_eq!(pack_u8(&[]), vec![0]);
    }
}
