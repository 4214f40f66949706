//! The engine (facade): what `auto` chooses and says, cancellation and progress on both
//! backends, the device-fault fallback (render, prepare, `Engine::run`, a `SharedScene`),
//! and that a model cannot cross backends.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use glam::Vec3;
use nerf_asset::{
    AnyBackend, Backend, BackendChoice, BackendError, BackendKind, CancelToken, Control, Engine,
    Error,
};
use nerf_asset_tests::assets;

/// The engines these tests run on: the CPU, and wgpu on the test adapter when there is one.
fn engines(test: &str) -> Vec<Engine> {
    let mut out = vec![Engine::cpu()];
    if let Some(w) = nerf_asset_tests::gpu::wgpu_for(test) {
        out.push(Engine::from_backend(AnyBackend::Wgpu(w), false));
    }
    out
}

/// An engine that falls back (as `auto` does) on a wgpu device of its own, and the notes it
/// sends.
fn falling_back(test: &str) -> Option<(Engine, Arc<Mutex<Vec<String>>>)> {
    let w = own_device(test)?;
    let notes = Arc::new(Mutex::new(Vec::new()));
    let sink = notes.clone();
    let engine = Engine::from_backend(AnyBackend::Wgpu(w), true)
        .on_note(move |n| sink.lock().unwrap().push(n.to_string()));
    Some((engine, notes))
}

/// A wgpu device of this test's own: the fault injection destroys it for good, so it must
/// not be the shared one.
fn own_device(test: &str) -> Option<nerf_asset_wgpu::Wgpu> {
    nerf_asset_tests::gpu::wgpu_for(test)?;
    Some(nerf_asset_wgpu::Wgpu::new().expect("a second device on the test adapter"))
}

fn lose_device(engine: &Engine, after_ops: u64) {
    let AnyBackend::Wgpu(w) = engine.backend() else {
        panic!("not a wgpu engine: {engine:?}");
    };
    w.lose_device_after_ops(after_ops);
}

#[test]
fn choices_parse_and_auto_explains_itself() {
    assert_eq!("cpu".parse::<BackendChoice>().unwrap(), BackendChoice::Cpu);
    assert_eq!(
        "WGPU".parse::<BackendChoice>().unwrap(),
        BackendChoice::Wgpu
    );
    assert_eq!(
        "auto".parse::<BackendChoice>().unwrap(),
        BackendChoice::Auto
    );
    assert!("cuda".parse::<BackendChoice>().is_err());
    let auto = Engine::new(BackendChoice::Auto).unwrap();
    assert!(auto.falls_back());
    assert!(auto.note().starts_with("auto: using "), "{}", auto.note());
    // One meaning of auto: wgpu only on a hardware adapter or the one NERF_ASSET_ADAPTER
    // names; a software adapter alone (lavapipe here) means the cpu.
    let named = std::env::var("NERF_ASSET_ADAPTER").is_ok_and(|v| !v.is_empty());
    let hardware = nerf_asset::adapters()
        .iter()
        .any(|a| a.device_type != "Cpu");
    if !named && !hardware {
        assert_eq!(auto.kind(), BackendKind::Cpu, "{}", auto.note());
        if !nerf_asset::adapters().is_empty() {
            assert!(auto.note().contains("software"), "{}", auto.note());
        }
    }
    let cpu = Engine::new(BackendChoice::Cpu).unwrap();
    assert_eq!(cpu.kind(), BackendKind::Cpu);
    assert!(!cpu.falls_back());
    assert_eq!(cpu.note(), "cpu requested");
}

#[test]
fn progress_reaches_every_pixel_on_every_backend() {
    let asset = assets::build(&assets::Spec::default());
    for engine in engines("facade::progress") {
        let mut scene = engine.prepare(&asset, &Default::default()).unwrap();
        let (calls, last) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let progress = |done: usize, total: usize| {
            assert_eq!(total, 40 * 24);
            calls.fetch_add(1, Ordering::Relaxed);
            last.fetch_max(done, Ordering::Relaxed);
        };
        let camera = scene.default_camera(40, 24);
        let image = scene
            .render(
                &camera,
                &scene.default_options(),
                &Control::new().progress(&progress),
            )
            .unwrap();
        assert_eq!(image.rgba.len(), 40 * 24 * 4, "{}", scene.name());
        assert!(calls.load(Ordering::Relaxed) >= 1, "{}", scene.name());
        assert_eq!(last.load(Ordering::Relaxed), 40 * 24, "{}", scene.name());
    }
}

#[test]
fn a_cancelled_token_stops_renders_on_every_backend() {
    let asset = assets::build(&assets::Spec::default());
    for engine in engines("facade::cancel") {
        let mut scene = engine.prepare(&asset, &Default::default()).unwrap();
        let options = scene.default_options();
        // Cancelled before the render: nothing is dispatched.
        let token = CancelToken::new();
        token.cancel();
        let camera = scene.default_camera(16, 16);
        let e = scene
            .render(&camera, &options, &Control::new().cancel(&token))
            .unwrap_err();
        assert!(e.is_cancelled(), "{}: {e}", scene.name());
        // Cancelled by the first progress report: the rest of the frame is skipped and the
        // partial image dropped.
        let token = CancelToken::new();
        let stop = |_: usize, _: usize| token.cancel();
        let control = Control::new().cancel(&token).progress(&stop);
        let camera = scene.default_camera(64, 48);
        let r = scene.render(&camera, &options, &control);
        // wgpu reports once per launch; a 64 x 48 frame is one launch, so only the cpu
        // (one report per tile) has work left to skip after the first report.
        if scene.kind() == BackendKind::Cpu {
            assert!(matches!(r, Err(Error::Backend(BackendError::Cancelled))));
            // One band of 32 tiles (512 x 16): the cpu polls per tile, so the band stops
            // after the tile that cancelled instead of rendering the other 31.
            let token = CancelToken::new();
            let reports = AtomicUsize::new(0);
            let stop = |_: usize, _: usize| {
                reports.fetch_add(1, Ordering::Relaxed);
                token.cancel();
            };
            let control = Control::new().cancel(&token).progress(&stop);
            let camera = scene.default_camera(512, 16);
            let r = scene.render(&camera, &options, &control);
            assert!(matches!(r, Err(Error::Backend(BackendError::Cancelled))));
            assert_eq!(reports.load(Ordering::Relaxed), 1, "tiles after the cancel");
        }
        // The scene still works afterwards.
        let image = scene.render_default(8, 8).unwrap();
        assert_eq!(image.rgba.len(), 8 * 8 * 4);
    }
}

#[test]
fn query_is_one_composition_on_every_backend() {
    let asset = assets::build(&assets::Spec::default());
    let pts = assets::points(3, 64, Vec3::splat(-1.0), Vec3::splat(1.0), 0.0);
    let dirs = assets::directions(4, 64);
    let mut reference = None;
    for engine in engines("facade::query") {
        let mut scene = engine.prepare(&asset, &Default::default()).unwrap();
        let q = scene.query(&pts, Some(&dirs)).unwrap();
        assert_eq!(q.len, 64);
        assert_eq!(q.spatial.len(), 64 * scene.model().spatial_outputs());
        assert_eq!(q.color.len(), 64);
        // The composition of the raw stages, whatever path the backend took.
        let raw = scene.spatial(&pts).unwrap();
        let feats = nerf_asset::QueryOutput::raw_features(&raw, scene.model());
        let v = scene.view(&feats, &dirs).unwrap();
        let composed = nerf_asset::QueryOutput::compose(scene.model(), raw, Some(v)).unwrap();
        assert_eq!(q, composed, "{}", scene.name());
        match &reference {
            None => reference = Some(q),
            // SEMANTICS.md section 14: MLP outputs within 1e-4 absolute + 1e-4 relative.
            Some(r) => {
                for (a, b) in r.spatial.iter().zip(&q.spatial) {
                    assert!(nerf_asset::core::agreement::MLP.holds(*a, *b), "{a} vs {b}");
                }
            }
        }
    }
}

#[test]
fn a_model_cannot_cross_backends() {
    let Some(w) = nerf_asset_tests::gpu::wgpu_for("facade::cross") else {
        return;
    };
    let asset = assets::build(&assets::Spec::default());
    let m = nerf_asset::Model::new(&asset, &Default::default()).unwrap();
    let cpu = AnyBackend::Cpu(nerf_asset_cpu::Cpu::new());
    let gpu = AnyBackend::Wgpu(w);
    let gm = gpu.prepare(&m).unwrap();
    assert!(cpu.spatial(&gm, &[Vec3::ZERO]).is_err());
    assert_eq!(
        gpu.spatial(&gm, &[Vec3::ZERO]).unwrap().len(),
        m.spatial_outputs()
    );
}

#[test]
fn a_device_lost_mid_render_falls_back_to_the_cpu_once() {
    let Some((engine, notes)) = falling_back("facade::lost_render") else {
        return;
    };
    let asset = assets::build(&assets::Spec::default());
    let mut scene = engine.prepare(&asset, &Default::default()).unwrap();
    assert_eq!(scene.kind(), BackendKind::Wgpu);
    lose_device(scene.engine(), 0);
    let image = scene.render_default(12, 10).unwrap();
    assert_eq!(scene.kind(), BackendKind::Cpu);
    let notes = notes.lock().unwrap().clone();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].starts_with("auto: wgpu on ")
            && notes[0].contains("GPU device lost")
            && notes[0].ends_with("continuing on the cpu backend"),
        "{notes:?}"
    );
    let mut cpu = Engine::cpu().prepare(&asset, &Default::default()).unwrap();
    assert_eq!(image.rgba, cpu.render_default(12, 10).unwrap().rgba);
    // Later frames stay on the cpu without further notes.
    scene.render_default(4, 4).unwrap();
    assert_eq!(scene.kind(), BackendKind::Cpu);
}

#[test]
fn a_device_lost_while_preparing_falls_back_to_the_cpu() {
    let Some((engine, notes)) = falling_back("facade::lost_prepare") else {
        return;
    };
    lose_device(&engine, 0);
    let asset = assets::build(&assets::Spec::default());
    let mut scene = engine.prepare(&asset, &Default::default()).unwrap();
    assert_eq!(scene.kind(), BackendKind::Cpu);
    assert_eq!(notes.lock().unwrap().len(), 1);
    scene.render_default(4, 4).unwrap();
}

#[test]
fn engine_run_reruns_typed_tool_errors_on_the_cpu() {
    let Some((mut engine, notes)) = falling_back("facade::lost_run") else {
        return;
    };
    lose_device(&engine, 0);
    let asset = assets::build(&assets::Spec::default());
    let model = nerf_asset::Model::new(&asset, &Default::default()).unwrap();
    let mut kinds = Vec::new();
    let n = engine
        .run(|b| -> Result<usize, nerf_asset_tools::ToolsError> {
            kinds.push(b.kind());
            let m = b.prepare(&model)?;
            Ok(b.spatial(&m, &[Vec3::ZERO])?.len())
        })
        .unwrap();
    assert_eq!(n, model.spatial_outputs());
    assert_eq!(kinds, [BackendKind::Wgpu, BackendKind::Cpu]);
    assert_eq!(engine.kind(), BackendKind::Cpu);
    assert_eq!(notes.lock().unwrap().len(), 1);
}

#[test]
fn a_shared_scene_falls_back_once_for_every_thread() {
    let Some((engine, notes)) = falling_back("facade::lost_shared") else {
        return;
    };
    let asset = assets::build(&assets::Spec::default());
    let scene = nerf_asset::SharedScene::new(engine.prepare(&asset, &Default::default()).unwrap());
    lose_device(scene.read().engine(), 0);
    let (camera, options) = {
        let s = scene.read();
        (s.default_camera(6, 5), s.default_options())
    };
    // Four threads meet the lost device; one moves the scene, the others rerun on the CPU.
    let images: Vec<_> = std::thread::scope(|t| {
        let workers: Vec<_> = (0..4)
            .map(|_| t.spawn(|| scene.render(&camera, &options, &Control::NONE).unwrap()))
            .collect();
        workers.into_iter().map(|w| w.join().unwrap()).collect()
    });
    assert_eq!(scene.kind(), BackendKind::Cpu);
    let notes = notes.lock().unwrap().clone();
    assert_eq!(notes.len(), 1, "{notes:?}");
    let mut cpu = Engine::cpu().prepare(&asset, &Default::default()).unwrap();
    let expected = cpu.render(&camera, &options, &Control::NONE).unwrap();
    assert!(images.iter().all(|i| i.rgba == expected.rgba));
    let q = scene.query(&[Vec3::ZERO], None).unwrap();
    assert_eq!(q.len, 1);
}

#[test]
fn a_wgpu_choice_is_never_moved() {
    let Some(w) = own_device("facade::never_moved") else {
        return;
    };
    let engine = Engine::from_backend(AnyBackend::Wgpu(w), false);
    let asset = assets::build(&assets::Spec::default());
    let mut scene = engine.prepare(&asset, &Default::default()).unwrap();
    lose_device(scene.engine(), 0);
    let e = scene.render_default(8, 8).unwrap_err();
    assert!(
        matches!(e, Error::Backend(BackendError::DeviceLost(_))),
        "{e}"
    );
    assert!(e.to_string().starts_with("GPU device lost: "), "{e}");
    assert_eq!(scene.kind(), BackendKind::Wgpu);
}

#[test]
fn preparing_an_owned_asset_is_preparing_a_borrowed_one() {
    // `prepare_owned` moves the table and grids instead of copying them: same model, same
    // settings, same frame, on every backend.
    let asset = assets::sphere();
    for engine in engines("facade::preparing_an_owned_asset_is_preparing_a_borrowed_one") {
        let mut borrowed = engine.prepare(&asset, &Default::default()).unwrap();
        let mut owned = engine
            .prepare_owned(asset.clone(), &Default::default())
            .unwrap();
        let (a, b) = (borrowed.model(), owned.model());
        assert_eq!(a.table, b.table);
        assert_eq!(a.density, b.density);
        assert_eq!(a.distance, b.distance);
        assert_eq!(
            (a.q_tau, a.dt, a.distance_spacing),
            (b.q_tau, b.dt, b.distance_spacing)
        );
        assert_eq!(borrowed.default_orbit(), owned.default_orbit());
        assert_eq!(borrowed.default_options(), owned.default_options());
        let (x, y) = (
            borrowed.render_default(20, 14).unwrap(),
            owned.render_default(20, 14).unwrap(),
        );
        assert_eq!(x, y, "{}", engine.name());
    }
    // What the settings copy keeps and leaves out.
    let light = asset.without_payloads();
    assert!(light.hash_grid.table.is_empty() && light.density.data.is_empty());
    assert_eq!(light.hash_grid.shape, asset.hash_grid.shape);
    assert_eq!(light.density.shape, asset.density.shape);
    assert_eq!(light.optional, asset.optional);
    assert_eq!(light.spatial_mlp, asset.spatial_mlp);
}
