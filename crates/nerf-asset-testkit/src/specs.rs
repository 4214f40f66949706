//! Seeded synthetic assets of arbitrary shape for the root suites (levels, table sizes incl.
//! non-powers of two, features, layer widths, view frequencies, grid shapes), with a density
//! grid holding a blob and a distance grid baked from it as SEMANTICS.md section 8 says (a true
//! lower bound); an analytic sphere; seeded points and directions.
//!
//! The core functions they need (`nerf_asset_core::model::q_tau`, `reference::hash_vertex`)
//! are passed in, as for [`crate::shapes::solid_box`]: the testkit names the format crate only.

use glam::Vec3;
use half::f16;
use nerf_asset_format::{Asset, Grid, HashGrid, Layer, Optional};
use serde_json::Map;

use crate::shapes::{HashVertex, Seeded, Shapes};

/// SEMANTICS.md section 8 `q_tau(density_max, sigma_threshold)`
/// (`nerf_asset_core::model::q_tau`).
pub type QTau = fn(f32, f32) -> u32;

/// The shape and content knobs of a synthetic asset.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    pub seed: u64,
    pub levels: usize,
    pub table_size: usize,
    pub features: usize,
    /// Resolution of level 0; the others grow by 1.5x.
    pub base_res: u32,
    /// Explicit resolutions, one per level (instead of `base_res`'s growth).
    pub res: Option<Vec<u32>>,
    /// Hidden widths of the spatial MLP (its output is `4 + n_feat`).
    pub spatial_hidden: Vec<usize>,
    /// Spatial features (spatial outputs - 4); a multiple of 4.
    pub n_feat: usize,
    pub vdep_hidden: Vec<usize>,
    pub vdep_out: usize,
    pub freqs: usize,
    pub density_shape: [usize; 3],
    pub distance_shape: [usize; 3],
    pub bbox_min: [f32; 3],
    pub bbox_max: [f32; 3],
    pub warp_bound: f32,
    pub split: bool,
    /// Scale of the random weights (larger = more contrast).
    pub weight_scale: f32,
    /// Bias of spatial output 0 (the density logit): pushes the asset towards solid or foggy.
    pub density_bias: f32,
    pub density_max: f32,
}

impl Spec {
    /// The spec of [`Shapes`] (output widths, explicit resolutions) with the default weight
    /// scale, no density bias and a density max of 20.
    pub fn from_shapes(shapes: &Shapes, seed: u64) -> Spec {
        let split = |outs: &[usize]| match outs.split_last() {
            Some((&last, hidden)) => (hidden.to_vec(), last),
            None => (Vec::new(), 4),
        };
        let (spatial_hidden, spatial_out) = split(&shapes.spatial);
        let (vdep_hidden, vdep_out) = split(&shapes.vdep);
        Spec {
            seed,
            levels: shapes.levels,
            table_size: shapes.table_size,
            features: shapes.features,
            base_res: shapes.res.first().copied().unwrap_or(1),
            res: Some(shapes.res.clone()),
            spatial_hidden,
            n_feat: spatial_out.saturating_sub(4),
            vdep_hidden,
            vdep_out,
            freqs: shapes.viewdir_pos_freq,
            density_shape: shapes.density_shape,
            distance_shape: shapes.distance_shape,
            density_bias: 0.0,
            density_max: 20.0,
            ..Spec::default()
        }
    }
}

impl Default for Spec {
    /// A small asset with the default layer structure (32 -> 24 -> 16, 36 -> 24 -> 24 -> 4).
    fn default() -> Spec {
        Spec {
            seed: 1,
            levels: 8,
            table_size: 4096,
            features: 4,
            base_res: 8,
            res: None,
            spatial_hidden: vec![24],
            n_feat: 12,
            vdep_hidden: vec![24, 24],
            vdep_out: 4,
            freqs: 4,
            density_shape: [16, 16, 16],
            distance_shape: [8, 8, 8],
            bbox_min: [-1.0; 3],
            bbox_max: [1.0; 3],
            warp_bound: 1.0,
            split: true,
            weight_scale: 1.0,
            density_bias: 2.0,
            density_max: 10.0,
        }
    }
}

fn layers(rng: &mut Seeded, widths: &[usize], scale: f32, bias0: f32) -> Vec<Layer> {
    widths
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let (n_in, n_out) = (w[0], w[1]);
            let s = scale / (n_in.max(1) as f32).sqrt();
            let weight: Vec<f32> = (0..n_in * n_out).map(|_| rng.range(-s..s) * 2.0).collect();
            let mut bias: Vec<f32> = (0..n_out).map(|_| rng.range(-0.2..0.2)).collect();
            if k + 2 == widths.len() {
                bias[0] += bias0;
            }
            Layer {
                weight,
                weight_shape: vec![n_in as u64, n_out as u64],
                bias,
                bias_shape: vec![n_out as u64],
            }
        })
        .collect()
}

/// Node positions of a grid under the default conventions (C order, node alignment).
fn node_pos(shape: [usize; 3], lo: Vec3, hi: Vec3, i: usize, j: usize, k: usize) -> Vec3 {
    let u = Vec3::new(i as f32, j as f32, k as f32)
        / Vec3::new(
            (shape[0].max(2) - 1) as f32,
            (shape[1].max(2) - 1) as f32,
            (shape[2].max(2) - 1) as f32,
        );
    lo + u * (hi - lo)
}

/// Builds the asset of `spec` (deterministic in `spec.seed`): a blob in the density grid
/// and the distance grid baked from it.
pub fn build(spec: &Spec, q_tau: QTau) -> Asset {
    let (mut asset, mut rng) = network(spec);
    // Density: a blob of radius ~0.55 of the box, with noise; distance baked from it.
    let lo = Vec3::from_array(spec.bbox_min);
    let hi = Vec3::from_array(spec.bbox_max);
    let centre = (lo + hi) / 2.0;
    let half = (hi - lo) / 2.0;
    let ds = spec.density_shape;
    let mut density = vec![0u8; ds.iter().product()];
    for i in 0..ds[0] {
        for j in 0..ds[1] {
            for k in 0..ds[2] {
                let p = node_pos(ds, lo, hi, i, j, k);
                let r = ((p - centre) / half).length();
                let v = (1.0 - r / 0.55).max(0.0) * 255.0 * 1.5 + rng.range(-20.0..20.0);
                density[(i * ds[1] + j) * ds[2] + k] = v.clamp(0.0, 255.0) as u8;
            }
        }
    }
    asset.density = Grid {
        shape: ds,
        data: density,
        max: spec.density_max,
    };
    asset.distance = bake_distance(
        &asset.density,
        asset.sigma_threshold,
        lo,
        hi,
        spec.distance_shape,
        q_tau,
    );
    asset
}

/// The asset of `spec` with noise grids instead: about half the nodes of each 0, the others
/// uniform q (`density_max` and a distance max of 0.5): unrelated to the network and to each
/// other, which is what a backend's stage and march tests want (any file may hold such grids).
pub fn build_with_noise_grids(spec: &Spec) -> Asset {
    let (mut asset, mut rng) = network(spec);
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
    asset.density = grid(spec.density_shape, spec.density_max);
    asset.distance = grid(spec.distance_shape, 0.5);
    asset
}

/// The seeded table and MLPs of `spec` with 1-node placeholder grids, and the generator
/// after them (the grids draw from it next).
fn network(spec: &Spec) -> (Asset, Seeded) {
    let mut rng = Seeded::new(spec.seed);
    let (l, t, f) = (spec.levels, spec.table_size, spec.features);
    let table: Vec<f16> = (0..l * t * f)
        .map(|_| f16::from_f32(rng.range(-1.0f32..1.0)))
        .collect();
    let res: Vec<u32> = match &spec.res {
        Some(res) => res.clone(),
        None => (0..l)
            .map(|i| (spec.base_res as f32 * 1.5f32.powi(i as i32)) as u32)
            .collect(),
    };
    let mut sw = vec![l * f];
    sw.extend(&spec.spatial_hidden);
    sw.push(4 + spec.n_feat);
    let mut vw = vec![spec.n_feat + 6 * spec.freqs];
    vw.extend(&spec.vdep_hidden);
    vw.push(spec.vdep_out);
    let spatial_mlp = layers(&mut rng, &sw, spec.weight_scale, spec.density_bias);
    let vdep_mlp = layers(&mut rng, &vw, spec.weight_scale, 0.0);
    let placeholder = |max: f32| Grid {
        shape: [1, 1, 1],
        data: vec![0],
        max,
    };
    let asset = Asset {
        hash_grid: HashGrid {
            shape: [l, t, f],
            res,
            table,
        },
        spatial_mlp,
        vdep_mlp,
        density: placeholder(spec.density_max),
        distance: placeholder(0.0),
        sigma_threshold: (25.0f32 / 3.0).sqrt(),
        optional: Optional {
            bbox_min_xzy: Some(spec.bbox_min),
            bbox_max_xzy: Some(spec.bbox_max),
            warp_bound: Some(spec.warp_bound),
            split_diffuse_vdep: Some(spec.split),
            viewdir_pos_freq: Some(spec.freqs as u32),
            spatial_mlp_layer_num: Some((sw.len() - 1) as u32),
            vdep_mlp_layer_num: Some((vw.len() - 1) as u32),
            ..Default::default()
        },
        mesh: None,
        unknown: Map::new(),
    };
    (asset, rng)
}

/// SEMANTICS.md section 8 distance grid (node alignment, C order) for a density grid:
/// per node `max(0, e - h)`, `e` the distance to the nearest occupied density node, `h` one
/// density-cell diagonal, quantized with `sqrt` and truncation.
pub fn bake_distance(
    density: &Grid,
    sigma_threshold: f32,
    lo: Vec3,
    hi: Vec3,
    ts: [usize; 3],
    q_tau: QTau,
) -> Grid {
    let ds = density.shape;
    let q_tau = q_tau(density.max, sigma_threshold);
    let occupied: Vec<Vec3> = (0..density.data.len())
        .filter(|&n| density.data[n] as u32 >= q_tau)
        .map(|n| {
            node_pos(
                ds,
                lo,
                hi,
                n / (ds[1] * ds[2]),
                n / ds[2] % ds[1],
                n % ds[2],
            )
        })
        .collect();
    let cell = ((hi - lo)
        / Vec3::new(
            (ds[0].max(2) - 1) as f32,
            (ds[1].max(2) - 1) as f32,
            (ds[2].max(2) - 1) as f32,
        ))
    .length();
    let mut dist = vec![0f32; ts.iter().product()];
    for i in 0..ts[0] {
        for j in 0..ts[1] {
            for k in 0..ts[2] {
                let p = node_pos(ts, lo, hi, i, j, k);
                let e = occupied
                    .iter()
                    .map(|q| (*q - p).length())
                    .fold(f32::INFINITY, f32::min);
                dist[(i * ts[1] + j) * ts[2] + k] = if e.is_finite() {
                    (e - cell).max(0.0)
                } else {
                    0.0
                };
            }
        }
    }
    let max = dist.iter().copied().fold(0.0f32, f32::max);
    let data = dist
        .iter()
        .map(|&d| {
            if max > 0.0 {
                ((d / max).sqrt() * 255.0).clamp(0.0, 255.0) as u8
            } else {
                0
            }
        })
        .collect();
    Grid {
        shape: ts,
        data,
        max,
    }
}

/// Density grid from raw spatial outputs 0 at its nodes (C order): `clamp(s0, 0, max) / max * 255`
/// truncated, `max` the largest positive s0 (1 if none), as the reference exporter does.
pub fn quantize_density(s0: &[f32], shape: [usize; 3]) -> Grid {
    let max = s0.iter().copied().fold(0.0f32, f32::max);
    let max = if max > 0.0 { max } else { 1.0 };
    let data = s0
        .iter()
        .map(|&v| (v.clamp(0.0, max) / max * 255.0).clamp(0.0, 255.0) as u8)
        .collect();
    Grid { shape, data, max }
}

/// A solid, opaque sphere of radius ~0.36 at the origin in the default box, as a neural
/// asset: level 0 of the table holds `1 - |p| / 0.5` at each vertex (uniform_hash, warp
/// bound), the spatial MLP maps it to a density logit `400 relu(e) - 10` (a thin sub-threshold shell, so skipping loses almost nothing) and a constant
/// diffuse colour, the vdep MLP adds a weak view-dependent term. Its grids are placeholders
/// (all occupied, no distance skip) until [`with_baked_grids`] replaces them.
pub fn sphere(hash: HashVertex) -> Asset {
    let (l, t, f) = (2usize, 1usize << 16, 2usize);
    let res = vec![12u32, 20];
    let mut table = vec![f16::ZERO; l * t * f];
    // Colliding vertices keep the smaller (outer) value: a collision may dent the sphere but
    // never puts a blob outside it that the density grid would miss.
    for e in table.iter_mut().step_by(f).take(t) {
        *e = f16::from_f32(1.0);
    }
    let r = res[0];
    for x in 0..=r {
        for y in 0..=r {
            for z in 0..=r {
                let p = Vec3::new(x as f32, y as f32, z as f32) / r as f32 * 2.0 - Vec3::ONE;
                let v = glam::UVec3::new(x, y, z);
                let idx = hash(v, t as u32) as usize;
                let v = f16::from_f32((1.0 - p.length() / 0.5).clamp(-1.0, 1.0));
                if v < table[idx * f] {
                    table[idx * f] = v;
                }
            }
        }
    }
    let dense = |n_in: usize, n_out: usize, w: &[(usize, usize, f32)], b: Vec<f32>| {
        let mut logical = vec![0.0f32; n_in * n_out];
        for &(i, o, v) in w {
            logical[i * n_out + o] = v;
        }
        Layer {
            weight: nerf_asset_format::mlp::pack(
                nerf_asset_format::WeightLayout::Readme,
                &logical,
                n_in,
                n_out,
            ),
            weight_shape: vec![n_in as u64, n_out as u64],
            bias: b,
            bias_shape: vec![n_out as u64],
        }
    };
    let spatial_mlp = vec![
        dense(4, 4, &[(0, 0, 1.0), (0, 1, -1.0)], vec![0.0; 4]),
        dense(
            4,
            8,
            &[(0, 0, 400.0), (0, 1, 1.5), (1, 2, 2.0), (0, 4, 1.0)],
            vec![-10.0, 0.5, -0.5, 0.2, 0.0, 0.0, 0.0, 0.0],
        ),
    ];
    let freqs = 2usize;
    let vdep_mlp = vec![dense(
        4 + 6 * freqs,
        4,
        &[(4, 0, 0.5), (5, 1, 0.5), (6, 2, 0.5), (0, 0, 1.0)],
        vec![-2.0, -2.0, -2.0, 0.0],
    )];
    Asset {
        hash_grid: HashGrid {
            shape: [l, t, f],
            res,
            table,
        },
        spatial_mlp,
        vdep_mlp,
        density: Grid {
            shape: [2, 2, 2],
            data: vec![255; 8],
            max: 20.0,
        },
        distance: Grid {
            shape: [2, 2, 2],
            data: vec![0; 8],
            max: 0.0,
        },
        sigma_threshold: (25.0f32 / 3.0).sqrt(),
        optional: Optional {
            viewdir_pos_freq: Some(freqs as u32),
            ..Default::default()
        },
        mesh: None,
        unknown: Map::new(),
    }
}

/// `asset` with its density grid quantized from `s0` (raw spatial output 0 at the nodes of
/// `density_shape`, C order, node alignment) and a distance grid baked from it.
pub fn with_baked_grids(
    asset: &Asset,
    s0: &[f32],
    density_shape: [usize; 3],
    distance_shape: [usize; 3],
    q_tau: QTau,
) -> Asset {
    let lo = Vec3::from_array(asset.bbox_min_xzy());
    let hi = Vec3::from_array(asset.bbox_max_xzy());
    let mut a = asset.clone();
    a.density = quantize_density(s0, density_shape);
    a.distance = bake_distance(&a.density, a.sigma_threshold, lo, hi, distance_shape, q_tau);
    a
}

/// `n` seeded points in the box grown by `margin` (fraction of the extent) on each side.
pub fn points(seed: u64, n: usize, lo: Vec3, hi: Vec3, margin: f32) -> Vec<Vec3> {
    let mut rng = Seeded::new(seed);
    let ext = hi - lo;
    let (a, b) = (lo - ext * margin, hi + ext * margin);
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.range(a.x..=b.x),
                rng.range(a.y..=b.y),
                rng.range(a.z..=b.z),
            )
        })
        .collect()
}

/// `n` seeded directions, not normalized (backends normalize), never zero.
pub fn directions(seed: u64, n: usize) -> Vec<Vec3> {
    let mut rng = Seeded::new(seed);
    (0..n)
        .map(|_| loop {
            let v = Vec3::new(
                rng.range(-1.0..1.0),
                rng.range(-1.0..1.0),
                rng.range(-1.0..1.0),
            );
            if v.length() > 0.1 {
                break v * rng.range(0.5..3.0);
            }
        })
        .collect()
}
