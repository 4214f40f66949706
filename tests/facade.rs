//! The facade's runtime backend choice: `auto` says what it chose, `AnyBackend` forwards
//! every stage, and a model cannot cross backends.

use glam::Vec3;
use nerf_asset::{AnyBackend, Backend, BackendChoice, BackendKind, Renderer};
use nerf_asset_tests::assets;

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
    let asset = assets::build(&assets::Spec::default());
    let r = Renderer::new(&asset, BackendChoice::Auto, &Default::default()).unwrap();
    let note = r.backend_note().to_string();
    assert!(note.starts_with("auto: chose"), "{note}");
    let gpu_exists = !nerf_asset::adapters().is_empty();
    assert_eq!(
        r.kind() == BackendKind::Wgpu,
        gpu_exists,
        "{}",
        r.describe()
    );
    let cpu = Renderer::new(&asset, BackendChoice::Cpu, &Default::default()).unwrap();
    assert_eq!(cpu.kind(), BackendKind::Cpu);
    assert!(cpu.describe().contains("cpu requested"));
    let s = cpu.spatial(&[Vec3::ZERO]).unwrap();
    assert_eq!(s.len(), cpu.model().spatial_outputs());
}

#[test]
fn a_model_cannot_cross_backends() {
    let Some(w) = nerf_asset_tests::gpu::wgpu_for("facade::cross") else {
        return;
    };
    let asset = assets::build(&assets::Spec::default());
    let m = nerf_asset::Model::new(&asset, &Default::default()).unwrap();
    let cpu = AnyBackend::Cpu(nerf_asset::cpu::Cpu::new());
    let gpu = AnyBackend::Wgpu(w);
    let gm = gpu.prepare(&m).unwrap();
    assert!(cpu.spatial(&gm, &[Vec3::ZERO]).is_err());
    assert_eq!(
        gpu.spatial(&gm, &[Vec3::ZERO]).unwrap().len(),
        m.spatial_outputs()
    );
    assert!(!nerf_asset::adapters().is_empty());
}

#[test]
fn auto_falls_back_to_the_cpu_when_the_device_is_lost() {
    if nerf_asset_tests::gpu::wgpu_for("facade::device_lost").is_none() {
        return;
    }
    let asset = assets::build(&assets::Spec::default());
    let cam = nerf_asset::Camera::look_at(Vec3::new(2.0, -2.0, 2.0), Vec3::ZERO, 50.0, 12, 10);
    let options = nerf_asset::RenderOptions::from_asset(&asset);
    // A renderer of its own: the fault injection destroys its device for good.
    let mut r = Renderer::new(&asset, BackendChoice::Auto, &Default::default()).unwrap();
    let AnyBackend::Wgpu(w) = r.backend() else {
        panic!("an adapter exists but auto chose {}", r.describe());
    };
    w.lose_device_after_ops(0);
    // Plain render: the typed error, and the renderer stays on wgpu.
    let e = r.render(&cam, &options).unwrap_err();
    assert!(matches!(e, nerf_asset::BackendError::DeviceLost(_)), "{e}");
    assert!(e.to_string().starts_with("GPU device lost: "), "{e}");
    assert_eq!(r.kind(), BackendKind::Wgpu);
    // render_or_fall_back: the CPU's image, and a note saying why.
    let image = r.render_or_fall_back(&cam, &options).unwrap();
    assert_eq!(r.kind(), BackendKind::Cpu);
    assert!(
        r.backend_note().contains("GPU device lost"),
        "{}",
        r.describe()
    );
    let cpu = Renderer::new(&asset, BackendChoice::Cpu, &Default::default()).unwrap();
    assert_eq!(image.rgba, cpu.render(&cam, &options).unwrap().rgba);
    // A renderer chosen as wgpu is never moved.
    let w2 = Renderer::new(&asset, BackendChoice::Wgpu, &Default::default()).unwrap();
    let AnyBackend::Wgpu(w) = w2.backend() else {
        unreachable!()
    };
    w.lose_device_after_ops(0);
    let mut w2 = w2;
    assert!(w2.render_or_fall_back(&cam, &options).is_err());
    assert_eq!(w2.kind(), BackendKind::Wgpu);
}
