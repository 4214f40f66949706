//! CPU renderer: background, determinism, supersampling, skips, depth and tone.

use glam::Vec3;
use nerf_asset_core::*;
use nerf_asset_cpu::testing::{random_asset, Shapes};
use nerf_asset_cpu::Cpu;

fn options(asset: &Asset) -> RenderOptions {
    let mut o = RenderOptions::from_asset(asset);
    o.background = [0.2, 0.4, 0.6];
    o
}

#[test]
fn rays_missing_the_box_are_exactly_background_and_renders_are_deterministic() {
    let asset = random_asset(&Shapes::small(), 61);
    let m = Cpu::new()
        .prepare(&Model::new(&asset, &Conventions::default()).unwrap())
        .unwrap();
    // Far camera: the box covers the middle of the image only.
    let cam = Camera::look_at(Vec3::new(6.0, 0.0, 0.0), Vec3::ZERO, 50.0, 37, 29);
    let o = options(&asset);
    let a = Cpu::new().render(&m, &cam, &o).unwrap();
    let b = Cpu::with_threads(1).unwrap().render(&m, &cam, &o).unwrap();
    assert_eq!(a.rgba, b.rgba, "thread count changes the image");
    assert_eq!(a.stats, b.stats);
    assert_eq!(a.stats.rays, 37 * 29);
    let corner = &a.rgba[0..4];
    assert_eq!(corner, &[0.2, 0.4, 0.6, 0.0]);
    assert!(a.stats.samples_evaluated > 0);
}
