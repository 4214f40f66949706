//! `nerf-asset view`: the interactive viewer (crates/nerf-asset-view); this module only turns
//! flags into its options.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Result};

use super::shot::ShotArgs;
use crate::exit::Status;

#[derive(clap::Args, Debug)]
#[command(after_help = "\
Controls: left-drag orbits, wheel or right-drag zooms, middle- or shift-drag pans; R resets to
the asset's camera, S writes nerf-asset-view-N.png (the pixels `render` gives at that camera),
F toggles the frame-time overlay, Esc or Q quits. Drop a .gltf/.glb on the window to open it;
the open file is reloaded when it changes on disk.")]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Image size, refinement spp (reached once the camera rests), camera, colour, node,
    /// backend and skips, as `render` takes them.
    #[command(flatten)]
    pub shot: ShotArgs,
    /// Frame rate to hold while the camera moves (sets the reduced resolution).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f32,
    /// Run a list of events (drag, pan, scroll, key, set, wait, capture, drop) and exit.
    #[arg(long, value_name = "FILE.json")]
    pub script: Option<PathBuf>,
    /// Write per-frame times, resolutions and times to convergence on exit.
    #[arg(long, value_name = "FILE.json")]
    pub stats: Option<PathBuf>,
    /// Let --stats and the script's captures replace existing files.
    #[arg(long)]
    pub force: bool,
}

fn check(args: &Args) -> Result<()> {
    args.shot.check()?;
    if !(args.fps > 0.0 && args.fps.is_finite()) {
        bail!("--fps: {} must be a positive number", args.fps);
    }
    Ok(())
}

pub fn run(args: &Args) -> Result<Status> {
    check(args)?;
    let shot = &args.shot;
    let options = nerf_asset_view::ViewOptions {
        file: args.file.clone(),
        backend: shot.compute.backend.into(),
        node: shot.node,
        conventions: shot.compute.conventions()?,
        camera: shot.camera(),
        spp: shot.spp,
        skips: !shot.no_skip,
        background: shot.background,
        exposure: shot.exposure,
        gamma: shot.gamma,
        color_temperature: shot.color_temperature,
        target: Duration::from_secs_f32(1.0 / args.fps),
        script: args.script.clone(),
        stats: args.stats.clone(),
        overwrite: nerf_asset::Overwrite::from_force(args.force),
        // Ctrl-C in the terminal closes the window.
        quit: Some(crate::cancel::token().clone()),
    };
    nerf_asset_view::run(options)?;
    Ok(Status::Success)
}
