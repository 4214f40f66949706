//! The trainable network: the spec's fixed architecture (SEMANTICS.md sections 4-7) with f32
//! master parameters, sizes configurable within what the format stores.
//!
//! Conventions trained under (and exported with): `grid_mode` uniform_hash, `warp` bound
//! (the asset's `warp_bound` is the largest |coordinate| of its bbox, so the whole box lies in
//! the hashed cube), `weight_layout` readme, `feature_activation` none, `dir_encoding`
//! sin3cos3, `color_mode` additive with `split_diffuse_vdep` true: the defaults, so the asset
//! renders through the engine with `Conventions::default()`.

use glam::Vec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use nerf_asset::corners::{prefetch, CornerLanes, GridLevel, LANES};
use nerf_asset_core::reference::warp;
use nerf_asset_core::{GridMode, Warp};

use crate::error::FitError;
use crate::kernels::add_scaled;

/// Largest MLP width the trainer accepts (it bounds the per-chunk activations).
pub const MAX_WIDTH: usize = 128;

/// The sizes of a network; every one is stored in the asset.
#[derive(Debug, Clone, PartialEq)]
pub struct NetShape {
    pub levels: usize,
    /// Rows per level (`T`); a power of two.
    pub table_size: usize,
    /// Features per row (`F`).
    pub features: usize,
    /// Per-level resolutions `hash_grid_res`.
    pub res: Vec<u32>,
    /// Output widths of the spatial layers; the last is 4 + the number of features.
    pub spatial_widths: Vec<usize>,
    /// Output widths of the view-dependent layers; the last is 4.
    pub vdep_widths: Vec<usize>,
    pub viewdir_pos_freq: usize,
}

/// Named shapes: `small` (fast, for CI and previews) and `default` (the spec's sizes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    Small,
    Default,
}

impl std::str::FromStr for Preset {
    type Err = FitError;
    fn from_str(s: &str) -> Result<Self, FitError> {
        match s {
            "small" => Ok(Preset::Small),
            "default" => Ok(Preset::Default),
            _ => Err(FitError::Options(format!(
                "unknown preset {s:?} (expected small or default)"
            ))),
        }
    }
}

impl Preset {
    pub fn shape(self) -> NetShape {
        match self {
            Preset::Default => NetShape::spec_default(),
            Preset::Small => NetShape::small(),
        }
    }
}

/// Resolutions growing geometrically from `coarse` to `fine` over `levels`.
pub fn geometric_res(levels: usize, coarse: f32, fine: f32) -> Vec<u32> {
    if levels == 1 {
        return vec![coarse.round() as u32];
    }
    let b = (fine / coarse).powf(1.0 / (levels - 1) as f32);
    (0..levels)
        .map(|l| (coarse * b.powi(l as i32)).round().max(1.0) as u32)
        .collect()
}

impl NetShape {
    /// The spec's default sizes: [8, 524288, 4], resolutions 80..1186, 32 -> 24 -> 16 and
    /// 36 -> 24 -> 24 -> 4, 4 direction frequencies.
    pub fn spec_default() -> NetShape {
        NetShape {
            levels: 8,
            table_size: 1 << 19,
            features: 4,
            res: vec![80, 117, 172, 254, 373, 549, 807, 1186],
            spatial_widths: vec![24, 16],
            vdep_widths: vec![24, 24, 4],
            viewdir_pos_freq: 4,
        }
    }

    /// A quarter of the resolution range and 1/16 of the table: 8 levels of 2^15 rows,
    /// resolutions 16..384, the spec's MLP widths (so the view-dependent input stays 36).
    pub fn small() -> NetShape {
        NetShape {
            levels: 8,
            table_size: 1 << 15,
            features: 4,
            res: geometric_res(8, 16.0, 384.0),
            spatial_widths: vec![24, 16],
            vdep_widths: vec![24, 24, 4],
            viewdir_pos_freq: 4,
        }
    }

    pub fn encoded_len(&self) -> usize {
        self.levels * self.features
    }

    pub fn spatial_out(&self) -> usize {
        *self.spatial_widths.last().unwrap_or(&0)
    }

    pub fn vdep_in(&self) -> usize {
        self.spatial_out().saturating_sub(4) + 6 * self.viewdir_pos_freq
    }

    /// (n_in, n_out) of every spatial layer.
    pub fn spatial_dims(&self) -> Vec<(usize, usize)> {
        dims(self.encoded_len(), &self.spatial_widths)
    }

    /// (n_in, n_out) of every view-dependent layer.
    pub fn vdep_dims(&self) -> Vec<(usize, usize)> {
        dims(self.vdep_in(), &self.vdep_widths)
    }

    /// Checks the shape against what the format stores (SEMANTICS.md sections 1 and 3) and
    /// what the kernels handle.
    pub fn validate(&self) -> Result<(), FitError> {
        let bad = |m: String| Err(FitError::Options(m));
        if self.levels == 0 || self.res.len() != self.levels {
            return bad(format!(
                "{} resolutions for {} levels",
                self.res.len(),
                self.levels
            ));
        }
        if !self.table_size.is_power_of_two() || self.table_size > 1 << 24 {
            return bad(format!(
                "table size {} is not a power of two <= 2^24",
                self.table_size
            ));
        }
        if self.features == 0 || self.levels * self.table_size * self.features > 1 << 28 {
            return bad("the hash grid exceeds 2^28 values".into());
        }
        if self.res.iter().any(|&r| !(1..=1 << 24).contains(&r)) {
            return bad("a resolution outside [1, 2^24]".into());
        }
        if self.viewdir_pos_freq > 64 {
            return bad("viewdir_pos_freq above 64".into());
        }
        for (name, widths) in [
            ("spatial", &self.spatial_widths),
            ("vdep", &self.vdep_widths),
        ] {
            if widths.is_empty() || widths.len() > 64 {
                return bad(format!("{name}: layer count outside [1, 64]"));
            }
        }
        if self.spatial_out() < 4 || *self.vdep_widths.last().unwrap() != 4 {
            return bad("the spatial MLP must output >= 4 values and the vdep MLP 4".into());
        }
        for (i, o) in self.spatial_dims().into_iter().chain(self.vdep_dims()) {
            if i % 4 != 0 || o % 4 != 0 || i > MAX_WIDTH || o > MAX_WIDTH {
                return bad(format!(
                    "layer {i} -> {o}: widths must be multiples of 4 up to {MAX_WIDTH}"
                ));
            }
        }
        Ok(())
    }
}

fn dims(n_in: usize, widths: &[usize]) -> Vec<(usize, usize)> {
    let mut prev = n_in;
    widths
        .iter()
        .map(|&w| {
            let d = (prev, w);
            prev = w;
            d
        })
        .collect()
}

/// One dense layer, logical row-major `w[i * n_out + o]` (row = input, SEMANTICS.md section 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    pub n_in: usize,
    pub n_out: usize,
    pub w: Vec<f32>,
    pub b: Vec<f32>,
}

impl Dense {
    /// He-uniform weights (the layers feed ReLUs), zero bias.
    fn init(n_in: usize, n_out: usize, rng: &mut ChaCha8Rng) -> Dense {
        let a = (6.0 / n_in as f32).sqrt();
        Dense {
            n_in,
            n_out,
            w: (0..n_in * n_out).map(|_| rng.gen_range(-a..a)).collect(),
            b: vec![0.0; n_out],
        }
    }

    pub fn params(&self) -> usize {
        self.w.len() + self.b.len()
    }
}

/// The raw vdep logit of a frozen (unlit) view-dependent MLP: `sigmoid(-12) ~ 6e-6`, so the
/// sample colour is the diffuse colour within 1/65000.
pub const FROZEN_VDEP_LOGIT: f32 = -12.0;

/// The trainable network with its f32 master parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    pub shape: NetShape,
    /// `[level][row][feature]`, the layout of the asset's `hash_grid`.
    pub table: Vec<f32>,
    pub spatial: Vec<Dense>,
    pub vdep: Vec<Dense>,
    /// Unlit: the view-dependent MLP is all-zero weights with output bias
    /// [`FROZEN_VDEP_LOGIT`] and is not trained, so it contributes a constant ~0.
    pub vdep_frozen: bool,
    /// The position warp `u = (p / warp_bound + 1) / 2` (SEMANTICS.md section 4, `bound`).
    pub warp_bound: f32,
}

impl Network {
    /// Seeded initialisation: table uniform in +-1e-4 (instant-ngp), He-uniform layers.
    pub fn new(
        shape: NetShape,
        warp_bound: f32,
        vdep_frozen: bool,
        seed: u64,
    ) -> Result<Network, FitError> {
        shape.validate()?;
        if !(warp_bound.is_finite() && warp_bound > 0.0) {
            return Err(FitError::Options(format!(
                "warp_bound {warp_bound} is not positive"
            )));
        }
        let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
        let n = shape.levels * shape.table_size * shape.features;
        let table = (0..n).map(|_| rng.gen_range(-1e-4..1e-4)).collect();
        let spatial = shape
            .spatial_dims()
            .into_iter()
            .map(|(i, o)| Dense::init(i, o, &mut rng))
            .collect();
        let mut vdep: Vec<Dense> = shape
            .vdep_dims()
            .into_iter()
            .map(|(i, o)| Dense::init(i, o, &mut rng))
            .collect();
        if vdep_frozen {
            for l in &mut vdep {
                l.w.iter_mut().for_each(|w| *w = 0.0);
            }
            let last = vdep.last_mut().expect("validated: >= 1 layer");
            last.b = vec![FROZEN_VDEP_LOGIT; last.n_out];
        }
        Ok(Network {
            shape,
            table,
            spatial,
            vdep,
            vdep_frozen,
            warp_bound,
        })
    }

    /// Number of MLP parameters (weights and biases of both MLPs).
    pub fn mlp_params(&self) -> usize {
        self.spatial
            .iter()
            .chain(&self.vdep)
            .map(Dense::params)
            .sum()
    }

    /// The warped, clamped unit-cube position of `p`.
    #[inline]
    pub fn unit(&self, p: Vec3) -> Vec3 {
        warp(Warp::Bound, p, self.warp_bound, Vec3::ZERO, Vec3::ONE)
    }
}

impl Network {
    /// The encodings of many points (point `i`'s `e[l * F + k]` at `out[i * levels * F + l * F
    /// + k]`), level by level: a level's rows are one slice of the table, so its gathers stay
    /// within fewer pages (TLB entries) and cache lines than a point's 8 levels would. Each
    /// level takes the points [`LANES`] at a time through the CPU encoder's corner kernel,
    /// prefetching a batch's rows before blending them: `e[l * F + k]` is the sum over the corners
    /// b = 0..8, in order, of `weight_b * row_b[k]` (SEMANTICS.md section 4, `uniform_hash`).
    pub fn encode_many(&self, points: &[Vec3], out: &mut [f32]) {
        let f = self.shape.features;
        let t = self.shape.table_size;
        let e_len = self.shape.encoded_len();
        let units: Vec<Vec3> = points.iter().map(|&p| self.unit(p)).collect();
        let mut lanes = CornerLanes::new();
        for l in 0..self.shape.levels {
            let level = self.grid_level(l);
            let table = &self.table[l * t * f..(l + 1) * t * f];
            for (block, us) in units.chunks(LANES).enumerate() {
                lanes.compute(&level, us);
                if level.worth_prefetching() {
                    for s in 0..us.len() {
                        for b in 0..8 {
                            prefetch(table, lanes.row(s, b) as usize * f);
                        }
                    }
                }
                for s in 0..us.len() {
                    let i = block * LANES + s;
                    let e = &mut out[i * e_len + l * f..i * e_len + (l + 1) * f];
                    e.iter_mut().for_each(|x| *x = 0.0);
                    for b in 0..8 {
                        let r = lanes.row(s, b) as usize;
                        add_scaled(e, lanes.weight(s, b), &table[r * f..(r + 1) * f]);
                    }
                }
            }
        }
    }

    /// Level `l` for the CPU encoder's corner kernel (the trainer's grid mode, f32 rows).
    pub fn grid_level(&self, l: usize) -> GridLevel {
        GridLevel::new(
            GridMode::UniformHash,
            self.shape.res[l],
            self.shape.table_size as u32,
            (self.shape.features * std::mem::size_of::<f32>()) as u64,
        )
    }
}

/// The view-direction encoding of SEMANTICS.md section 6 (`sin3cos3`, no pi) of a unit `d`.
#[inline]
pub fn encode_dir(d: Vec3, freqs: usize, out: &mut [f32]) {
    nerf_asset_core::reference::encode_direction(
        d,
        freqs,
        nerf_asset_core::DirEncoding::Sin3cos3,
        false,
        out,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_storable_and_default_is_the_spec() {
        for p in [Preset::Small, Preset::Default] {
            p.shape().validate().unwrap();
        }
        let d = NetShape::spec_default();
        assert_eq!(d.spatial_dims(), vec![(32, 24), (24, 16)]);
        assert_eq!(d.vdep_dims(), vec![(36, 24), (24, 24), (24, 4)]);
        let mut bad = NetShape::small();
        bad.spatial_widths = vec![22, 16];
        assert!(bad.validate().is_err());
        bad = NetShape::small();
        bad.table_size = 1000;
        assert!(bad.validate().is_err());
    }

    #[test]
    fn encode_many_is_the_reference_encoding() {
        use nerf_asset_core::reference::{corner_vertex, corner_weight, hash_vertex, level_coords};
        let mut n = Network::new(NetShape::small(), 1.0, false, 3).unwrap();
        n.table
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = ((i * 7919) % 1000) as f32 / 500.0 - 1.0);
        // More than one batch of lanes, and a partial last one.
        let points: Vec<Vec3> = (0..150)
            .map(|i| {
                let t = i as f32 / 150.0;
                Vec3::new((t * 31.0).sin(), (t * 17.0).cos(), 2.0 * t - 1.0)
            })
            .collect();
        let (f, t, e_len) = (n.shape.features, n.shape.table_size, n.shape.encoded_len());
        let mut out = vec![f32::NAN; points.len() * e_len];
        n.encode_many(&points, &mut out);
        for (i, &p) in points.iter().enumerate() {
            let u = n.unit(p);
            for l in 0..n.shape.levels {
                let (c, w) = level_coords(GridMode::UniformHash, u, n.shape.res[l]);
                let mut want = vec![0.0f32; f];
                for b in 0..8 {
                    let r = l * t + hash_vertex(corner_vertex(c, b), t as u32) as usize;
                    let row = &n.table[r * f..(r + 1) * f];
                    for (e, &x) in want.iter_mut().zip(row) {
                        *e += corner_weight(w, b) * x;
                    }
                }
                let got = &out[i * e_len + l * f..i * e_len + (l + 1) * f];
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(got), bits(&want), "point {i} level {l}");
            }
        }
    }

    #[test]
    fn frozen_vdep_is_a_constant() {
        let n = Network::new(NetShape::small(), 1.0, true, 3).unwrap();
        assert!(n.vdep.iter().all(|l| l.w.iter().all(|&w| w == 0.0)));
        assert_eq!(n.vdep.last().unwrap().b, vec![FROZEN_VDEP_LOGIT; 4]);
        let m = Network::new(NetShape::small(), 1.0, true, 3).unwrap();
        assert_eq!(n, m, "seeded initialisation is deterministic");
    }
}
