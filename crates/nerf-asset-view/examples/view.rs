//! The viewer without the CLI: `cargo run -p nerf-asset-view --example view -- FILE
//! [--backend cpu|wgpu|auto] [--size WxH] [--script S.json] [--stats T.json] [--force]`.

use std::path::PathBuf;
use std::process::ExitCode;

use nerf_asset::{BackendChoice, CameraRequest};
use nerf_asset_view::{scheduler, ViewOptions};

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let mut opts = ViewOptions {
        file: PathBuf::new(),
        backend: BackendChoice::Auto,
        node: None,
        conventions: Default::default(),
        camera: CameraRequest {
            fov_deg: Some(50.0),
            width: 800,
            height: 800,
            ..Default::default()
        },
        spp: 1,
        skips: true,
        background: None,
        exposure: None,
        gamma: None,
        color_temperature: None,
        target: scheduler::DEFAULT_TARGET,
        script: None,
        stats: None,
        overwrite: nerf_asset::Overwrite::Never,
        quit: None,
    };
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_default();
        match a.as_str() {
            "--backend" => {
                opts.backend = match value().as_str() {
                    "cpu" => BackendChoice::Cpu,
                    "wgpu" => BackendChoice::Wgpu,
                    _ => BackendChoice::Auto,
                }
            }
            "--size" => {
                let v = value();
                let (w, h) = v.split_once('x').unwrap_or(("800", "800"));
                opts.camera.width = w.parse().unwrap_or(800);
                opts.camera.height = h.parse().unwrap_or(800);
            }
            "--script" => opts.script = Some(value().into()),
            "--stats" => opts.stats = Some(value().into()),
            "--force" => opts.overwrite = nerf_asset::Overwrite::Force,
            _ => opts.file = a.into(),
        }
    }
    match nerf_asset_view::run(opts) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
