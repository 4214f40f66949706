//! Deterministic in-memory assets for this crate's tests and benches (not a stable API):
//! a seeded random asset of any shapes, and a solid box whose density, colour and grids are
//! known in closed form.

use half::f16;
use nerf_asset_format::{mlp, Asset, Grid, HashGrid, Layer, Optional};
use serde_json::Map;

/// SplitMix64: a tiny seeded generator, so tests need no RNG dependency.
#[derive(Debug, Clone)]
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        let x = (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * x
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

fn layers(rng: &mut SplitMix, n_in: usize, outs: &[usize]) -> Vec<Layer> {
    let mut n = n_in;
    outs.iter()
        .map(|&o| {
            let a = 2.0 / (n as f32).sqrt();
            let logical: Vec<f32> = (0..n * o).map(|_| rng.uniform(-a, a)).collect();
            let bias = (0..o).map(|_| rng.uniform(-0.5, 0.5)).collect();
            let l = layer(&logical, bias, n, o);
            n = o;
            l
        })
        .collect()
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

/// Seeded random weights and table; density grid with about half the nodes empty.
pub fn random_asset(shapes: &Shapes, seed: u64) -> Asset {
    let mut rng = SplitMix(seed);
    let s = shapes;
    let table = (0..s.levels * s.table_size * s.features)
        .map(|_| f16::from_f32(rng.uniform(-1.0, 1.0)))
        .collect();
    let spatial = layers(&mut rng, s.levels * s.features, &s.spatial);
    let nf = s.spatial.last().copied().unwrap_or(4) - 4;
    let vdep = layers(&mut rng, nf + 6 * s.viewdir_pos_freq, &s.vdep);
    let mut grid = |shape: [usize; 3], max: f32| Grid {
        shape,
        data: (0..shape.iter().product::<usize>())
            .map(|_| {
                let v = rng.next_u64();
                if v & 1 == 0 {
                    0
                } else {
                    (v >> 8) as u8
                }
            })
            .collect(),
        max,
    };
    let density = grid(s.density_shape, 20.0);
    let distance = grid(s.distance_shape, 0.5);
    Asset {
        hash_grid: HashGrid {
            shape: [s.levels, s.table_size, s.features],
            res: s.res.clone(),
            table,
        },
        spatial_mlp: spatial,
        vdep_mlp: vdep,
        density,
        distance,
        sigma_threshold: nerf_asset_format::defaults::sigma_threshold(),
        optional: Optional {
            viewdir_pos_freq: Some(s.viewdir_pos_freq as u32),
            spatial_mlp_layer_num: Some(s.spatial.len() as u32),
            vdep_mlp_layer_num: Some(s.vdep.len() as u32),
            ..Optional::default()
        },
        mesh: None,
        unknown: Map::new(),
    }
}
