//! Render an asset: `cargo run -p nerf-asset --example render -- FILE.gltf OUT.png`
//! opens the file, renders its default view at 512 x 512 on the CPU and saves the PNG.

use nerf_asset::Engine;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(path), Some(out)) = (args.next(), args.next()) else {
        return Err("usage: render FILE.gltf OUT.png".into());
    };
    let file = nerf_asset::open(&path)?;
    let mut scene = Engine::cpu().prepare(file.asset(), &Default::default())?;
    let image = scene.render_default(512, 512)?;
    nerf_asset::save_png(&image, &out, nerf_asset::Overwrite::Force)?;
    println!(
        "wrote {out} ({} samples evaluated)",
        image.stats.samples_evaluated
    );
    Ok(())
}
