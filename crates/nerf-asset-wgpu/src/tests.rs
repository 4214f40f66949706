//! Kernel-level checks against core's scalar reference functions on a tiny hand-built asset
//! (the full conformance and differential suites live in the tests package).

use glam::{UVec3, Vec3};
use half::f16;
use nerf_asset_core::{agreement, reference, Backend, Control, Conventions, GridMode, Model};
use nerf_asset_format::{Asset, Grid, HashGrid, Layer, Optional};
use nerf_asset_testkit::shapes::Seeded;

use crate::Wgpu;

/// Seeded values uniform in [-1, 1) from the workspace's one generator.
struct Sym(Seeded);
impl Sym {
    fn new(seed: u64) -> Sym {
        Sym(Seeded::new(seed))
    }
    fn next(&mut self) -> f32 {
        self.0.uniform(-1.0, 1.0)
    }
}

fn layer(rng: &mut Sym, n_in: usize, n_out: usize) -> Layer {
    Layer {
        weight: (0..n_in * n_out).map(|_| rng.next() * 0.5).collect(),
        weight_shape: vec![n_in as u64, n_out as u64],
        bias: (0..n_out).map(|_| rng.next() * 0.1).collect(),
        bias_shape: vec![n_out as u64],
    }
}

fn tiny(table_size: usize) -> Asset {
    let mut rng = Sym::new(7);
    let (l, f) = (2, 2);
    Asset {
        hash_grid: HashGrid {
            shape: [l, table_size, f],
            res: vec![3, 9],
            table: (0..l * table_size * f)
                .map(|_| f16::from_f32(rng.next()))
                .collect(),
        },
        spatial_mlp: vec![layer(&mut rng, 4, 8), layer(&mut rng, 8, 8)],
        vdep_mlp: vec![layer(&mut rng, 4 + 12, 4)],
        density: Grid {
            shape: [3, 4, 5],
            data: (0..60).map(|i| (i * 17 % 256) as u8).collect(),
            max: 10.0,
        },
        distance: Grid {
            shape: [2, 2, 2],
            data: vec![0; 8],
            max: 0.0,
        },
        sigma_threshold: 2.0,
        optional: Optional {
            viewdir_pos_freq: Some(2),
            ..Default::default()
        },
        mesh: None,
        unknown: Default::default(),
    }
}

fn backend() -> Option<Wgpu> {
    match Wgpu::new() {
        Ok(w) => Some(w),
        Err(e) if std::env::var("NERF_ASSET_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("NERF_ASSET_REQUIRE_GPU=1 but no adapter: {e}")
        }
        Err(e) => {
            eprintln!("SKIPPED nerf-asset-wgpu kernel tests: NO GPU ADAPTER ({e})");
            None
        }
    }
}

fn pts(n: usize) -> Vec<Vec3> {
    let mut rng = Sym::new(11);
    (0..n)
        .map(|_| Vec3::new(rng.next(), rng.next(), rng.next()) * 1.1)
        .collect()
}

/// Scalar encoding from core's reference functions.
fn encode_ref(m: &Model, p: Vec3) -> Vec<f32> {
    let c = &m.conventions;
    let u = ((p / m.warp_bound + Vec3::ONE) / 2.0).clamp(Vec3::ZERO, Vec3::ONE);
    let mut e = vec![0.0; m.levels * m.features];
    for l in 0..m.levels {
        let (base, w) = reference::level_coords(c.grid_mode, u, m.res[l]);
        for b in 0..8 {
            let v = reference::corner_vertex(base, b);
            let idx =
                reference::vertex_index(c.grid_mode, v, m.res[l], m.table_size as u32) as usize;
            let wt = reference::corner_weight(w, b);
            for f in 0..m.features {
                e[l * m.features + f] +=
                    wt * m.table[(l * m.table_size + idx) * m.features + f].to_f32();
            }
        }
    }
    e
}

#[test]
fn kernels_match_the_scalar_reference() {
    let Some(gpu) = backend() else { return };
    for (t, mode) in [
        (64, GridMode::UniformHash),
        (100, GridMode::Tcnn),
        (1000, GridMode::Tcnn),
    ] {
        let conv = Conventions {
            grid_mode: mode,
            ..Default::default()
        };
        let model = Model::new(&tiny(t), &conv).unwrap();
        let gm = gpu.prepare(&model).unwrap();
        let p = pts(300);
        for level in 0..2 {
            let got = gpu.hash_indices(&gm, &p, level).unwrap();
            for (i, q) in p.iter().enumerate() {
                let u = ((*q + Vec3::ONE) / 2.0).clamp(Vec3::ZERO, Vec3::ONE);
                let (base, _) = reference::level_coords(mode, u, model.res[level]);
                let want: Vec<u32> = (0..8)
                    .map(|b| {
                        reference::vertex_index(
                            mode,
                            reference::corner_vertex(base, b),
                            model.res[level],
                            t as u32,
                        )
                    })
                    .collect();
                assert_eq!(
                    got[i].to_vec(),
                    want,
                    "T={t} {mode:?} level {level} point {q}"
                );
            }
        }
        let enc = gpu.encode(&gm, &p).unwrap();
        for (i, q) in p.iter().enumerate() {
            let want = encode_ref(&model, *q);
            for (j, w) in want.iter().enumerate() {
                let g = enc[i * want.len() + j];
                assert!(
                    agreement::ENCODE.holds(*w, g),
                    "encode T={t} point {q} [{j}]: {g} vs {w}"
                );
            }
        }
        let occ = gpu.occupancy(&gm, &p).unwrap();
        assert_eq!(occ.len(), p.len());
    }
    // A vertex on the integer lattice: the hash of known vertices.
    let model = Model::new(&tiny(64), &Conventions::default()).unwrap();
    let gm = gpu.prepare(&model).unwrap();
    let got = gpu.hash_indices(&gm, &[Vec3::splat(-1.0)], 1).unwrap();
    assert_eq!(got[0][0], reference::hash_vertex(UVec3::ZERO, 64));
    assert_eq!(got[0][7], reference::hash_vertex(UVec3::ONE, 64));
}

#[test]
fn mlp_and_render_run() {
    let Some(gpu) = backend() else { return };
    let model = Model::new(&tiny(64), &Conventions::default()).unwrap();
    let gm = gpu.prepare(&model).unwrap();
    let p = pts(70);
    let s = gpu.spatial(&gm, &p).unwrap();
    assert_eq!(s.len(), 70 * 8);
    for (i, q) in p.iter().enumerate() {
        let mut h = encode_ref(&model, *q);
        for (k, layer) in model.spatial.iter().enumerate() {
            let mut o = layer.b.clone();
            for (oi, ov) in o.iter_mut().enumerate() {
                for (ii, hv) in h.iter().enumerate() {
                    *ov += hv * layer.w[ii * layer.n_out + oi];
                }
                if k + 1 < model.spatial.len() {
                    *ov = ov.max(0.0);
                }
            }
            h = o;
        }
        for j in 0..8 {
            let g = s[i * 8 + j];
            assert!(
                agreement::MLP.holds(h[j], g),
                "spatial {q} [{j}]: {g} vs {}",
                h[j]
            );
        }
    }
    let v = gpu
        .view(
            &gm,
            &s.chunks(8)
                .flat_map(|c| c[4..].to_vec())
                .collect::<Vec<_>>(),
            &p,
        )
        .unwrap();
    assert_eq!(v.len(), 70 * 4);
    let cam = nerf_asset_core::Camera::look_at(Vec3::new(2.0, -2.0, 1.5), Vec3::ZERO, 50.0, 13, 7);
    let mut o = nerf_asset_core::RenderOptions::from_asset(&tiny(64));
    o.depth = true;
    o.spp = 4;
    let img = gpu.render(&gm, &cam, &o).unwrap();
    assert_eq!(img.rgba.len(), 13 * 7 * 4);
    assert!(img.rgba.iter().all(|v| (0.0..=1.0).contains(v)));
    assert_eq!(img.stats.rays, 13 * 7 * 4);
    assert!(img.stats.samples_evaluated > 0);
    let nodes = gpu.density_nodes(&gm, [3, 4, 5]).unwrap();
    assert_eq!(nodes.len(), 60);
}

#[test]
fn render_does_not_depend_on_how_the_wavefront_splits_the_work() {
    // One slot per round and tiny tiles against the adapter's budget and one tile:
    // bit-identical pixels, depth and counters, with and without the skips, per-sample and
    // deferred colour.
    let Some(gpu) = backend() else { return };
    let cam = nerf_asset_core::Camera::look_at(Vec3::new(2.0, -2.0, 1.5), Vec3::ZERO, 50.0, 9, 6);
    for mode in [
        nerf_asset_core::ColorMode::Additive,
        nerf_asset_core::ColorMode::Deferred,
    ] {
        let conv = Conventions {
            color_mode: mode,
            ..Default::default()
        };
        let mut asset = tiny(64);
        asset.optional.split_diffuse_vdep = Some(true);
        let model = Model::new(&asset, &conv).unwrap();
        let gm = gpu.prepare(&model).unwrap();
        for skip in [true, false] {
            let mut o = nerf_asset_core::RenderOptions::from_asset(&asset);
            o.depth = true;
            o.spp = 4;
            o.distance_skip = skip;
            o.occupancy_skip = skip;
            let (a, ta) = crate::render::render(&gm, &cam, &o, &Control::NONE).unwrap();
            // Budget 0: one sample slot per round; 20 rays per tile: 5 pixels, 11 tiles.
            let (b, tb) = crate::render::render_with(&gm, &cam, &o, &Control::NONE, 0, 20).unwrap();
            assert!(tb.rounds > ta.rounds, "{ta:?} vs {tb:?}");
            assert_eq!((ta.launches, tb.launches), (1, 11));
            assert!(b.stats.samples_evaluated > 50, "{:?}", b.stats);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.rgba), bits(&b.rgba), "{mode:?} skip {skip}");
            assert_eq!(
                bits(a.depth.as_deref().unwrap()),
                bits(b.depth.as_deref().unwrap())
            );
            assert_eq!(a.stats, b.stats);
        }
    }
}

#[test]
fn wave_costs_bound_every_round_under_the_llvmpipe_limit() {
    let model = Model::new(&tiny(64), &Conventions::default()).unwrap();
    let c = crate::WaveCosts::new(&model);
    let slots = c.slots(crate::render::CPU_ROUND_BUDGET);
    let per_round = c.fixed as u64
        + slots as u64
            * (crate::render::STEPS_PER_SLOT as u64 * c.step as u64 + c.sample as u64 + 2);
    assert!(slots > 1 && per_round <= crate::render::CPU_ROUND_BUDGET as u64);
    // The diagonal in 1000 steps: at most 2016 march iterations per ray.
    assert_eq!(c.max_iters, 2016);
    assert!(c.max_rounds(slots) as u64 * slots as u64 >= c.max_iters as u64);
}

#[test]
fn a_cancel_stops_the_wavefront_between_launches_and_progress_counts_pixels() {
    let Some(gpu) = backend() else { return };
    let cam = nerf_asset_core::Camera::look_at(Vec3::new(2.0, -2.0, 1.5), Vec3::ZERO, 50.0, 9, 6);
    let model = Model::new(&tiny(64), &Conventions::default()).unwrap();
    let gm = gpu.prepare(&model).unwrap();
    let o = nerf_asset_core::RenderOptions::from_asset(&tiny(64));
    // 20 rays per tile: 20 pixels per launch, 3 launches for 54 pixels.
    let seen = std::sync::Mutex::new(Vec::new());
    let record = |done: usize, total: usize| seen.lock().unwrap().push((done, total));
    let control = Control::new().progress(&record);
    crate::render::render_with(&gm, &cam, &o, &control, 0, 20).unwrap();
    assert_eq!(*seen.lock().unwrap(), [(20, 54), (40, 54), (54, 54)]);
    // Cancelled by the first launch's report: the next launch is never dispatched.
    let token = nerf_asset_core::CancelToken::new();
    let launches = std::sync::atomic::AtomicUsize::new(0);
    let stop = |_: usize, _: usize| {
        launches.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        token.cancel();
    };
    let control = Control::new().cancel(&token).progress(&stop);
    let e = crate::render::render_with(&gm, &cam, &o, &control, 0, 20).unwrap_err();
    assert!(matches!(e, nerf_asset_core::BackendError::Cancelled), "{e}");
    assert_eq!(launches.load(std::sync::atomic::Ordering::Relaxed), 1);
}

/// `(name, offset_of!)` of each listed field of a host mirror.
macro_rules! host_offsets {
    ($t:ty; $($f:ident),* $(,)?) => {
        vec![$((stringify!($f), std::mem::offset_of!($t, $f))),*]
    };
}

/// `(name, offset)` of every member of the WGSL struct `name` (naga's reflection of the
/// module as the device compiles it), and the struct's size.
fn wgsl_members(module: &naga::Module, name: &str) -> (Vec<(String, usize)>, usize) {
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("nerf.wgsl has no struct {name}"));
    match &ty.inner {
        naga::TypeInner::Struct { members, span } => (
            members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
                .collect(),
            *span as usize,
        ),
        other => panic!("{name} is not a struct: {other:?}"),
    }
}

#[test]
fn host_mirrors_match_the_wgsl_structs_member_by_member() {
    use crate::layout::{JobParams, ModelParams};
    let src = crate::pipelines::source(64);
    let module = naga::front::wgsl::parse_str(&src).expect("nerf.wgsl parses");
    let params = host_offsets!(ModelParams;
        levels, table_size, features, table_pow2, grid_mode, warp, feature_act, dir_enc,
        dir_pi, color_mode, grid_order, grid_align, n_spatial, n_vdep, n_feat, freqs, split,
        q_tau, spatial_out, vdep_out, dens_shape, dist_shape, bbox_min, bbox_max, scal, blocks);
    let job = host_offsets!(JobParams;
        count, offset, level, flags, width, height, spp_side, aux, shape, eye, forward, right,
        up, background, tone);
    for (wgsl, host, size) in [
        ("Params", params, std::mem::size_of::<ModelParams>()),
        ("Job", job, std::mem::size_of::<JobParams>()),
    ] {
        let (members, span) = wgsl_members(&module, wgsl);
        let host: Vec<(String, usize)> =
            host.into_iter().map(|(n, o)| (n.to_string(), o)).collect();
        assert_eq!(
            members, host,
            "struct {wgsl}: WGSL (name, offset) vs the Rust mirror"
        );
        assert_eq!(
            span, size,
            "struct {wgsl}: WGSL size vs size_of the Rust mirror"
        );
    }
}

#[test]
fn shared_constants_come_from_rust() {
    // The shader holds no literal hash prime; the substituted module declares core's primes
    // and every code ModelParams uses.
    let raw = include_str!("shaders/nerf.wgsl");
    for p in reference::HASH_PRIMES.iter().filter(|&&p| p > 1) {
        assert!(
            !raw.contains(&p.to_string()),
            "nerf.wgsl writes the prime {p} itself"
        );
    }
    let module = naga::front::wgsl::parse_str(&crate::pipelines::source(64)).unwrap();
    let value = |name: &str| -> u32 {
        let (_, c) = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no const {name}"));
        match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => v,
            ref e => panic!("{name}: {e:?}"),
        }
    };
    assert_eq!(
        [value("PRIME_X"), value("PRIME_Y"), value("PRIME_Z")],
        reference::HASH_PRIMES
    );
    for (name, v) in crate::layout::codes::ALL {
        assert_eq!(value(name), *v, "{name}");
    }
}

#[test]
fn render_to_buffer_leaves_the_same_pixels_on_the_device() {
    // The frame a viewer draws without readback: bit-identical to `render`'s image, also
    // when the frame is assembled from many tiles; a target too small is refused.
    let Some(gpu) = backend() else { return };
    let (w, h) = (9u32, 6u32);
    let cam = nerf_asset_core::Camera::look_at(Vec3::new(2.0, -2.0, 1.5), Vec3::ZERO, 50.0, w, h);
    let asset = tiny(64);
    let model = Model::new(&asset, &Conventions::default()).unwrap();
    let gm = gpu.prepare(&model).unwrap();
    let mut o = nerf_asset_core::RenderOptions::from_asset(&asset);
    o.spp = 4;
    let (image, _) = crate::render::render(&gm, &cam, &o, &Control::NONE).unwrap();
    let g = &gpu.shared.gpu;
    use wgpu::BufferUsages as U;
    let target = crate::dispatch::storage(
        &g.device,
        "frame",
        (w * h * 4) as usize,
        U::STORAGE | U::COPY_SRC | U::COPY_DST,
    );
    let read = crate::dispatch::storage(
        &g.device,
        "frame readback",
        (w * h * 4) as usize,
        U::MAP_READ | U::COPY_DST,
    );
    for tile_rays in [crate::render::MAX_RAYS_PER_TILE, 20] {
        let (img, _) = crate::render::render_into(
            &gm,
            &cam,
            &o,
            &Control::NONE,
            crate::render::round_budget(&gm),
            tile_rays,
            Some(&target),
        )
        .unwrap();
        assert!(img.rgba.is_empty(), "nothing is read back");
        assert_eq!(img.stats.rays, image.stats.rays);
        let mut enc = g.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&target, 0, &read, 0, None);
        g.queue.submit([enc.finish()]);
        let words = crate::dispatch::read_back(g, &read, "test readback").unwrap();
        let pixels: Vec<f32> = words.into_iter().map(f32::from_bits).collect();
        assert_eq!(pixels.len(), image.rgba.len());
        let same = pixels
            .iter()
            .zip(&image.rgba)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(
            same,
            "tile rays {tile_rays}: device frame differs from render's image"
        );
    }
    let small = crate::dispatch::storage(&g.device, "small", 4, U::STORAGE | U::COPY_DST);
    let e = gpu
        .render_to_buffer(&gm, &cam, &o, &Control::NONE, &small)
        .unwrap_err()
        .to_string();
    assert!(e.contains("needs"), "{e}");
}
