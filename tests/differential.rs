//! The CPU-vs-wgpu differential suite: proptest over random small assets (random shapes and
//! every convention alternative), random points, directions and cameras; every stage compared
//! within SEMANTICS.md section 14, failures naming the worst inputs with both outputs.

use glam::Vec3;
use nerf_asset_core::grid::GridGeometry;
use nerf_asset_core::{reference, Backend, Camera, Conventions, GridMode, Model, RenderOptions};
use nerf_asset_cpu::Cpu;
use nerf_asset_tests::assets::{self, Spec};
use nerf_asset_tests::compare::{close, identical, pixels_agree, ENCODE_TOL, MLP_TOL};
use nerf_asset_tests::gpu::wgpu_for;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// Few cases: each builds an asset and runs every stage on lavapipe (2 CPU cores).
fn cases(n: u32) -> Config {
    Config {
        cases: std::env::var("NERF_ASSET_PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(n),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Random asset shapes: levels, table sizes (non-powers of two included), features, layer
/// widths (multiples of 4), view frequencies, grid shapes, boxes.
fn spec_strategy() -> impl Strategy<Value = Spec> {
    (
        (
            any::<u64>(),
            prop_oneof![Just(1usize), Just(2), Just(4)],
            1usize..=3,
        ),
        prop_oneof![Just(64usize), Just(100), Just(257), Just(1024), Just(3000)],
        2u32..20,
        proptest::collection::vec(prop_oneof![Just(4usize), Just(8), Just(16)], 0..=2),
        prop_oneof![Just(0usize), Just(4), Just(8), Just(12)],
        proptest::collection::vec(prop_oneof![Just(4usize), Just(12), Just(24)], 0..=2),
        prop_oneof![Just(4usize), Just(8)],
        prop_oneof![Just(0usize), Just(2), Just(4)],
        (
            proptest::array::uniform3(2usize..10),
            proptest::array::uniform3(2usize..7),
        ),
        (
            proptest::array::uniform3(-1.5f32..-0.3),
            proptest::array::uniform3(0.3f32..1.5),
            0.5f32..2.0,
        ),
        (any::<bool>(), -3.0f32..4.0),
    )
        .prop_map(
            |(
                (seed, features, lmul),
                table_size,
                base_res,
                sh,
                n_feat,
                vh,
                vdep_out,
                freqs,
                (ds, ts),
                (lo, hi, wb),
                (split, bias),
            )| Spec {
                seed,
                // levels * features must be a multiple of 4.
                levels: lmul * 4 / features,
                table_size,
                features,
                base_res,
                spatial_hidden: sh,
                n_feat,
                vdep_hidden: vh,
                vdep_out,
                freqs,
                density_shape: ds,
                distance_shape: ts,
                bbox_min: lo,
                bbox_max: hi,
                warp_bound: wb,
                split,
                weight_scale: 1.0,
                density_bias: bias,
                density_max: 10.0,
            },
        )
}

fn conventions_strategy() -> impl Strategy<Value = Conventions> {
    let all = assets::all_conventions();
    (0..all.len()).prop_map(move |i| all[i])
}

/// A point is "safe" for exact comparisons when no scaled hash coordinate and no continuous
/// grid index lies within 1e-4 of an integer (SEMANTICS.md 14).
fn near_integer(v: Vec3) -> bool {
    v.to_array().iter().any(|x| (x - x.round()).abs() < 1e-4)
}

fn hash_safe(m: &Model, p: Vec3) -> bool {
    let c = &m.conventions;
    let u = reference::warp(c.warp, p, m.warp_bound, m.bbox_min, m.bbox_max);
    m.res.iter().all(|&r| {
        !near_integer(match c.grid_mode {
            GridMode::UniformHash => u * r as f32,
            GridMode::Tcnn => u * (r as f32 - 1.0) + Vec3::splat(0.5),
        })
    })
}

fn fail(e: String) -> TestCaseError {
    TestCaseError::fail(e)
}

/// Every probe stage, CPU vs wgpu, on one random asset under one convention set.
fn stages_agree(
    cpu: &Cpu,
    gpu: &nerf_asset_wgpu::Wgpu,
    spec: &Spec,
    conv: &Conventions,
    seed: u64,
) -> Result<(), TestCaseError> {
    let asset = assets::build(spec);
    let m = Model::new(&asset, conv).map_err(|e| fail(format!("model: {e}")))?;
    let (cm, gm) = (cpu.prepare(&m).unwrap(), gpu.prepare(&m).unwrap());
    let ctx = format!(
        "spec {spec:?}\nconventions {}",
        serde_json::to_string(conv).unwrap()
    );
    let pts = assets::points(seed, 200, m.bbox_min, m.bbox_max, 0.15);
    let show = |i: usize| format!("point {}", pts[i]);

    let safe: Vec<Vec3> = pts.iter().copied().filter(|p| hash_safe(&m, *p)).collect();
    for level in 0..m.levels {
        let a = cpu.hash_indices(&cm, &safe, level).unwrap();
        let b = gpu.hash_indices(&gm, &safe, level).unwrap();
        identical(&format!("hash indices level {level}"), &a, &b, |i| {
            format!("point {}", safe[i])
        })
        .map_err(|e| fail(format!("{e}{ctx}")))?;
    }
    let a = cpu.encode(&cm, &pts).unwrap();
    let b = gpu.encode(&gm, &pts).unwrap();
    close("encode", &a, &b, ENCODE_TOL, m.encoded_len(), show)
        .map_err(|e| fail(format!("{e}{ctx}")))?;

    let a = cpu.spatial(&cm, &pts).unwrap();
    let b = gpu.spatial(&gm, &pts).unwrap();
    close("spatial", &a, &b, MLP_TOL, m.spatial_outputs(), show)
        .map_err(|e| fail(format!("{e}{ctx}")))?;

    let nf = m.n_spatial_features;
    let feats: Vec<f32> = a
        .chunks(m.spatial_outputs())
        .flat_map(|s| s[4..].to_vec())
        .collect();
    let dirs = assets::directions(seed ^ 0x5eed, pts.len());
    let va = cpu.view(&cm, &feats, &dirs).unwrap();
    let vb = gpu.view(&gm, &feats, &dirs).unwrap();
    close("view", &va, &vb, MLP_TOL, m.vdep_outputs(), |i| {
        format!(
            "features {:?} dir {}",
            &feats[i * nf..(i + 1) * nf],
            dirs[i]
        )
    })
    .map_err(|e| fail(format!("{e}{ctx}")))?;

    let g = GridGeometry {
        shape: m.density.shape,
        order: conv.grid_order,
        align: conv.grid_align,
        bbox_min: m.bbox_min,
        bbox_max: m.bbox_max,
    };
    let occ_pts: Vec<Vec3> = pts
        .iter()
        .copied()
        .filter(|p| !near_integer(g.continuous_index(*p)))
        .collect();
    let a = cpu.occupancy(&cm, &occ_pts).unwrap();
    let b = gpu.occupancy(&gm, &occ_pts).unwrap();
    identical("occupancy", &a, &b, |i| format!("point {}", occ_pts[i]))
        .map_err(|e| fail(format!("{e}{ctx}")))?;

    // Density nodes and the baked u8 grid: identical except 1 LSB on <= 0.1% of nodes.
    let shape = spec.density_shape;
    let a = cpu.density_nodes(&cm, shape).unwrap();
    let b = gpu.density_nodes(&gm, shape).unwrap();
    close("density nodes", &a, &b, MLP_TOL, 1, |i| {
        format!("node {:?}", g.unflatten(i))
    })
    .map_err(|e| fail(format!("{e}{ctx}")))?;
    let qa = assets::quantize_density(&a, shape);
    let qb = assets::quantize_density(&b, shape);
    let off: Vec<usize> = (0..qa.data.len())
        .filter(|&i| qa.data[i] != qb.data[i])
        .collect();
    let worse = off.iter().any(|&i| qa.data[i].abs_diff(qb.data[i]) > 1);
    // 0.1% of a tiny grid is less than one node: allow one node when the grid is small.
    let allowed = (qa.data.len() / 1000).max(1);
    if worse || off.len() > allowed {
        return Err(fail(format!(
            "baked density: {} of {} nodes differ (allowed {allowed}, at most 1 LSB); first: {:?}\n{ctx}",
            off.len(),
            qa.data.len(),
            off.iter().take(5).map(|&i| (g.unflatten(i), qa.data[i], qb.data[i], a[i], b[i])).collect::<Vec<_>>()
        )));
    }
    Ok(())
}

#[test]
fn stages_agree_on_random_assets_and_conventions() {
    let Some(gpu) = wgpu_for("differential::stages") else {
        return;
    };
    let cpu = Cpu::new();
    let mut runner = TestRunner::new(cases(10));
    runner
        .run(
            &(spec_strategy(), conventions_strategy(), any::<u64>()),
            |(spec, conv, seed)| stages_agree(&cpu, &gpu, &spec, &conv, seed),
        )
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn stages_agree_on_default_shapes_every_convention_axis() {
    // The default layer structure under each alternative of every convention once.
    let Some(gpu) = wgpu_for("differential::conventions") else {
        return;
    };
    let cpu = Cpu::new();
    let spec = Spec {
        levels: 8,
        table_size: 1 << 14,
        ..Spec::default()
    };
    use nerf_asset_core::*;
    let base = Conventions::default();
    let alts = [
        Conventions {
            bbox_order: BboxOrder::Xzy,
            ..base
        },
        Conventions {
            weight_layout: WeightLayout::ImporterTransposed,
            ..base
        },
        Conventions {
            warp: Warp::Bbox,
            ..base
        },
        Conventions {
            grid_mode: GridMode::Tcnn,
            ..base
        },
        Conventions {
            feature_activation: FeatureActivation::Sigmoid,
            ..base
        },
        Conventions {
            dir_encoding: DirEncoding::Interleaved,
            dir_pi: true,
            ..base
        },
        Conventions {
            grid_order: GridOrder::F,
            grid_align: GridAlign::Cell,
            ..base
        },
        base,
    ];
    for (i, conv) in alts.iter().enumerate() {
        stages_agree(
            &cpu,
            &gpu,
            &Spec {
                seed: i as u64,
                ..spec.clone()
            },
            conv,
            77 + i as u64,
        )
        .unwrap_or_else(|e| panic!("{e}"));
    }
}

/// Renders one random camera on both backends.
fn render_agrees(
    cpu: &Cpu,
    gpu: &nerf_asset_wgpu::Wgpu,
    asset: &nerf_asset_core::Asset,
    conv: &Conventions,
    cam: &Camera,
    o: &RenderOptions,
    case: &str,
) -> Result<(), TestCaseError> {
    let m = Model::new(asset, conv).map_err(|e| fail(format!("model: {e}")))?;
    let (cm, gm) = (cpu.prepare(&m).unwrap(), gpu.prepare(&m).unwrap());
    let a = cpu.render(&cm, cam, o).unwrap();
    let b = gpu.render(&gm, cam, o).unwrap();
    pixels_agree(case, &a, &b).map_err(|e| {
        fail(format!(
            "{e}\nconventions {}\noptions {o:?}\ncamera {cam:?}",
            serde_json::to_string(conv).unwrap()
        ))
    })?;
    if a.stats.rays != b.stats.rays {
        return Err(fail(format!(
            "{case}: ray counts differ: {:?} vs {:?}",
            a.stats, b.stats
        )));
    }
    Ok(())
}

fn camera_strategy() -> impl Strategy<Value = (f32, f32, f32, f32, u32, u32)> {
    (
        1.6f32..3.5,
        -80.0f32..80.0,
        0.0f32..360.0,
        30.0f32..70.0,
        6u32..20,
        6u32..16,
    )
}

#[test]
fn renders_agree_on_random_assets_cameras_and_options() {
    let Some(gpu) = wgpu_for("differential::render") else {
        return;
    };
    let cpu = Cpu::new();
    let mut runner = TestRunner::new(cases(6));
    let opts = (
        prop_oneof![Just(1u32), Just(4)],
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        -1.0f32..1.0,
        prop_oneof![Just(6500.0f32), Just(3000.0), Just(9000.0)],
    );
    runner
        .run(
            &(
                spec_strategy(),
                conventions_strategy(),
                camera_strategy(),
                opts,
            ),
            |(spec, conv, (dist, elev, azim, fov, w, h), (spp, ds, os, depth, exposure, temp))| {
                let asset = assets::build(&spec);
                let orbit = nerf_asset_core::OrbitParams {
                    dist,
                    elev,
                    azim,
                    lookat: [0.0; 3],
                    fov_deg: fov,
                };
                let cam = Camera::orbit(&orbit, w, h);
                let mut o = RenderOptions::from_asset(&asset);
                o.spp = spp;
                o.distance_skip = ds;
                o.occupancy_skip = os;
                o.depth = depth;
                o.exposure = exposure;
                o.color_temperature = temp;
                o.background = [0.1, 0.6, 0.3];
                render_agrees(&cpu, &gpu, &asset, &conv, &cam, &o, "differential-render")
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn solid_sphere_renders_agree_in_every_colour_mode() {
    let Some(gpu) = wgpu_for("differential::sphere") else {
        return;
    };
    let cpu = Cpu::new();
    let raw = assets::sphere();
    let m = Model::new(&raw, &Conventions::default()).unwrap();
    let s0 = cpu
        .density_nodes(&cpu.prepare(&m).unwrap(), [32, 32, 32])
        .unwrap();
    let asset = assets::with_baked_grids(&raw, &s0, [32, 32, 32], [12, 12, 12]);
    let cam = Camera::look_at(Vec3::new(1.8, -1.2, 0.9), Vec3::ZERO, 45.0, 40, 30);
    for cm in [
        nerf_asset_core::ColorMode::Additive,
        nerf_asset_core::ColorMode::LogitSum,
        nerf_asset_core::ColorMode::Deferred,
    ] {
        for split in [true, false] {
            let mut a = asset.clone();
            a.optional.split_diffuse_vdep = Some(split);
            let conv = Conventions {
                color_mode: cm,
                ..Default::default()
            };
            let mut o = RenderOptions::from_asset(&a);
            o.depth = true;
            render_agrees(
                &cpu,
                &gpu,
                &a,
                &conv,
                &cam,
                &o,
                &format!("sphere-{cm:?}-split{split}"),
            )
            .unwrap_or_else(|e| panic!("{e}"));
        }
    }
}
