//! `nerf-asset adapters`: the GPU adapters wgpu sees, and which one `--backend auto` takes.

use anyhow::Result;
use nerf_asset::{BackendChoice, Engine};

use crate::exit::Status;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    let list = nerf_asset::adapters();
    let auto = match Engine::new(BackendChoice::Auto) {
        Ok(engine) => format!("{} ({})", engine.name(), engine.note()),
        Err(e) => format!("error: {e:#}"),
    };
    if args.json {
        let v: Vec<_> = list
            .iter()
            .map(|a| {
                serde_json::json!({
                    "name": a.name,
                    "backend": a.backend,
                    "driver": a.driver,
                    "driver_info": a.driver_info,
                    "device_type": a.device_type,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "adapters": v, "auto": auto }))?
        );
    } else {
        if list.is_empty() {
            println!("no GPU adapters found (install Mesa's lavapipe: apt-get install mesa-vulkan-drivers)");
        }
        for (i, a) in list.iter().enumerate() {
            println!("{i}: {}", a.describe());
        }
        println!("--backend auto: {auto}");
    }
    Ok(Status::Success)
}
