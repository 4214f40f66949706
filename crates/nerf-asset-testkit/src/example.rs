//! Deterministic example assets: valid by construction, any shape.
//!
//! For tests, benches, fuzz seeds and invalid-fixture bases. Values are pseudo-random but
//! depend only on the seed; grids hold a ball so they compress like real assets do.

use half::f16;
use nerf_asset_format::defaults;
use nerf_asset_format::{Asset, Grid, HashGrid, Layer, Mesh, Optional};

use crate::shapes::Seeded;

/// The sizes of an example asset.
#[derive(Debug, Clone, PartialEq)]
pub struct ExampleShape {
    pub levels: usize,
    pub table_size: usize,
    pub features: usize,
    /// Hidden width of the spatial MLP (multiple of 4).
    pub spatial_hidden: usize,
    /// Spatial outputs (>= 4, multiple of 4).
    pub spatial_out: usize,
    /// Hidden width of the view MLP (multiple of 4).
    pub vdep_hidden: usize,
    pub viewdir_pos_freq: u32,
    pub density: [usize; 3],
    pub distance: [usize; 3],
    /// `(vertices, faces)` of a mesh, or none.
    pub mesh: Option<(usize, usize)>,
}

impl ExampleShape {
    /// Tiny: 2 levels x 64 entries x 4 features, 8^3 and 4^3 grids, a 6-face mesh.
    pub fn small() -> Self {
        ExampleShape {
            levels: 2,
            table_size: 64,
            features: 4,
            spatial_hidden: 8,
            spatial_out: 16,
            vdep_hidden: 8,
            viewdir_pos_freq: 4,
            density: [8, 8, 8],
            distance: [4, 4, 4],
            mesh: Some((8, 6)),
        }
    }

    /// The reference exporter's shapes: [8, 524288, 4], 32-24-16 and 36-24-24-4 MLPs,
    /// 512^3 density, 128^3 distance, no mesh.
    pub fn full() -> Self {
        let [l, t, f] = defaults::HASH_GRID_SHAPE;
        ExampleShape {
            levels: l,
            table_size: t,
            features: f,
            spatial_hidden: 24,
            spatial_out: 16,
            vdep_hidden: 24,
            viewdir_pos_freq: defaults::VIEWDIR_POS_FREQ,
            density: defaults::DENSITY_SHAPE,
            distance: defaults::DISTANCE_GRID_SHAPE,
            mesh: None,
        }
    }
}

fn ball(shape: [usize; 3], scale: f32) -> Vec<u8> {
    let [nx, ny, nz] = shape;
    let mut out = Vec::with_capacity(nx * ny * nz);
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let c = |v: usize, n: usize| (v as f32 + 0.5) / n as f32 * 2.0 - 1.0;
                let r = (c(i, nx).powi(2) + c(j, ny).powi(2) + c(k, nz).powi(2)).sqrt();
                out.push(((0.6 - r).max(0.0) * scale).min(255.0) as u8);
            }
        }
    }
    out
}

/// An asset of the given shape with every optional key set when `all_optional`.
pub fn example_asset(s: &ExampleShape, seed: u64, all_optional: bool) -> Asset {
    let mut rng = Seeded::new(seed);
    let n = s.levels * s.table_size * s.features;
    let table: Vec<f16> = (0..n)
        .map(|_| f16::from_f32(rng.uniform(-1e-2, 1e-2)))
        .collect();
    let res = (0..s.levels).map(|l| 16 + 16 * l as u32).collect();
    let mut layer = |n_in: usize, n_out: usize| {
        let a = (6.0 / (n_in + n_out) as f32).sqrt();
        let w = (0..n_in * n_out).map(|_| rng.uniform(-a, a)).collect();
        let b = (0..n_out).map(|_| rng.uniform(-0.1, 0.1)).collect();
        Layer::new(w, b)
    };
    let spatial_in = s.levels * s.features;
    let spatial_mlp = vec![
        layer(spatial_in, s.spatial_hidden),
        layer(s.spatial_hidden, s.spatial_out),
    ];
    let vdep_in = s.spatial_out - 4 + 6 * s.viewdir_pos_freq as usize;
    let vdep_mlp = vec![
        layer(vdep_in, s.vdep_hidden),
        layer(s.vdep_hidden, s.vdep_hidden),
        layer(s.vdep_hidden, 4),
    ];
    let mesh = s.mesh.map(|(nv, nf)| Mesh {
        verts: (0..nv * 3)
            .map(|_| f16::from_f32(rng.uniform(-1.0, 1.0)))
            .collect(),
        faces: (0..nf * 3)
            .map(|_| (rng.next_u64() % nv.max(1) as u64) as i32)
            .collect(),
    });
    let optional = if all_optional {
        Optional {
            model_type: Some(defaults::MODEL_TYPE.into()),
            version: Some(defaults::VERSION.into()),
            bbox_min_xzy: Some([-1.0, -0.5, -1.0]),
            bbox_max_xzy: Some([1.0, 0.5, 1.0]),
            camera_dist_minmax: Some([1.0, 4.0]),
            camera_dist: Some(2.5),
            camera_elev_minmax: Some([0.0, 75.0]),
            camera_elev: Some(30.0),
            camera_azim_minmax: Some([0.0, 360.0]),
            camera_azim: Some(315.0),
            camera_lookat_xyz: Some([0.0, 0.0, 0.1]),
            background_color: Some([1.0, 1.0, 1.0]),
            exposure: Some(0.0),
            gamma: Some(2.2),
            color_temperature: Some(6500.0),
            split_diffuse_vdep: Some(true),
            warp_bound: Some(1.0),
            spatial_mlp_layer_num: Some(2),
            vdep_mlp_layer_num: Some(3),
            viewdir_pos_freq: Some(s.viewdir_pos_freq),
        }
    } else {
        // viewdir_pos_freq must be stated when it is not the default.
        Optional {
            viewdir_pos_freq: (s.viewdir_pos_freq != defaults::VIEWDIR_POS_FREQ)
                .then_some(s.viewdir_pos_freq),
            ..Optional::default()
        }
    };
    Asset {
        hash_grid: HashGrid {
            shape: [s.levels, s.table_size, s.features],
            res,
            table,
        },
        spatial_mlp,
        vdep_mlp,
        density: Grid {
            shape: s.density,
            data: ball(s.density, 400.0),
            max: 50.0,
        },
        distance: Grid {
            shape: s.distance,
            data: ball(s.distance, 300.0),
            max: 0.5,
        },
        sigma_threshold: defaults::sigma_threshold(),
        optional,
        mesh,
        unknown: Default::default(),
    }
}
