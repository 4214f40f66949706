//! Static dispatch on the CPU backend: `cargo run -p nerf-asset --example render_cpu -- FILE.gltf`
//! prints the mean colour of a 64 x 64 render from the asset's default camera.

use nerf_asset::core::{resolve_orbit, CameraRequest};
use nerf_asset::cpu::Cpu;
use nerf_asset::{Backend, Camera, Model, RenderOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: render_cpu FILE.gltf")?;
    let loaded = nerf_asset::format::Document::from_path(&path, &Default::default())?;
    let asset = &loaded
        .document
        .nodes
        .first()
        .ok_or("no ADOBE_nerf_asset node")?
        .asset;
    let model = Model::new(asset, &Default::default())?;
    let cpu = Cpu::new();
    let prepared = cpu.prepare(&model)?;
    let req = CameraRequest {
        width: 64,
        height: 64,
        ..Default::default()
    };
    let (params, _) = resolve_orbit(asset, &req);
    let image = cpu.render(
        &prepared,
        &Camera::orbit(&params, 64, 64),
        &RenderOptions::from_asset(asset),
    )?;
    let mean: f32 = image
        .rgba
        .chunks(4)
        .map(|p| p[0] + p[1] + p[2])
        .sum::<f32>()
        / (3 * 64 * 64) as f32;
    println!("{}: mean colour {mean:.4}, {:?}", cpu.name(), image.stats);
    Ok(())
}
