//! The CPU-vs-wgpu differential suite: proptest over random small assets (random shapes in
//! every shader width bucket and every convention alternative), random point counts, points,
//! directions, cameras, image sizes, tile sizes and round budgets; every stage (distance
//! included) and everything a render produces (colour, alpha, depth, statistics) compared
//! within SEMANTICS.md section 14, failures naming the worst inputs with both outputs.
//!
//! Case counts are sized from measured time (debug build, lavapipe, 2 cores; see
//! [`STAGE_CASES`]); `NERF_ASSET_PROPTEST_CASES` raises them. Failures persist under
//! tests/proptest-regressions/ (committed), so a failing seed replays first on every run.

use glam::Vec3;
use nerf_asset_core::grid::GridGeometry;
use nerf_asset_core::{
    reference, Backend, Camera, Control, Conventions, GridMode, Image, Model, RenderOptions,
};
use nerf_asset_cpu::Cpu;
use nerf_asset_tests::assets::{self, Spec};
use nerf_asset_tests::compare::{
    close, content_fraction, depth_agree, identical, pixels_agree, stats_agree, ENCODE_TOL, MLP_TOL,
};
use nerf_asset_tests::gpu::wgpu_for;
use nerf_asset_wgpu::render;
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, TestRunner};

/// Stage cases per run: about 0.11 s each on lavapipe (2 cores, warm Mesa shader cache).
pub const STAGE_CASES: u32 = 300;
/// Render cases per run: about 2 s each (frames up to 65 x 16, spp up to 4, split tiles).
pub const RENDER_CASES: u32 = 24;

/// `n` cases (at least; `NERF_ASSET_PROPTEST_CASES` raises, never lowers), failures persisted
/// to `tests/proptest-regressions/<file>`. Records the count for `cargo xtask test`'s summary.
pub fn cases(test: &str, n: u32, file: &'static str) -> Config {
    let n = std::env::var("NERF_ASSET_PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
        .map_or(n, |v| v.max(n));
    nerf_asset_tests::gpu::record(&format!("CASES {test} {n}"));
    Config {
        cases: n,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(file))),
        ..Config::default()
    }
}

/// Random asset shapes: levels, table sizes (non-powers of two included), features, layer
/// widths (multiples of 4; one optional wide layer puts the model in each shader width
/// bucket: 64, 128, 256, 512), view frequencies, grid shapes, boxes.
fn spec_strategy() -> impl Strategy<Value = Spec> {
    spec_with_bias(-3.0f32..4.0)
}

/// [`spec_strategy`] with the density logit bias drawn from `bias`.
fn spec_with_bias(bias: std::ops::Range<f32>) -> impl Strategy<Value = Spec> {
    (
        (
            any::<u64>(),
            prop_oneof![Just(1usize), Just(2), Just(4)],
            1usize..=3,
        ),
        prop_oneof![Just(64usize), Just(100), Just(257), Just(1024), Just(3000)],
        2u32..20,
        (
            proptest::collection::vec(prop_oneof![Just(4usize), Just(8), Just(16)], 0..=2),
            prop_oneof![
                Just(None),
                Just(Some(96usize)),
                Just(Some(200)),
                Just(Some(400))
            ],
        ),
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
        (any::<bool>(), bias),
    )
        .prop_map(
            |(
                (seed, features, lmul),
                table_size,
                base_res,
                (mut sh, wide),
                n_feat,
                vh,
                vdep_out,
                freqs,
                (ds, ts),
                (lo, hi, wb),
                (split, bias),
            )| {
                if let Some(w) = wide {
                    sh.insert(0, w);
                }
                Spec {
                    seed,
                    // levels * features must be a multiple of 4.
                    levels: lmul * 4 / features,
                    table_size,
                    features,
                    base_res,
                    res: None,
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
                }
            },
        )
}

/// Point counts around the workgroup size (64) and a few workgroups more.
fn count_strategy() -> impl Strategy<Value = usize> {
    prop_oneof![
        Just(1usize),
        Just(63),
        Just(64),
        Just(65),
        Just(200),
        Just(1000),
        Just(4099)
    ]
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

/// Every probe stage, reference `cpu` vs `gpu` (normally wgpu; the skew tests pass a
/// deliberately wrong backend), on one random asset under one convention set, `n` points.
/// `tweak` adjusts the second backend's prepared model (the wgpu dispatch cap).
pub fn stages_agree<A: Backend, B: Backend>(
    cpu: &A,
    gpu: &B,
    spec: &Spec,
    conv: &Conventions,
    seed: u64,
    n: usize,
    tweak: impl FnOnce(&mut B::Model),
) -> Result<(), TestCaseError> {
    let asset = assets::build(spec);
    let m = Model::new(&asset, conv).map_err(|e| fail(format!("model: {e}")))?;
    let (cm, mut gm) = (cpu.prepare(&m).unwrap(), gpu.prepare(&m).unwrap());
    tweak(&mut gm);
    let ctx = format!(
        "spec {spec:?}\nconventions {}\npoints {n} seed {seed}",
        serde_json::to_string(conv).unwrap()
    );
    let pts = assets::points(seed, n, m.bbox_min, m.bbox_max, 0.15);
    stages_agree_on(cpu, gpu, &cm, &gm, &m, &pts, seed, m.density.shape, &ctx)
}

/// [`stages_agree`] on prepared models and given points, density nodes probed on a grid of
/// `density_shape` (the full-size test samples its own points and a smaller grid).
#[allow(clippy::too_many_arguments)]
pub fn stages_agree_on<A: Backend, B: Backend>(
    cpu: &A,
    gpu: &B,
    cm: &A::Model,
    gm: &B::Model,
    m: &Model,
    pts: &[Vec3],
    seed: u64,
    density_shape: [usize; 3],
    ctx: &str,
) -> Result<(), TestCaseError> {
    let show = |i: usize| format!("point {}", pts[i]);
    let conv = &m.conventions;

    let safe: Vec<Vec3> = pts.iter().copied().filter(|p| hash_safe(m, *p)).collect();
    for level in 0..m.levels {
        let a = cpu.hash_indices(cm, &safe, level).unwrap();
        let b = gpu.hash_indices(gm, &safe, level).unwrap();
        identical(&format!("hash indices level {level}"), &a, &b, |i| {
            format!("point {}", safe[i])
        })
        .map_err(|e| fail(format!("{e}{ctx}")))?;
    }
    let a = cpu.encode(cm, pts).unwrap();
    let b = gpu.encode(gm, pts).unwrap();
    close("encode", &a, &b, ENCODE_TOL, m.encoded_len(), show)
        .map_err(|e| fail(format!("{e}{ctx}")))?;

    let a = cpu.spatial(cm, pts).unwrap();
    let b = gpu.spatial(gm, pts).unwrap();
    close("spatial", &a, &b, MLP_TOL, m.spatial_outputs(), show)
        .map_err(|e| fail(format!("{e}{ctx}")))?;

    let nf = m.n_spatial_features;
    let feats: Vec<f32> = a
        .chunks(m.spatial_outputs())
        .flat_map(|s| s[4..].to_vec())
        .collect();
    let dirs = assets::directions(seed ^ 0x5eed, pts.len());
    let va = cpu.view(cm, &feats, &dirs).unwrap();
    let vb = gpu.view(gm, &feats, &dirs).unwrap();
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
    let a = cpu.occupancy(cm, &occ_pts).unwrap();
    let b = gpu.occupancy(gm, &occ_pts).unwrap();
    identical("occupancy", &a, &b, |i| format!("point {}", occ_pts[i]))
        .map_err(|e| fail(format!("{e}{ctx}")))?;

    // The distance value is a trilinear blend (continuous in the point, clamped at the box),
    // so float points agree like encoded features do, relative to the grid's maximum.
    let a = cpu.distance(cm, pts).unwrap();
    let b = gpu.distance(gm, pts).unwrap();
    close("distance", &a, &b, distance_tol(m), 1, show).map_err(|e| fail(format!("{e}{ctx}")))?;

    density_agrees(cpu, gpu, cm, gm, m, density_shape, ctx)
}

/// Tolerance of the distance probe: section 14's encoded-feature bound scaled by
/// `distance_max` (the blend of `q / 255` is what is encoded; the square only rescales).
pub fn distance_tol(m: &Model) -> (f32, f32) {
    (ENCODE_TOL.0 * m.distance.max.max(1.0), ENCODE_TOL.1 * 2.0)
}

/// Density nodes within the MLP tolerance and the baked u8 grid identical but for rounding
/// straddles (see the note inside).
pub fn density_agrees<A: Backend, B: Backend>(
    cpu: &A,
    gpu: &B,
    cm: &A::Model,
    gm: &B::Model,
    m: &Model,
    shape: [usize; 3],
    ctx: &str,
) -> Result<(), TestCaseError> {
    let g = GridGeometry {
        shape,
        order: m.conventions.grid_order,
        align: m.conventions.grid_align,
        bbox_min: m.bbox_min,
        bbox_max: m.bbox_max,
    };
    let a = cpu.density_nodes(cm, shape).unwrap();
    let b = gpu.density_nodes(gm, shape).unwrap();
    close("density nodes", &a, &b, MLP_TOL, 1, |i| {
        format!("node {:?}", g.unflatten(i))
    })
    .map_err(|e| fail(format!("{e}{ctx}")))?;
    let qa = assets::quantize_density(&a, shape);
    let qb = assets::quantize_density(&b, shape);
    // Section 14 wants the baked u8 identical, but the bake truncates `s0 / max * 255`, so a
    // 1-ulp difference of s0 (within the MLP tolerance) at a q boundary moves one node by one
    // LSB. Measured on lavapipe: s0 1.85315 vs 1.8531502 gave q 190 vs 191, 1 of 256 nodes
    // (seed in tests/proptest-regressions/differential-stages.txt); no operation order makes
    // FMA-contracted GPU and CPU sums bit-identical. So: every differing node must be such a
    // straddle (1 LSB, the boundary between the two scaled values), and at most
    // max(1, 0.1%) of the nodes may differ.
    let scaled = |s0: f32, max: f32| s0.clamp(0.0, max) / max * 255.0;
    let off: Vec<usize> = (0..qa.data.len())
        .filter(|&i| qa.data[i] != qb.data[i])
        .collect();
    let unexplained: Vec<usize> = off
        .iter()
        .copied()
        .filter(|&i| {
            let (va, vb) = (scaled(a[i], qa.max), scaled(b[i], qb.max));
            let k = qa.data[i].max(qb.data[i]) as f32;
            qa.data[i].abs_diff(qb.data[i]) != 1
                || !(va.min(vb) < k + 1e-3 && k <= va.max(vb) + 1e-3)
        })
        .collect();
    let allowed = (qa.data.len() / 1000).max(1);
    if !unexplained.is_empty() || off.len() > allowed {
        return Err(fail(format!(
            "baked density: {} of {} nodes differ (allowed {allowed}, each 1 LSB at a q boundary), {} not at a boundary; first (node, q, q, s0, s0): {:?}\n{ctx}",
            off.len(),
            qa.data.len(),
            unexplained.len(),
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
    let mut runner = TestRunner::new(cases(
        "differential::stages",
        STAGE_CASES,
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/proptest-regressions/differential-stages.txt"
        ),
    ));
    runner
        .run(
            &(
                spec_strategy(),
                conventions_strategy(),
                any::<u64>(),
                count_strategy(),
                dispatch_cap(),
            ),
            |(spec, conv, seed, n, cap)| {
                stages_agree(&cpu, &gpu, &spec, &conv, seed, n, |gm| {
                    if let Some(c) = cap {
                        gm.set_max_workgroups_per_dimension(c)
                    }
                })
            },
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
    for (i, conv) in convention_alternatives().iter().enumerate() {
        stages_agree(
            &cpu,
            &gpu,
            &Spec {
                seed: i as u64,
                ..spec.clone()
            },
            conv,
            77 + i as u64,
            200,
            |_| {},
        )
        .unwrap_or_else(|e| panic!("{e}"));
    }
}

/// The default conventions, then each alternative of every axis once.
pub fn convention_alternatives() -> Vec<Conventions> {
    use nerf_asset_core::*;
    let base = Conventions::default();
    vec![
        base,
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
        Conventions {
            color_mode: ColorMode::LogitSum,
            ..base
        },
        Conventions {
            color_mode: ColorMode::Deferred,
            ..base
        },
    ]
}

/// Workgroups per dispatch dimension for the wgpu side: the device's 65535 (no cap) or a
/// cap of a few, so that a few hundred points or pixels take a 2-D grid of workgroups (the
/// split a 4M-item launch would take) and the index arithmetic across rows is compared.
fn dispatch_cap() -> impl Strategy<Value = Option<u32>> {
    prop_oneof![Just(None), Just(Some(1u32)), Just(Some(2)), Just(Some(3))]
}

/// What two renders of one frame are compared on.
pub struct RenderCase<'a> {
    pub asset: &'a nerf_asset_core::Asset,
    pub conv: &'a Conventions,
    pub cam: &'a Camera,
    pub o: &'a RenderOptions,
    pub name: &'a str,
    /// Smallest fraction of drawn pixels (alpha > 1/255) the reference must show; 0 only for
    /// cases about empty space, which must then draw nothing.
    pub min_content: f64,
    /// Random cases: a frame under `min_content` is not a case (proptest rejects it and draws
    /// another, before the second backend renders); fixed cases fail instead.
    pub reject_empty: bool,
}

/// Section 14 for everything a render produces: colour and alpha, depth, statistics; and
/// the content rule. `render_b` renders on the second backend (lets the caller pick the tile
/// size and round budget).
pub fn render_agrees_with<A: Backend, B: Backend>(
    cpu: &A,
    gpu: &B,
    c: &RenderCase,
    render_b: impl FnOnce(&B, &mut B::Model) -> Image,
) -> Result<(), TestCaseError> {
    let m = Model::new(c.asset, c.conv).map_err(|e| fail(format!("model: {e}")))?;
    let (cm, mut gm) = (cpu.prepare(&m).unwrap(), gpu.prepare(&m).unwrap());
    let a = cpu.render(&cm, c.cam, c.o).unwrap();
    let ctx = || {
        format!(
            "\nconventions {}\noptions {:?}\ncamera {:?}",
            serde_json::to_string(c.conv).unwrap(),
            c.o,
            c.cam
        )
    };
    let content = content_fraction(&a);
    if c.reject_empty && content < c.min_content {
        return Err(TestCaseError::reject(
            "the reference frame shows too little content",
        ));
    }
    if c.min_content > 0.0 && content < c.min_content {
        return Err(fail(format!(
            "{}: the reference drew {:.1}% of the pixels (need {:.1}%): a frame of background agrees with anything{}",
            c.name,
            content * 100.0,
            c.min_content * 100.0,
            ctx()
        )));
    }
    let b = render_b(gpu, &mut gm);
    if c.min_content == 0.0 && (content > 0.0 || content_fraction(&b) > 0.0) {
        return Err(fail(format!(
            "{}: an empty-space case drew {:.1}% / {:.1}% of the pixels{}",
            c.name,
            content * 100.0,
            content_fraction(&b) * 100.0,
            ctx()
        )));
    }
    pixels_agree(c.name, &a, &b).map_err(|e| fail(format!("{e}{}", ctx())))?;
    let diagonal = (m.bbox_max - m.bbox_min).length();
    depth_agree(c.name, &a, &b, diagonal).map_err(|e| fail(format!("{e}{}", ctx())))?;
    stats_agree(c.name, &a.stats, &b.stats).map_err(|e| fail(format!("{e}{}", ctx())))?;
    Ok(())
}

/// [`render_agrees_with`] with the second backend's own `render`.
pub fn render_agrees<A: Backend, B: Backend>(
    cpu: &A,
    gpu: &B,
    c: &RenderCase,
) -> Result<(), TestCaseError> {
    render_agrees_with(cpu, gpu, c, |g, gm| g.render(gm, c.cam, c.o).unwrap())
}

/// Orbit cameras at distances `dist` (elevation, azimuth, field of view, small frame sizes
/// with the 64 / 65 workgroup edges and a 2-pixel height): see [`orbit_camera`].
pub fn camera_strategy(
    dist: std::ops::Range<f32>,
) -> impl Strategy<Value = (f32, f32, f32, f32, u32, u32)> {
    (
        dist,
        -80.0f32..80.0,
        0.0f32..360.0,
        30.0f32..70.0,
        prop_oneof![6u32..20, Just(64), Just(65)],
        prop_oneof![6u32..16, Just(2)],
    )
}

/// The camera of one [`camera_strategy`] value, looking at the origin.
pub fn orbit_camera((dist, elev, azim, fov_deg, w, h): (f32, f32, f32, f32, u32, u32)) -> Camera {
    let orbit = nerf_asset_core::OrbitParams {
        dist,
        elev,
        azim,
        lookat: [0.0; 3],
        fov_deg,
    };
    Camera::orbit(&orbit, w, h)
}

#[test]
fn renders_agree_on_random_assets_cameras_and_options() {
    let Some(gpu) = wgpu_for("differential::render") else {
        return;
    };
    let cpu = Cpu::new();
    let mut runner = TestRunner::new(cases(
        "differential::render",
        RENDER_CASES,
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/proptest-regressions/differential-render.txt"
        ),
    ));
    let opts = (
        prop_oneof![Just(1u32), Just(4)],
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        -1.0f32..1.0,
        prop_oneof![Just(6500.0f32), Just(3000.0), Just(9000.0)],
    );
    // Wavefront split: tile sizes that cut the frame into many launches, and round budgets
    // that leave rays unfinished between dispatches (neither may change a result).
    let wave = (
        prop_oneof![Just(None), Just(Some(97usize)), Just(Some(1000))],
        prop_oneof![Just(None), Just(Some(4000u32))],
        dispatch_cap(),
    );
    runner
        .run(
            &(
                spec_with_bias(0.5f32..4.0),
                conventions_strategy(),
                camera_strategy(1.6..3.5),
                opts,
                wave,
            ),
            |(spec, conv, camera, (spp, ds, os, depth, exposure, temp), (tile, budget, cap))| {
                let asset = assets::build(&spec);
                let cam = orbit_camera(camera);
                let mut o = RenderOptions::from_asset(&asset);
                o.spp = spp;
                o.distance_skip = ds;
                o.occupancy_skip = os;
                o.depth = depth;
                o.exposure = exposure;
                o.color_temperature = temp;
                o.background = [0.1, 0.6, 0.3];
                let case = RenderCase {
                    asset: &asset,
                    conv: &conv,
                    cam: &cam,
                    o: &o,
                    name: "differential-render",
                    min_content: MIN_CONTENT,
                    reject_empty: true,
                };
                render_agrees_with(&cpu, &gpu, &case, |_, gm| {
                    if let Some(c) = cap {
                        gm.set_max_workgroups_per_dimension(c);
                    }
                    let budget = budget.unwrap_or_else(|| render::round_budget(gm));
                    let tile = tile.unwrap_or(usize::MAX);
                    render::render_with(gm, &cam, &o, &Control::NONE, budget, tile)
                        .map(|(img, _)| img)
                        .unwrap_or_else(|e| panic!("wgpu render: {e}"))
                })
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
}

/// Smallest drawn fraction a random render case must show.
pub const MIN_CONTENT: f64 = 0.02;

#[test]
fn solid_sphere_renders_agree_in_every_colour_mode() {
    let Some(gpu) = wgpu_for("differential::sphere") else {
        return;
    };
    let cpu = Cpu::new();
    let asset = sphere_asset(&cpu);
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
                &RenderCase {
                    asset: &a,
                    conv: &conv,
                    cam: &cam,
                    o: &o,
                    name: &format!("sphere-{cm:?}-split{split}"),
                    min_content: 0.1,
                    reject_empty: false,
                },
            )
            .unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

/// The analytic sphere with density and distance grids baked from its own network.
pub fn sphere_asset(cpu: &Cpu) -> nerf_asset_core::Asset {
    let raw = assets::sphere();
    let m = Model::new(&raw, &Conventions::default()).unwrap();
    let s0 = cpu
        .density_nodes(&cpu.prepare(&m).unwrap(), [32, 32, 32])
        .unwrap();
    assets::with_baked_grids(&raw, &s0, [32, 32, 32], [12, 12, 12])
}

#[test]
fn empty_space_renders_agree_and_draw_nothing() {
    // A case about empty space: the camera looks away from the sphere (every ray misses the
    // box), and a sphere whose density grid is all zero (every step skipped by occupancy).
    let Some(gpu) = wgpu_for("differential::empty") else {
        return;
    };
    let cpu = Cpu::new();
    let asset = sphere_asset(&cpu);
    let away = Camera::look_at(
        Vec3::new(3.0, 0.0, 0.0),
        Vec3::new(6.0, 1.0, 0.0),
        45.0,
        24,
        18,
    );
    let mut empty = asset.clone();
    empty.density.data.iter_mut().for_each(|q| *q = 0);
    let at = Camera::look_at(Vec3::new(1.8, -1.2, 0.9), Vec3::ZERO, 45.0, 24, 18);
    let conv = Conventions::default();
    for (name, a, cam) in [("away", &asset, &away), ("zero-grid", &empty, &at)] {
        let mut o = RenderOptions::from_asset(a);
        o.depth = true;
        o.distance_skip = false;
        render_agrees(
            &cpu,
            &gpu,
            &RenderCase {
                asset: a,
                conv: &conv,
                cam,
                o: &o,
                name,
                min_content: 0.0,
                reject_empty: false,
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
    }
}
