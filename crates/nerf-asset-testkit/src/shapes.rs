//! Deterministic in-memory assets for the backends' tests and benches (not a stable API):
//! a seeded random asset of any shapes, and a solid box whose density, colour and grids are
//! known in closed form.

use half::f16;
use nerf_asset_format::{mlp, Asset, Grid, Layer};
use rand::distributions::uniform::{SampleRange, SampleUniform};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The workspace's one seeded generator (ChaCha8, as everywhere else) with the two draws the
/// tests and benches use.
#[derive(Debug, Clone)]
pub struct Seeded(ChaCha8Rng);

impl Seeded {
    pub fn new(seed: u64) -> Seeded {
        Seeded(ChaCha8Rng::seed_from_u64(seed))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.0.gen::<f32>()
    }
    /// `rand`'s `gen_range` (its own rounding, not [`Seeded::uniform`]'s: the specs'
    /// assets were tuned on its stream).
    pub fn range<T: SampleUniform, R: SampleRange<T>>(&mut self, range: R) -> T {
        self.0.gen_range(range)
    }
}

/// Shapes of a random asset.
#[derive(Debug, Clone)]
pub struct Shapes {
    pub levels: usize,
    pub table_size: usize,
    pub features: usize,
    pub res: Vec<u32>,
    /// Spatial layer output sizes, the last one included (default `[24, 16]`).
    pub spatial: Vec<usize>,
    /// vdep layer output sizes, the last one included (default `[24, 24, 4]`).
    pub vdep: Vec<usize>,
    pub viewdir_pos_freq: usize,
    pub density_shape: [usize; 3],
    pub distance_shape: [usize; 3],
}

impl Shapes {
    /// The reference exporter's shapes except small grids (8 x 524288 x 4 table).
    pub fn full() -> Shapes {
        Shapes {
            levels: 8,
            table_size: 524_288,
            features: 4,
            res: nerf_asset_format::defaults::HASH_GRID_RES.to_vec(),
            spatial: vec![24, 16],
            vdep: vec![24, 24, 4],
            viewdir_pos_freq: 4,
            density_shape: [64, 64, 64],
            distance_shape: [32, 32, 32],
        }
    }

    /// A small asset with non-default shapes everywhere (6 levels of 2 features, 1000-entry
    /// table, 3 spatial layers with 8 features, 2 frequencies).
    pub fn small() -> Shapes {
        Shapes {
            levels: 6,
            table_size: 1000,
            features: 2,
            res: vec![4, 9, 23, 31, 40, 57],
            spatial: vec![16, 12, 12],
            vdep: vec![8, 4],
            viewdir_pos_freq: 2,
            density_shape: [9, 7, 5],
            distance_shape: [5, 6, 7],
        }
    }
}

/// A layer from logical row-major weights `W[i * n_out + o]`, stored in the readme layout.
pub fn layer(logical: &[f32], bias: Vec<f32>, n_in: usize, n_out: usize) -> Layer {
    Layer {
        weight: mlp::pack(mlp::WeightLayout::Readme, logical, n_in, n_out),
        weight_shape: vec![n_in as u64, n_out as u64],
        bias_shape: vec![n_out as u64],
        bias,
    }
}

/// Seeded random weights and table of `shapes`, noise grids with about half the nodes empty
/// ([`crate::specs::build_with_noise_grids`]).
pub fn random_asset(shapes: &Shapes, seed: u64) -> Asset {
    crate::specs::build_with_noise_grids(&crate::specs::Spec::from_shapes(shapes, seed))
}

/// The solid box of [`solid_box`]: occupied for warped `u` in `[BOX_LO, BOX_HI]^3`.
pub const BOX_LO: f32 = 0.3;
pub const BOX_HI: f32 = 0.7;
/// Slope of `s0` outside the box per unit of `u` (L1 distance).
pub const BOX_SLOPE: f32 = 400.0;
/// `s0` inside the box (sigma = e^15: one sample is opaque).
pub const BOX_S0: f32 = 15.0;
/// Constant vdep logit of every channel: `spec = sigmoid(-2)`.
pub const BOX_VDEP_LOGIT: f32 = -2.0;

/// Closed-form `s0` of the box at warped position `u`.
pub fn box_s0(u: glam::Vec3) -> f32 {
    box_s0_with_slope(u, BOX_SLOPE)
}

fn box_s0_with_slope(u: glam::Vec3, slope: f32) -> f32 {
    let out = |v: f32| (BOX_LO - v).max(0.0) + (v - BOX_HI).max(0.0);
    BOX_S0 - slope * (out(u.x) + out(u.y) + out(u.z))
}

/// Closed-form diffuse logits of the box: `4 (u - 0.5)` per channel.
pub fn box_diffuse_logits(u: glam::Vec3) -> [f32; 3] {
    [u.x, u.y, u.z].map(|v| 4.0 * (v - 0.5))
}

/// A solid axis-aligned box, known in closed form, at the given table shapes (level 0 must
/// be resolution 1 is forced; warp `bound` 1, grid_mode `uniform_hash` only).
///
/// Construction: level 0 has resolution 1, and the table entry of each vertex `v` in
/// `{0, 1, 2}^3` holds `(v.x, v.y, v.z, 0, ..)`, so trilinear interpolation returns the
/// warped position `u` exactly (no collisions among those 27 vertices: checked). The first
/// spatial layer forms `relu(0.3 - u)`, `relu(u - 0.7)` per axis and `u` itself; the last
/// gives `s0 = 15 - 400 * (sum of those distances)`, diffuse logits `4 (u - 0.5)` and zero
/// features; other levels and hidden units have zero weights (they still cost their
/// lookups). The vdep MLP is zero but for its bias ([`BOX_VDEP_LOGIT`]). The density grid
/// is `s0` at the nodes quantized as the reference exporter does, and the distance grid a
/// conservative closed-form bound (distance to the box minus the occupied margin and cell
/// diagonals), quantized the same way.
///
/// `hash` is the grid's vertex hash, `nerf_asset_core::reference::hash_vertex`: passed in
/// because the testkit names the format crate only (so the format's own tests may use it).
pub fn solid_box(shapes: &Shapes, hash: HashVertex) -> Asset {
    solid_box_with_slope(shapes, BOX_SLOPE, hash)
}

/// The hash-grid vertex hash (`nerf_asset_core::reference::hash_vertex`): vertex, table size.
pub type HashVertex = fn(glam::UVec3, u32) -> u32;

/// [`solid_box`] with another `s0` slope (sharper or softer surface).
pub fn solid_box_with_slope(shapes: &Shapes, slope: f32, hash: HashVertex) -> Asset {
    use glam::Vec3;
    let mut s = shapes.clone();
    s.res[0] = 1;
    assert!(s.features >= 3, "the box needs 3 features per level");
    assert!(s.spatial.len() >= 2, "the box needs a hidden spatial layer");
    let mut asset = random_asset(&s, 99);
    let (t, f) = (s.table_size, s.features);
    let mut used = std::collections::HashSet::new();
    for x in 0..3u32 {
        for y in 0..3u32 {
            for z in 0..3u32 {
                let idx = hash(glam::UVec3::new(x, y, z), t as u32) as usize;
                assert!(used.insert(idx), "table size {t} collides on level 0");
                for k in 0..f {
                    let v = [x as f32, y as f32, z as f32]
                        .get(k)
                        .copied()
                        .unwrap_or(0.0);
                    asset.hash_grid.table[idx * f + k] = f16::from_f32(v);
                }
            }
        }
    }
    // Spatial MLP.
    let n_in = s.levels * f;
    let hidden = s.spatial[0];
    assert!(hidden >= 9, "the box needs 9 hidden units");
    let mut w0 = vec![0.0; n_in * hidden];
    let mut b0 = vec![0.0; hidden];
    for a in 0..3 {
        // Unit 2a: relu(u_a - 0.7); unit 2a + 1: relu(0.3 - u_a); unit 6 + a: relu(u_a) = u_a.
        w0[a * hidden + 2 * a] = 1.0;
        b0[2 * a] = -BOX_HI;
        w0[a * hidden + 2 * a + 1] = -1.0;
        b0[2 * a + 1] = BOX_LO;
        w0[a * hidden + 6 + a] = 1.0;
    }
    let mut layers_out = vec![layer(&w0, b0, n_in, hidden)];
    let mut width = hidden;
    for (k, &o) in s.spatial.iter().enumerate().skip(1) {
        let last = k + 1 == s.spatial.len();
        let mut w = vec![0.0; width * o];
        let mut b = vec![0.0; o];
        if last {
            b[0] = BOX_S0;
            for j in 0..6 {
                w[j * o] = -slope;
            }
            for a in 0..3 {
                w[(6 + a) * o + 1 + a] = 4.0;
                b[1 + a] = -2.0;
            }
        } else {
            assert!(o >= 9, "hidden spatial layers need 9 units");
            for j in 0..9 {
                w[j * o + j] = 1.0;
            }
        }
        layers_out.push(layer(&w, b, width, o));
        width = o;
    }
    asset.spatial_mlp = layers_out;
    // vdep: zero weights, constant logits.
    let mut n = asset.vdep_mlp[0].n_in();
    asset.vdep_mlp = s
        .vdep
        .iter()
        .enumerate()
        .map(|(k, &o)| {
            let last = k + 1 == s.vdep.len();
            let b = if last {
                let mut b = vec![BOX_VDEP_LOGIT; o];
                b[3..].fill(0.0);
                b
            } else {
                vec![0.0; o]
            };
            let l = layer(&vec![0.0; n * o], b, n, o);
            n = o;
            l
        })
        .collect();
    // Grids over the default bbox [-1, 1]^3, node alignment, C order.
    let node = |shape: [usize; 3], i: usize| {
        let (nx, ny, nz) = (shape[0], shape[1], shape[2]);
        let ijk = [i / (ny * nz), i / nz % ny, i % nz];
        Vec3::new(
            -1.0 + 2.0 * ijk[0] as f32 / (nx - 1) as f32,
            -1.0 + 2.0 * ijk[1] as f32 / (ny - 1) as f32,
            -1.0 + 2.0 * ijk[2] as f32 / (nz - 1) as f32,
        )
    };
    let dshape = s.density_shape;
    let dmax = BOX_S0;
    asset.density = Grid {
        shape: dshape,
        data: (0..dshape.iter().product::<usize>())
            .map(|i| {
                let u = (node(dshape, i) + Vec3::ONE) / 2.0;
                (box_s0_with_slope(u, slope).clamp(0.0, dmax) / dmax * 255.0) as u8
            })
            .collect(),
        max: dmax,
    };
    // Occupied nodes have s0 > ln(sigma_threshold) > 0, so they lie within L1 distance
    // BOX_S0 / BOX_SLOPE (in u) of the box, i.e. twice that in asset units.
    let margin = 2.0 * BOX_S0 / slope;
    let cell = |shape: [usize; 3]| {
        Vec3::new(
            2.0 / (shape[0] - 1) as f32,
            2.0 / (shape[1] - 1) as f32,
            2.0 / (shape[2] - 1) as f32,
        )
        .length()
    };
    let h = cell(dshape);
    let lo = Vec3::splat(2.0 * BOX_LO - 1.0);
    let hi = Vec3::splat(2.0 * BOX_HI - 1.0);
    let tshape = s.distance_shape;
    let dist: Vec<f32> = (0..tshape.iter().product::<usize>())
        .map(|i| {
            let p = node(tshape, i);
            let e = (lo - p).max(p - hi).max(Vec3::ZERO).length() - margin - h;
            (e - h).max(0.0)
        })
        .collect();
    let tmax = dist.iter().copied().fold(0.0f32, f32::max);
    asset.distance = Grid {
        shape: tshape,
        data: dist
            .iter()
            .map(|&d| {
                if tmax > 0.0 {
                    ((d / tmax).sqrt() * 255.0).clamp(0.0, 255.0) as u8
                } else {
                    0
                }
            })
            .collect(),
        max: tmax,
    };
    asset
}
