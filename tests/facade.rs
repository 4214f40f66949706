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
