//! CPU stage probes against hand-computed values and a naive transcription of SEMANTICS.md.
#![allow(clippy::needless_range_loop)]

use glam::{UVec3, Vec3};
use half::f16;
use nerf_asset_core::reference::{
    corner_vertex, corner_weight, density_from_raw, encode_direction, level_coords, sigmoid,
    vertex_index, warp,
};
use nerf_asset_core::*;
use nerf_asset_cpu::Cpu;
use nerf_asset_testkit::shapes::{layer, random_asset, Seeded, Shapes};

fn prepare(asset: &Asset, c: &Conventions) -> nerf_asset_cpu::CpuModel {
    Cpu::new()
        .prepare(&Model::new(asset, c).expect("model"))
        .expect("prepare")
}

fn points(n: usize, seed: u64, r: f32) -> Vec<Vec3> {
    let mut rng = Seeded::new(seed);
    (0..n)
        .map(|_| Vec3::new(rng.uniform(-r, r), rng.uniform(-r, r), rng.uniform(-r, r)))
        .collect()
}

/// SEMANTICS.md section 4 literally, one point.
fn naive_encode(m: &Model, p: Vec3) -> Vec<f32> {
    let c = &m.conventions;
    let u = warp(c.warp, p, m.warp_bound, m.bbox_min, m.bbox_max);
    let mut e = vec![0.0; m.levels * m.features];
    for l in 0..m.levels {
        let (base, w) = level_coords(c.grid_mode, u, m.res[l]);
        for b in 0..8 {
            let idx = vertex_index(
                c.grid_mode,
                corner_vertex(base, b),
                m.res[l],
                m.table_size as u32,
            ) as usize;
            for f in 0..m.features {
                e[l * m.features + f] += corner_weight(w, b)
                    * m.table[(l * m.table_size + idx) * m.features + f].to_f32();
            }
        }
    }
    e
}

fn naive_mlp(layers: &[DenseLayer], x: &[f32]) -> Vec<f32> {
    let mut h = x.to_vec();
    for (k, l) in layers.iter().enumerate() {
        let mut o = l.b.clone();
        for (j, out) in o.iter_mut().enumerate() {
            for (i, hi) in h.iter().enumerate() {
                *out += hi * l.w[i * l.n_out + j];
            }
            if k + 1 < layers.len() {
                *out = out.max(0.0);
            }
        }
        h = o;
    }
    h
}

fn naive_view(m: &Model, feats: &[f32], d: Vec3) -> Vec<f32> {
    let c = &m.conventions;
    let mut z: Vec<f32> = feats
        .iter()
        .map(|&f| match c.feature_activation {
            FeatureActivation::None => f,
            FeatureActivation::Sigmoid => sigmoid(f),
        })
        .collect();
    let mut e = vec![0.0; 6 * m.viewdir_pos_freq];
    encode_direction(
        d.normalize(),
        m.viewdir_pos_freq,
        c.dir_encoding,
        c.dir_pi,
        &mut e,
    );
    z.extend(e);
    naive_mlp(&m.vdep, &z)
}

/// SEMANTICS.md section 14 (`agreement::ENCODE` for encoded features, `agreement::MLP` for
/// MLP outputs), reporting the worst element as a multiple of the tolerance.
fn assert_close(what: &str, got: &[f32], want: &[f32], tol: agreement::Tolerance) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let mut worst = (0.0f32, 0usize);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let err = (g - w).abs() / (tol.abs + tol.rel * w.abs());
        if err > worst.0 {
            worst = (err, i);
        }
    }
    let i = worst.1;
    assert!(
        worst.0 <= 1.0,
        "{what}: worst at {i}: got {} want {} ({}x tolerance)",
        got[i],
        want[i],
        worst.0
    );
}

fn all_conventions() -> Vec<Conventions> {
    let d = Conventions::default();
    vec![
        d,
        Conventions {
            grid_mode: GridMode::Tcnn,
            ..d
        },
        Conventions {
            warp: Warp::Bbox,
            bbox_order: BboxOrder::Xzy,
            ..d
        },
        Conventions {
            weight_layout: WeightLayout::ImporterTransposed,
            feature_activation: FeatureActivation::Sigmoid,
            ..d
        },
        Conventions {
            dir_encoding: DirEncoding::Interleaved,
            dir_pi: true,
            grid_order: GridOrder::F,
            grid_align: GridAlign::Cell,
            ..d
        },
    ]
}

fn skewed_bbox(asset: &mut Asset) {
    asset.optional.bbox_min_xzy = Some([-0.8, -1.2, -0.5]);
    asset.optional.bbox_max_xzy = Some([0.9, 1.0, 1.3]);
}

#[test]
fn hash_indices_of_hand_computed_vertices() {
    // p = (0.1, -0.3, 0.6), warp bound 1: u = (0.55, 0.35, 0.8).
    let mut shapes = Shapes::small();
    shapes.levels = 1;
    shapes.features = 4;
    shapes.res = vec![10];
    shapes.spatial = vec![8, 8];
    let p = [Vec3::new(0.1, -0.3, 0.6)];
    let cpu = Cpu::new();
    for (t, mode, want) in [
        // uniform_hash: x = u * 10 = (5.5, 3.5, 8), c = (5, 3, 8); hashed mod 4096 (mask) or 1000 (%).
        (
            4096,
            GridMode::UniformHash,
            [446, 445, 2665, 2666, 2347, 2344, 764, 767],
        ),
        (
            1000,
            GridMode::UniformHash,
            [614, 613, 665, 666, 859, 856, 604, 607],
        ),
        // tcnn: x = u * 9 + 0.5 = (5.45, 3.65, 7.7), c = (5, 3, 7); 10^3 <= 4096 is dense:
        // x + 10 y + 100 z.
        (
            4096,
            GridMode::Tcnn,
            [735, 736, 745, 746, 835, 836, 845, 846],
        ),
    ] {
        shapes.table_size = t;
        let asset = random_asset(&shapes, 1);
        let c = Conventions {
            grid_mode: mode,
            ..Conventions::default()
        };
        let m = prepare(&asset, &c);
        assert_eq!(
            cpu.hash_indices(&m, &p, 0).unwrap(),
            vec![want],
            "{t} {mode:?}"
        );
    }
}

#[test]
fn hash_indices_match_reference_for_every_level_and_mode() {
    for cpu in [Cpu::new(), Cpu::new().without_simd()] {
        hash_indices_match_reference_on(&cpu);
    }
}

fn hash_indices_match_reference_on(cpu: &Cpu) {
    let pts = points(500, 7, 1.1);
    // Dense levels whose vertex indices reach past the table (R = 10, T = 1000: up to 1110,
    // so `% T` wraps; R = 1, T = 1: up to 3 >= 2T, the encoder's general modulo).
    let wrapping = Shapes {
        levels: 4,
        res: vec![1, 10, 4, 9],
        ..Shapes::small()
    };
    let one_row = Shapes {
        levels: 2,
        table_size: 1,
        res: vec![1, 1],
        ..Shapes::small()
    };
    for shapes in [Shapes::small(), Shapes::full(), wrapping, one_row] {
        let asset = random_asset(&shapes, 3);
        for mode in [GridMode::UniformHash, GridMode::Tcnn] {
            let c = Conventions {
                grid_mode: mode,
                ..Conventions::default()
            };
            let core = Model::new(&asset, &c).unwrap();
            let m = cpu.prepare(&core).unwrap();
            for l in 0..core.levels {
                let got = cpu.hash_indices(&m, &pts, l).unwrap();
                for (p, g) in pts.iter().zip(&got) {
                    let u = warp(c.warp, *p, core.warp_bound, core.bbox_min, core.bbox_max);
                    let (base, _) = level_coords(mode, u, core.res[l]);
                    let want: [u32; 8] = std::array::from_fn(|b| {
                        vertex_index(
                            mode,
                            corner_vertex(base, b),
                            core.res[l],
                            core.table_size as u32,
                        )
                    });
                    assert_eq!(*g, want, "level {l} {mode:?} at {p}");
                }
            }
            assert!(cpu.hash_indices(&m, &pts, core.levels).is_err());
        }
    }
}

#[test]
fn one_level_blend_at_a_known_point() {
    // One level, res 2, uniform hash, T = 64, F = 4. Corner table entries get distinct
    // values; at u = (0.625, 0.5, 0.25) (x = (1.25, 1, 0.5), c = (1, 1, 0), w = (0.25, 0, 0.5))
    // only corners with y bit 0 weigh: b0 0.375, b1 0.125, b4 0.375, b5 0.125.
    let mut shapes = Shapes::small();
    shapes.levels = 1;
    shapes.table_size = 64;
    shapes.features = 4;
    shapes.res = vec![2];
    shapes.spatial = vec![8, 8];
    let mut asset = random_asset(&shapes, 5);
    let c = Conventions::default();
    let p = Vec3::new(0.25, 0.0, -0.5);
    let base = UVec3::new(1, 1, 0);
    let mut want = [0.0f32; 4];
    let weights = [0.375, 0.125, 0.0, 0.0, 0.375, 0.125, 0.0, 0.0];
    for b in 0..8 {
        let idx = vertex_index(GridMode::UniformHash, corner_vertex(base, b), 2, 64) as usize;
        for f in 0..4 {
            let v = (b * 4 + f) as f32 * 0.25;
            asset.hash_grid.table[idx * 4 + f] = f16::from_f32(v);
        }
    }
    // Re-read the table: colliding corners would have overwritten each other.
    for b in 0..8 {
        let idx = vertex_index(GridMode::UniformHash, corner_vertex(base, b), 2, 64) as usize;
        for (f, w) in want.iter_mut().enumerate() {
            *w += weights[b] * asset.hash_grid.table[idx * 4 + f].to_f32();
        }
    }
    let m = prepare(&asset, &c);
    let got = Cpu::new().encode(&m, &[p]).unwrap();
    assert_eq!(got, want.to_vec());
    // Without collisions this is 0.375 * (0, .25, .5, .75) + 0.125 * (1, 1.25, 1.5, 1.75) + ...
    let distinct: std::collections::HashSet<u32> = (0..8)
        .map(|b| vertex_index(GridMode::UniformHash, corner_vertex(base, b), 2, 64))
        .collect();
    if distinct.len() == 8 {
        assert_eq!(got, vec![2.25, 2.5, 2.75, 3.0]);
    }
}

#[test]
fn identity_mlp_passes_the_encoding_through() {
    // Spatial 8 -> 8 identity, bias 0.5: s = e + 0.5 (the last layer has no ReLU).
    let mut shapes = Shapes::small();
    shapes.levels = 2;
    shapes.features = 4;
    shapes.res = vec![3, 5];
    shapes.spatial = vec![8];
    shapes.vdep = vec![4];
    shapes.viewdir_pos_freq = 0;
    let mut asset = random_asset(&shapes, 9);
    let eye: Vec<f32> = (0..64)
        .map(|k| if k % 9 == 0 { 1.0 } else { 0.0 })
        .collect();
    asset.spatial_mlp = vec![layer(&eye, vec![0.5; 8], 8, 8)];
    // vdep 4 features -> 4 outputs, identity: v = features.
    let eye4: Vec<f32> = (0..16)
        .map(|k| if k % 5 == 0 { 1.0 } else { 0.0 })
        .collect();
    asset.vdep_mlp = vec![layer(&eye4, vec![0.0; 4], 4, 4)];
    for layout in WeightLayout::ALL {
        let c = Conventions {
            weight_layout: layout,
            ..Conventions::default()
        };
        let m = prepare(&asset, &c);
        let pts = points(100, 2, 1.0);
        let cpu = Cpu::new();
        let e = cpu.encode(&m, &pts).unwrap();
        let s = cpu.spatial(&m, &pts).unwrap();
        for (e, s) in e.iter().zip(&s) {
            assert_eq!(*s, e + 0.5);
        }
        let feats: Vec<f32> = s.chunks(8).flat_map(|s| s[4..].to_vec()).collect();
        let dirs = vec![Vec3::X; pts.len()];
        assert_eq!(cpu.view(&m, &feats, &dirs).unwrap(), feats);
    }
}

#[test]
fn probes_match_naive_semantics_for_all_conventions_and_shapes() {
    for (shapes, seed) in [(Shapes::small(), 11), (Shapes::full(), 12)] {
        let mut asset = random_asset(&shapes, seed);
        skewed_bbox(&mut asset);
        for c in all_conventions() {
            let core = Model::new(&asset, &c).unwrap();
            for cpu in [Cpu::new(), Cpu::new().without_simd()] {
                let m = cpu.prepare(&core).unwrap();
                // 300 points: several batches including a partial one.
                let pts = points(300, seed + 1, 1.3);
                let e = cpu.encode(&m, &pts).unwrap();
                let s = cpu.spatial(&m, &pts).unwrap();
                let (el, so, nf) = (
                    core.encoded_len(),
                    core.spatial_outputs(),
                    core.n_spatial_features,
                );
                let dirs = points(300, seed + 2, 1.0);
                let feats: Vec<f32> = s.chunks(so).flat_map(|s| s[4..].to_vec()).collect();
                let v = cpu.view(&m, &feats, &dirs).unwrap();
                for (i, p) in pts.iter().enumerate() {
                    let want_e = naive_encode(&core, *p);
                    assert_close(
                        "encode",
                        &e[i * el..(i + 1) * el],
                        &want_e,
                        agreement::ENCODE,
                    );
                    let want_s = naive_mlp(&core.spatial, &want_e);
                    assert_close("spatial", &s[i * so..(i + 1) * so], &want_s, agreement::MLP);
                    let want_v = naive_view(&core, &feats[i * nf..(i + 1) * nf], dirs[i]);
                    let vo = core.vdep_outputs();
                    assert_close("view", &v[i * vo..(i + 1) * vo], &want_v, agreement::MLP);
                }
            }
        }
    }
}

#[test]
fn density_nodes_are_spatial_output_zero_in_storage_order() {
    let mut asset = random_asset(&Shapes::small(), 21);
    skewed_bbox(&mut asset);
    let cpu = Cpu::new();
    for c in all_conventions() {
        let m = prepare(&asset, &c);
        let shape = [5, 3, 4];
        let nodes = cpu.density_nodes(&m, shape).unwrap();
        let geom = m.grid_geometry(shape);
        let pos: Vec<Vec3> = (0..geom.len())
            .map(|i| geom.node_position(geom.unflatten(i)))
            .collect();
        let s = cpu.spatial(&m, &pos).unwrap();
        let so = m.core().spatial_outputs();
        for (i, n) in nodes.iter().enumerate() {
            assert_eq!(*n, s[i * so], "node {i} under {c:?}");
        }
        // Streaming a slice gives the same values.
        let mut part = vec![0.0; 17];
        cpu.density_nodes_into(&m, shape, 30, &mut part).unwrap();
        assert_eq!(&part[..], &nodes[30..47]);
        assert!(cpu.density_nodes_into(&m, shape, 50, &mut part).is_err());
    }
}

#[test]
fn occupancy_matches_the_max_of_eight_nodes() {
    let mut asset = random_asset(&Shapes::small(), 31);
    skewed_bbox(&mut asset);
    let cpu = Cpu::new();
    for c in all_conventions() {
        let core = Model::new(&asset, &c).unwrap();
        let m = cpu.prepare(&core).unwrap();
        let pts = points(400, 32, 1.4);
        let got = cpu.occupancy(&m, &pts).unwrap();
        let g = m.density_geometry();
        let mut n_occ = 0;
        for (p, o) in pts.iter().zip(&got) {
            let gi = g.continuous_index(*p);
            let mut max_q = 0;
            for dx in 0..2 {
                for dy in 0..2 {
                    for dz in 0..2 {
                        let n = [
                            ((gi.x.floor() as usize) + dx).min(g.shape[0] - 1),
                            ((gi.y.floor() as usize) + dy).min(g.shape[1] - 1),
                            ((gi.z.floor() as usize) + dz).min(g.shape[2] - 1),
                        ];
                        max_q = max_q.max(core.density.data[g.index(n)]);
                    }
                }
            }
            assert_eq!(*o, max_q as u32 >= core.q_tau, "{p}");
            n_occ += *o as usize;
        }
        // The random grid has both empty and occupied space.
        assert!(n_occ > 0 && n_occ < pts.len(), "{n_occ}");
    }
}

#[test]
fn query_reports_every_stage_consistently() {
    let asset = random_asset(&Shapes::small(), 41);
    let cpu = Cpu::new();
    for mode in [
        ColorMode::Additive,
        ColorMode::LogitSum,
        ColorMode::Deferred,
    ] {
        let c = Conventions {
            color_mode: mode,
            feature_activation: FeatureActivation::Sigmoid,
            ..Conventions::default()
        };
        let m = prepare(&asset, &c);
        let pts = points(70, 42, 1.0);
        let dirs = points(70, 43, 1.0);
        let q = cpu.query(&m, m.core(), &pts, Some(&dirs)).unwrap();
        let s = cpu.spatial(&m, &pts).unwrap();
        assert_eq!(q.spatial, s);
        let (so, nf, vo) = (q.spatial_stride, q.feature_stride, q.vdep_stride);
        let raw: Vec<f32> = s.chunks(so).flat_map(|s| s[4..].to_vec()).collect();
        assert_eq!(q.vdep, cpu.view(&m, &raw, &dirs).unwrap());
        for i in 0..pts.len() {
            assert_eq!(q.sigma[i], density_from_raw(s[i * so]));
            for j in 0..3 {
                assert_eq!(q.diffuse[i][j], sigmoid(s[i * so + 1 + j]));
                let spec = sigmoid(q.vdep[i * vo + j]);
                let want = match mode {
                    ColorMode::LogitSum => sigmoid(s[i * so + 1 + j] + q.vdep[i * vo + j]),
                    _ => (q.diffuse[i][j] + spec).min(1.0),
                };
                assert_eq!(q.color[i][j], want);
            }
            for f in 0..nf {
                assert_eq!(q.features[i * nf + f], sigmoid(raw[i * nf + f]));
            }
        }
        let none = cpu.query(&m, m.core(), &pts, None).unwrap();
        assert!(none.vdep.is_empty() && none.color.is_empty());
        assert!(cpu.query(&m, m.core(), &pts, Some(&dirs[..3])).is_err());
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let asset = random_asset(&Shapes::small(), 51);
    let m = prepare(&asset, &Conventions::default());
    let cpu = Cpu::new();
    let bad = [Vec3::new(f32::NAN, 0.0, 0.0)];
    assert!(cpu.encode(&m, &bad).is_err());
    assert!(cpu.spatial(&m, &bad).is_err());
    assert!(cpu.occupancy(&m, &bad).is_err());
    assert!(cpu.hash_indices(&m, &bad, 0).is_err());
    let nf = m.core().n_spatial_features;
    assert!(cpu.view(&m, &vec![0.0; nf], &[Vec3::ZERO]).is_err());
    assert!(cpu.view(&m, &vec![0.0; nf + 1], &[Vec3::X]).is_err());
    assert!(cpu.encode(&m, &[]).unwrap().is_empty());
}
