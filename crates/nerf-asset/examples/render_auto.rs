//! Runtime choice: `cargo run -p nerf-asset --example render_auto -- FILE.gltf [cpu|wgpu|auto]`
//! renders on the chosen backend (auto: wgpu when an adapter exists) and says which ran.

use nerf_asset::core::{resolve_orbit, CameraRequest};
use nerf_asset::{BackendChoice, Camera, RenderOptions, Renderer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: render_auto FILE.gltf [cpu|wgpu|auto]")?;
    let choice: BackendChoice = args.next().as_deref().unwrap_or("auto").parse()?;
    for a in nerf_asset::adapters() {
        println!("adapter: {a:?}");
    }
    let loaded = nerf_asset::format::Document::from_path(&path, &Default::default())?;
    let asset = &loaded
        .document
        .nodes
        .first()
        .ok_or("no ADOBE_nerf_asset node")?
        .asset;
    let r = Renderer::new(asset, choice, &Default::default())?;
    println!("{}", r.describe());
    let req = CameraRequest {
        width: 64,
        height: 64,
        ..Default::default()
    };
    let (params, _) = resolve_orbit(asset, &req);
    let image = r.render(
        &Camera::orbit(&params, 64, 64),
        &RenderOptions::from_asset(asset),
    )?;
    println!("{:?}", image.stats);
    Ok(())
}
