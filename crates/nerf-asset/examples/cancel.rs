//! Cancel a long render: `cargo run -p nerf-asset --example cancel -- FILE.gltf [auto|cpu|wgpu]`
//! starts a 2048 x 2048, 16 spp render with a progress line, cancels it from another thread
//! after 300 ms (as a viewer does on input), and shows the typed `Cancelled` error.

use std::time::{Duration, Instant};

use nerf_asset::{BackendChoice, CancelToken, Control, Engine};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: cancel FILE.gltf [auto|cpu|wgpu]")?;
    let choice: BackendChoice = args.next().as_deref().unwrap_or("auto").parse()?;
    let file = nerf_asset::open(&path)?;
    let mut scene = Engine::new(choice)?.prepare(file.asset(), &Default::default())?;
    let camera = scene.default_camera(2048, 2048);
    let mut options = scene.default_options();
    options.spp = 16;
    let token = CancelToken::new();
    let canceller = token.clone();
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        canceller.cancel();
    });
    let progress = |done: usize, total: usize| eprint!("\r{done} / {total} pixels");
    let start = Instant::now();
    let result = scene.render(
        &camera,
        &options,
        &Control::new().cancel(&token).progress(&progress),
    );
    eprintln!();
    match result {
        Err(e) if e.is_cancelled() => println!(
            "cancelled after {:.0} ms on {}",
            start.elapsed().as_secs_f64() * 1e3,
            scene.name()
        ),
        Err(e) => return Err(e.into()),
        Ok(_) => println!("finished before the cancel arrived"),
    }
    Ok(())
}
