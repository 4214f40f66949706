//! Pick a backend: `cargo run -p nerf-asset --example render_auto -- FILE.gltf [cpu|wgpu|auto] [OUT.png]`
//! renders the asset's default view on the chosen backend, says which ran and why, and saves
//! the PNG.

use nerf_asset::{BackendChoice, Engine};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: render_auto FILE.gltf [cpu|wgpu|auto] [OUT.png]")?;
    let choice: BackendChoice = args.next().as_deref().unwrap_or("auto").parse()?;
    let out = args.next().unwrap_or_else(|| "render_auto.png".into());
    for a in nerf_asset::adapters() {
        println!("adapter: {}", a.describe());
    }
    let file = nerf_asset::open(&path)?;
    let engine = Engine::new(choice)?.on_note(|n| eprintln!("note: {n}"));
    println!("{}: {}", engine.name(), engine.note());
    let mut scene = engine.prepare(file.asset(), &Default::default())?;
    let image = scene.render_default(256, 256)?;
    nerf_asset::save_png(&image, &out, nerf_asset::Overwrite::Force)?;
    println!("wrote {out}: {:?} on {}", image.stats, scene.name());
    Ok(())
}
