//! The conformance suite: each check written once, generic over `B: Backend`, against truths
//! that do not come from any backend (core's scalar reference functions, analytic assets);
//! `conformance!` stamps it out per backend in root.rs.

use glam::Vec3;
use nerf_asset_core::grid::GridGeometry;
use nerf_asset_core::{
    reference, Backend, BackendError, Camera, Conventions, DirEncoding, FeatureActivation,
    GridAlign, GridMode, GridOrder, Model, RenderOptions, Warp,
};
use nerf_asset_tests::assets::{self, Spec};
use nerf_asset_tests::compare::{close, identical, ENCODE_TOL, MLP_TOL};

/// Stamps every check out as a `#[test]` for the backend `$make(test_name) -> Option<B>`
/// (`None` = skip, already reported).
#[macro_export]
macro_rules! conformance {
    ($make:expr) => {
        $crate::conformance!(@tests $make;
            hash_indices_match_the_reference,
            encoding_at_lattice_vertices_is_the_table_entry,
            encoding_matches_the_reference,
            spatial_is_the_mlp_of_the_encoding,
            view_matches_the_reference,
            occupancy_matches_the_grid_rule,
            distance_matches_the_grid_rule,
            density_nodes_follow_order_and_alignment,
            bad_inputs_are_errors,
            empty_asset_renders_background,
            solid_sphere_skips_agree_and_depth_is_right,
            skip_blocks_change_no_pixel_or_statistic,
        );
    };
    (@tests $make:expr; $($name:ident),* $(,)?) => {
        $(
            #[test]
            fn $name() {
                let make = $make;
                if let Some(b) = make(concat!(module_path!(), "::", stringify!($name))) {
                    $crate::conformance::$name(&b);
                }
            }
        )*
    };
}

fn check(r: Result<(), String>) {
    if let Err(e) = r {
        panic!("{e}");
    }
}

fn small(seed: u64, table_size: usize) -> nerf_asset_core::Asset {
    assets::build(&Spec {
        seed,
        table_size,
        levels: 4,
        ..Spec::default()
    })
}

/// Points whose scaled coordinate at every level is not within 1e-3 of an integer (where
/// SEMANTICS.md 14 lets float points hash differently).
fn safe_points(m: &Model, seed: u64, n: usize) -> Vec<Vec3> {
    assets::points(seed, n * 2, m.bbox_min, m.bbox_max, 0.1)
        .into_iter()
        .filter(|p| {
            let c = &m.conventions;
            let u = reference::warp(c.warp, *p, m.warp_bound, m.bbox_min, m.bbox_max);
            m.res.iter().all(|&r| {
                let x = match c.grid_mode {
                    GridMode::UniformHash => u * r as f32,
                    GridMode::Tcnn => u * (r as f32 - 1.0) + Vec3::splat(0.5),
                };
                x.to_array().iter().all(|v| (v - v.round()).abs() > 1e-3)
            })
        })
        .take(n)
        .collect()
}

fn encode_ref(m: &Model, p: Vec3) -> Vec<f32> {
    let c = &m.conventions;
    let u = reference::warp(c.warp, p, m.warp_bound, m.bbox_min, m.bbox_max);
    let mut e = vec![0.0; m.levels * m.features];
    for l in 0..m.levels {
        let (base, w) = reference::level_coords(c.grid_mode, u, m.res[l]);
        for b in 0..8 {
            let v = reference::corner_vertex(base, b);
            let idx =
                reference::vertex_index(c.grid_mode, v, m.res[l], m.table_size as u32) as usize;
            for f in 0..m.features {
                e[l * m.features + f] += reference::corner_weight(w, b)
                    * m.table[(l * m.table_size + idx) * m.features + f].to_f32();
            }
        }
    }
    e
}

fn mlp_ref(layers: &[nerf_asset_core::DenseLayer], mut h: Vec<f32>) -> Vec<f32> {
    for (k, l) in layers.iter().enumerate() {
        let mut o = l.b.clone();
        for (oi, ov) in o.iter_mut().enumerate() {
            for (ii, hv) in h.iter().enumerate() {
                *ov += hv * l.w[ii * l.n_out + oi];
            }
            if k + 1 < layers.len() {
                *ov = ov.max(0.0);
            }
        }
        h = o;
    }
    h
}

pub fn hash_indices_match_the_reference<B: Backend>(b: &B) {
    for (t, mode, warp) in [
        (4096, GridMode::UniformHash, Warp::Bound),
        (1000, GridMode::UniformHash, Warp::Bbox),
        (4096, GridMode::Tcnn, Warp::Bound),
        (333, GridMode::Tcnn, Warp::Bbox),
    ] {
        let conv = Conventions {
            grid_mode: mode,
            warp,
            ..Default::default()
        };
        let m = Model::new(&small(3, t), &conv).unwrap();
        let pm = b.prepare(&m).unwrap();
        let pts = safe_points(&m, 5, 200);
        for level in 0..m.levels {
            let got = b.hash_indices(&pm, &pts, level).unwrap();
            let want: Vec<[u32; 8]> = pts
                .iter()
                .map(|p| {
                    let u = reference::warp(warp, *p, m.warp_bound, m.bbox_min, m.bbox_max);
                    let (base, _) = reference::level_coords(mode, u, m.res[level]);
                    let mut a = [0; 8];
                    for (c, v) in a.iter_mut().enumerate() {
                        *v = reference::vertex_index(
                            mode,
                            reference::corner_vertex(base, c),
                            m.res[level],
                            t as u32,
                        );
                    }
                    a
                })
                .collect();
            check(identical(
                &format!("hash indices T={t} {mode:?} {warp:?} level {level}"),
                &want,
                &got,
                |i| format!("{}", pts[i]),
            ));
        }
    }
}

pub fn encoding_at_lattice_vertices_is_the_table_entry<B: Backend>(b: &B) {
    // uniform_hash, warp bound 1: p = 2 v / R - 1 puts level 0 exactly on vertex v (w = 0).
    let a = small(4, 4096);
    let m = Model::new(&a, &Conventions::default()).unwrap();
    let pm = b.prepare(&m).unwrap();
    let r = m.res[0];
    let verts: Vec<glam::UVec3> = (0..40)
        .map(|i| glam::UVec3::new(i % r, (i * 7) % r, (i * 3) % r))
        .collect();
    let pts: Vec<Vec3> = verts
        .iter()
        .map(|v| v.as_vec3() * (2.0 / r as f32) - Vec3::ONE)
        .collect();
    let e = b.encode(&pm, &pts).unwrap();
    let n = m.encoded_len();
    for (i, v) in verts.iter().enumerate() {
        let idx = reference::hash_vertex(*v, m.table_size as u32) as usize;
        for f in 0..m.features {
            let want = m.table[idx * m.features + f].to_f32();
            assert_eq!(
                e[i * n + f],
                want,
                "vertex {v} feature {f}: encode gives {} for table {want}",
                e[i * n + f]
            );
        }
    }
}

pub fn encoding_matches_the_reference<B: Backend>(b: &B) {
    for conv in [
        Conventions::default(),
        Conventions {
            grid_mode: GridMode::Tcnn,
            warp: Warp::Bbox,
            ..Default::default()
        },
    ] {
        let spec = Spec {
            levels: 3,
            features: 4,
            table_size: 777,
            bbox_min: [-1.5, -1.0, -0.5],
            bbox_max: [1.0, 1.2, 0.8],
            warp_bound: 1.3,
            ..Spec::default()
        };
        let m = Model::new(&assets::build(&spec), &conv).unwrap();
        let pm = b.prepare(&m).unwrap();
        let pts = safe_points(&m, 9, 150);
        let got = b.encode(&pm, &pts).unwrap();
        let want: Vec<f32> = pts.iter().flat_map(|p| encode_ref(&m, *p)).collect();
        check(close(
            "encode",
            &want,
            &got,
            ENCODE_TOL,
            m.encoded_len(),
            |i| format!("{}", pts[i]),
        ));
    }
}

pub fn spatial_is_the_mlp_of_the_encoding<B: Backend>(b: &B) {
    for layout in nerf_asset_core::WeightLayout::ALL {
        let spec = Spec {
            spatial_hidden: vec![16, 8],
            n_feat: 8,
            vdep_hidden: vec![],
            freqs: 2,
            ..Spec::default()
        };
        let conv = Conventions {
            weight_layout: layout,
            ..Default::default()
        };
        let m = Model::new(&assets::build(&spec), &conv).unwrap();
        let pm = b.prepare(&m).unwrap();
        let pts = safe_points(&m, 2, 100);
        let got = b.spatial(&pm, &pts).unwrap();
        let want: Vec<f32> = pts
            .iter()
            .flat_map(|p| mlp_ref(&m.spatial, encode_ref(&m, *p)))
            .collect();
        check(close(
            &format!("spatial {layout:?}"),
            &want,
            &got,
            MLP_TOL,
            m.spatial_outputs(),
            |i| format!("{}", pts[i]),
        ));
    }
}

pub fn view_matches_the_reference<B: Backend>(b: &B) {
    for (enc, pi, act) in [
        (DirEncoding::Sin3cos3, false, FeatureActivation::None),
        (DirEncoding::Interleaved, true, FeatureActivation::Sigmoid),
    ] {
        let conv = Conventions {
            dir_encoding: enc,
            dir_pi: pi,
            feature_activation: act,
            ..Default::default()
        };
        let m = Model::new(&small(6, 4096), &conv).unwrap();
        let pm = b.prepare(&m).unwrap();
        let nf = m.n_spatial_features;
        let dirs = assets::directions(8, 120);
        let feats: Vec<f32> = assets::points(
            10,
            dirs.len() * nf / 3 + 1,
            Vec3::splat(-2.0),
            Vec3::splat(2.0),
            0.0,
        )
        .iter()
        .flat_map(|p| p.to_array())
        .take(dirs.len() * nf)
        .collect();
        let got = b.view(&pm, &feats, &dirs).unwrap();
        let k = m.viewdir_pos_freq;
        let want: Vec<f32> = dirs
            .iter()
            .enumerate()
            .flat_map(|(i, d)| {
                let mut z: Vec<f32> = feats[i * nf..(i + 1) * nf]
                    .iter()
                    .map(|&f| reference::activate_feature(act, f))
                    .collect();
                let mut e = vec![0.0; 6 * k];
                reference::encode_direction(d.normalize(), k, enc, pi, &mut e);
                z.extend(e);
                mlp_ref(&m.vdep, z)
            })
            .collect();
        check(close(
            &format!("view {enc:?} pi={pi} {act:?}"),
            &want,
            &got,
            MLP_TOL,
            m.vdep_outputs(),
            |i| format!("dir {}", dirs[i]),
        ));
    }
}

pub fn occupancy_matches_the_grid_rule<B: Backend>(b: &B) {
    for (order, align) in [
        (GridOrder::C, GridAlign::Node),
        (GridOrder::F, GridAlign::Cell),
    ] {
        let spec = Spec {
            density_shape: [9, 6, 4],
            ..Spec::default()
        };
        let conv = Conventions {
            grid_order: order,
            grid_align: align,
            ..Default::default()
        };
        let m = Model::new(&assets::build(&spec), &conv).unwrap();
        let pm = b.prepare(&m).unwrap();
        let g = GridGeometry {
            shape: m.density.shape,
            order,
            align,
            bbox_min: m.bbox_min,
            bbox_max: m.bbox_max,
        };
        // Keep points whose continuous index is not within 1e-3 of an integer.
        let pts: Vec<Vec3> = assets::points(12, 600, m.bbox_min, m.bbox_max, 0.1)
            .into_iter()
            .filter(|p| {
                g.continuous_index(*p)
                    .to_array()
                    .iter()
                    .all(|v| (v - v.round()).abs() > 1e-3)
            })
            .collect();
        let got = b.occupancy(&pm, &pts).unwrap();
        let want: Vec<bool> = pts
            .iter()
            .map(|p| g.max_q(&m.density.data, &g.cell(g.continuous_index(*p))) as u32 >= m.q_tau)
            .collect();
        assert!(
            want.iter().any(|&o| o) && want.iter().any(|&o| !o),
            "the test grid must have both"
        );
        check(identical(
            &format!("occupancy {order:?} {align:?}"),
            &want,
            &got,
            |i| format!("{}", pts[i]),
        ));
    }
}

pub fn distance_matches_the_grid_rule<B: Backend>(b: &B) {
    use nerf_asset_core::grid::{blend_unit, distance_value};
    for (order, align) in [
        (GridOrder::C, GridAlign::Node),
        (GridOrder::F, GridAlign::Cell),
    ] {
        let spec = Spec {
            distance_shape: [7, 5, 4],
            ..Spec::default()
        };
        let conv = Conventions {
            grid_order: order,
            grid_align: align,
            ..Default::default()
        };
        let m = Model::new(&assets::build(&spec), &conv).unwrap();
        let pm = b.prepare(&m).unwrap();
        let g = GridGeometry {
            shape: m.distance.shape,
            order,
            align,
            bbox_min: m.bbox_min,
            bbox_max: m.bbox_max,
        };
        let pts = assets::points(13, 600, m.bbox_min, m.bbox_max, 0.1);
        let got = b.distance(&pm, &pts).unwrap();
        // SEMANTICS.md section 8: distance_max * (trilinear q / 255)^2, clamped at the box.
        let want: Vec<f32> = pts
            .iter()
            .map(|p| {
                let cell = g.cell(g.continuous_index(*p));
                distance_value(
                    m.distance.max,
                    blend_unit(&g.corner_qs(&m.distance.data, &cell), cell.frac),
                )
            })
            .collect();
        let (lo, hi) = want
            .iter()
            .fold((f32::MAX, 0.0f32), |(l, h), &d| (l.min(d), h.max(d)));
        assert!(
            hi > 0.0 && lo < 0.5 * hi,
            "the test grid must have near and far space: distances {lo}..{hi}"
        );
        check(close(
            &format!("distance {order:?} {align:?}"),
            &want,
            &got,
            (ENCODE_TOL.0 * m.distance.max.max(1.0), ENCODE_TOL.1 * 2.0),
            1,
            |i| format!("{}", pts[i]),
        ));
    }
}

pub fn density_nodes_follow_order_and_alignment<B: Backend>(b: &B) {
    let shape = [5, 3, 4];
    for align in [GridAlign::Node, GridAlign::Cell] {
        let mut out = Vec::new();
        for order in [GridOrder::C, GridOrder::F] {
            let conv = Conventions {
                grid_order: order,
                grid_align: align,
                ..Default::default()
            };
            let m = Model::new(&small(13, 4096), &conv).unwrap();
            let pm = b.prepare(&m).unwrap();
            let nodes = b.density_nodes(&pm, shape).unwrap();
            assert_eq!(nodes.len(), 60);
            let g = GridGeometry {
                shape,
                order,
                align,
                bbox_min: m.bbox_min,
                bbox_max: m.bbox_max,
            };
            let pts: Vec<Vec3> = (0..60).map(|i| g.node_position(g.unflatten(i))).collect();
            let s0: Vec<f32> = b
                .spatial(&pm, &pts)
                .unwrap()
                .chunks(m.spatial_outputs())
                .map(|c| c[0])
                .collect();
            check(close(
                &format!("density nodes vs spatial at node positions {order:?} {align:?}"),
                &s0,
                &nodes,
                MLP_TOL,
                1,
                |i| format!("node {:?}", g.unflatten(i)),
            ));
            out.push((g, nodes));
        }
        // The same node read in C and F order.
        let (gc, c) = &out[0];
        let (gf, f) = &out[1];
        for (i, &x) in c.iter().enumerate().take(60) {
            let n = gc.unflatten(i);
            let y = f[gf.index(n)];
            assert!(
                nerf_asset_core::agreement::MLP.holds(x, y),
                "{align:?} node {n:?}: C {x} vs F {y}"
            );
        }
    }
}

pub fn bad_inputs_are_errors<B: Backend>(b: &B) {
    let a = small(14, 4096);
    let m = Model::new(&a, &Conventions::default()).unwrap();
    let pm = b.prepare(&m).unwrap();
    let cam = Camera::look_at(Vec3::new(2.0, 0.0, 0.0), Vec3::ZERO, 50.0, 4, 4);
    let mut o = RenderOptions::from_asset(&a);
    o.spp = 2;
    assert!(
        b.render(&pm, &cam, &o).is_err(),
        "spp 2 is not a perfect square"
    );
    assert!(matches!(
        b.hash_indices(&pm, &[Vec3::ZERO], m.levels),
        Err(BackendError::InvalidInput(_)) | Err(_)
    ));
    assert!(
        b.view(&pm, &[0.0; 5], &[Vec3::X]).is_err(),
        "feature count must match"
    );
    // Empty batches are fine.
    assert!(b.spatial(&pm, &[]).unwrap().is_empty());
}

pub fn empty_asset_renders_background<B: Backend>(b: &B) {
    let mut a = small(15, 4096);
    a.density.data.iter_mut().for_each(|q| *q = 0);
    a.optional.background_color = Some([0.25, 0.5, 0.75]);
    let m = Model::new(&a, &Conventions::default()).unwrap();
    assert!(m.q_tau > 0);
    let pm = b.prepare(&m).unwrap();
    let cam = Camera::look_at(Vec3::new(2.0, -2.0, 1.0), Vec3::ZERO, 50.0, 9, 7);
    let mut o = RenderOptions::from_asset(&a);
    o.spp = 4;
    o.depth = true;
    let img = b.render(&pm, &cam, &o).unwrap();
    assert_eq!(img.stats.rays, 9 * 7 * 4);
    assert_eq!(img.stats.samples_evaluated, 0);
    assert!(img.stats.skipped_occupancy > 0);
    for p in img.rgba.chunks(4) {
        assert_eq!(
            p,
            [0.25, 0.5, 0.75, 0.0],
            "an empty asset shows the background"
        );
    }
    assert!(img.depth.unwrap().iter().all(|&d| d == 0.0));
}

pub fn solid_sphere_skips_agree_and_depth_is_right<B: Backend>(b: &B) {
    let raw = assets::sphere();
    let conv = Conventions::default();
    let m = Model::new(&raw, &conv).unwrap();
    let pm = b.prepare(&m).unwrap();
    let (ds, ts) = ([32, 32, 32], [12, 12, 12]);
    let s0 = b.density_nodes(&pm, ds).unwrap();
    let a = assets::with_baked_grids(&raw, &s0, ds, ts);
    let m = Model::new(&a, &conv).unwrap();
    let pm = b.prepare(&m).unwrap();
    let (w, h) = (24, 18);
    let eye = Vec3::new(2.0, -1.0, 0.8);
    let cam = Camera::look_at(eye, Vec3::ZERO, 40.0, w, h);
    let mut o = RenderOptions::from_asset(&a);
    o.depth = true;
    let skip = b.render(&pm, &cam, &o).unwrap();
    o.distance_skip = false;
    o.occupancy_skip = false;
    let brute = b.render(&pm, &cam, &o).unwrap();
    assert!(
        skip.stats.skipped_distance > 0 && skip.stats.skipped_occupancy > 0,
        "{:?}",
        skip.stats
    );
    assert!(skip.stats.samples_evaluated < brute.stats.samples_evaluated);
    check(nerf_asset_tests::compare::pixels_agree(
        "sphere skip vs no-skip",
        &brute,
        &skip,
    ));
    // The centre ray hits the sphere (radius where s0 = tau, about 0.5, faceted by the res-12 level) almost opaquely.
    let c = ((h / 2) * w + w / 2) as usize;
    assert!(
        skip.rgba[4 * c + 3] > 0.99,
        "centre alpha {}",
        skip.rgba[4 * c + 3]
    );
    let depth = skip.depth.as_ref().unwrap()[c];
    assert!(
        (depth - (eye.length() - 0.5)).abs() < 0.15,
        "centre depth {depth}, sphere front at ~{}",
        eye.length() - 0.5
    );
    // A corner ray sees (almost) only the white background.
    assert!(
        skip.rgba[3] < 1e-3 && skip.rgba[0] > 0.999,
        "corner {:?}",
        &skip.rgba[0..4]
    );
}

/// Empty skip blocks (nerf-asset-core `blocks`) stand in for occupancy reads only: with and
/// without them, every pixel, depth and counter is bit-identical, with the distance skip on
/// and off, under both grid orders and alignments.
pub fn skip_blocks_change_no_pixel_or_statistic<B: Backend>(b: &B) {
    let raw = assets::sphere();
    let m = Model::new(&raw, &Conventions::default()).unwrap();
    let pm = b.prepare(&m).unwrap();
    let ds = [32, 32, 32];
    let s0 = b.density_nodes(&pm, ds).unwrap();
    let mut a = assets::with_baked_grids(&raw, &s0, ds, [12, 12, 12]);
    // Cut the sphere off beyond x = 0.25 (stored C order): no symmetry hides a block index
    // with swapped axes.
    a.density.data[20 * 32 * 32..].fill(0);
    let (w, h) = (24, 18);
    let cam = Camera::look_at(Vec3::new(2.0, -1.0, 0.8), Vec3::ZERO, 40.0, w, h);
    for (grid_order, grid_align) in [
        (GridOrder::C, GridAlign::Node),
        (GridOrder::F, GridAlign::Cell),
    ] {
        let conv = Conventions {
            grid_order,
            grid_align,
            ..Conventions::default()
        };
        let m = Model::new(&a, &conv).unwrap();
        // The test means something only if both kinds of block are crossed.
        let blocks = nerf_asset_core::SkipBlocks::new(&m);
        let n: usize = blocks.dims.iter().product();
        let empty = (0..n)
            .filter(|&i| blocks.words[i / 32] >> (i % 32) & 1 == 1)
            .count();
        assert!(empty > 0 && empty < n, "{empty} of {n} blocks empty");
        let pm = b.prepare(&m).unwrap();
        for distance_skip in [true, false] {
            let mut o = RenderOptions::from_asset(&a);
            o.depth = true;
            o.distance_skip = distance_skip;
            let with = b.render(&pm, &cam, &o).unwrap();
            o.block_skip = false;
            let without = b.render(&pm, &cam, &o).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let what = format!("{grid_order:?} {grid_align:?} distance skip {distance_skip}");
            assert_eq!(bits(&with.rgba), bits(&without.rgba), "{what}: pixels");
            assert_eq!(
                bits(with.depth.as_deref().unwrap()),
                bits(without.depth.as_deref().unwrap()),
                "{what}: depth"
            );
            assert_eq!(with.stats, without.stats, "{what}: statistics");
            assert!(with.stats.skipped_occupancy > 0, "{what}: {:?}", with.stats);
        }
    }
}
