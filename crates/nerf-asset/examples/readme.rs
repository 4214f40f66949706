use nerf_asset::{BackendChoice, Engine};

fn main() -> Result<(), nerf_asset::Error> {
    // Open the file, choose a backend once (auto: a hardware GPU, else the CPU), prepare.
    let file = nerf_asset::open("fixtures/valid/two-spheres.gltf")?;
    let engine = Engine::new(BackendChoice::Auto)?;
    println!("{}: {}", engine.name(), engine.note());
    let mut scene = engine.prepare(file.asset(), &Default::default())?;
    // Render the asset's default view and save it.
    let image = scene.render_default(256, 256)?;
    nerf_asset::save_png(&image, "two-spheres-256.png", nerf_asset::Overwrite::Force)?;
    // Query the network: named, point-major arrays (sigma, diffuse, color, ...).
    let q = scene.query(&[glam::Vec3::ZERO], Some(&[glam::Vec3::Z]))?;
    println!("sigma {:?}, color {:?}", q.sigma, q.color);
    Ok(())
}
