//! `nerf-asset view`: the interactive viewer (crates/nerf-asset-view); this module only turns
//! flags into its options.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Result};
use nerf_asset::CameraRequest;

use super::render::parse_vec3;
use crate::compute::ComputeArgs;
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
    /// Window width in pixels.
    #[arg(long, default_value_t = 800)]
    pub width: u32,
    /// Window height in pixels.
    #[arg(long, default_value_t = 800)]
    pub height: u32,
    /// Samples per pixel the view refines to once the camera rests: a perfect square.
    #[arg(long, default_value_t = 1)]
    pub spp: u32,
    /// Camera distance (default: the asset's camera_dist).
    #[arg(long, allow_negative_numbers = true)]
    pub dist: Option<f32>,
    /// Camera elevation in degrees (default: the asset's camera_elev).
    #[arg(long, allow_negative_numbers = true)]
    pub elev: Option<f32>,
    /// Camera azimuth in degrees (default: the asset's camera_azim).
    #[arg(long, allow_negative_numbers = true)]
    pub azim: Option<f32>,
    /// Look-at point X,Y,Z in the asset frame (default: the asset's camera_lookat_xyz).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub lookat: Option<[f32; 3]>,
    /// Vertical field of view in degrees.
    #[arg(long, allow_negative_numbers = true, default_value_t = nerf_asset::core::camera::DEFAULT_FOV_DEG)]
    pub fov: f32,
    /// Background R,G,B in [0, 1] (default: the asset's background_color).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub background: Option<[f32; 3]>,
    /// Exposure in stops (default: the asset's exposure).
    #[arg(long, allow_negative_numbers = true)]
    pub exposure: Option<f32>,
    /// Gamma (default: the asset's gamma).
    #[arg(long, allow_negative_numbers = true)]
    pub gamma: Option<f32>,
    /// Colour temperature in kelvin (default: the asset's color_temperature).
    #[arg(long, allow_negative_numbers = true)]
    pub color_temperature: Option<f32>,
    /// glTF node index of the extension node to show (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Turn off distance and occupancy skipping.
    #[arg(long)]
    pub no_skip: bool,
    /// Do not clamp camera values to the asset's *_minmax ranges.
    #[arg(long)]
    pub unclamped: bool,
    /// Frame rate to hold while the camera moves (sets the reduced resolution).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f32,
    /// Run a list of events (drag, pan, scroll, key, set, wait, capture, drop) and exit.
    #[arg(long, value_name = "FILE.json")]
    pub script: Option<PathBuf>,
    /// Write per-frame times, resolutions and times to convergence on exit.
    #[arg(long, value_name = "FILE.json")]
    pub stats: Option<PathBuf>,
}

fn check(args: &Args) -> Result<()> {
    super::common::check_image_args(args.width, args.height, args.spp)?;
    if !(args.fov > 0.0 && args.fov < 180.0) {
        bail!("--fov: {} must be in (0, 180) degrees", args.fov);
    }
    if !(args.fps > 0.0 && args.fps.is_finite()) {
        bail!("--fps: {} must be a positive number", args.fps);
    }
    for (name, v) in [
        ("--dist", args.dist),
        ("--elev", args.elev),
        ("--azim", args.azim),
        ("--exposure", args.exposure),
        ("--gamma", args.gamma),
        ("--color-temperature", args.color_temperature),
    ] {
        if v.is_some_and(|v| !v.is_finite()) {
            bail!("{name}: {} is not a finite number", v.unwrap_or_default());
        }
    }
    if args.gamma.is_some_and(|g| g <= 0.0) {
        bail!("--gamma: must be > 0");
    }
    if args.color_temperature.is_some_and(|t| t <= 0.0) {
        bail!("--color-temperature: must be > 0");
    }
    if args.dist.is_some_and(|d| d <= 0.0) {
        bail!("--dist: must be > 0");
    }
    if let Some(b) = args.background {
        if b.iter().any(|c| !(0.0..=1.0).contains(c)) {
            bail!("--background: {},{},{} is outside [0, 1]", b[0], b[1], b[2]);
        }
    }
    Ok(())
}

pub fn run(args: &Args) -> Result<Status> {
    check(args)?;
    let options = nerf_asset_view::ViewOptions {
        file: args.file.clone(),
        backend: args.compute.backend.into(),
        node: args.node,
        conventions: args.compute.conventions()?,
        camera: CameraRequest {
            dist: args.dist,
            elev: args.elev,
            azim: args.azim,
            lookat: args.lookat,
            fov_deg: Some(args.fov),
            width: args.width,
            height: args.height,
            unclamped: args.unclamped,
        },
        spp: args.spp,
        skips: !args.no_skip,
        background: args.background,
        exposure: args.exposure,
        gamma: args.gamma,
        color_temperature: args.color_temperature,
        target: Duration::from_secs_f32(1.0 / args.fps),
        script: args.script.clone(),
        stats: args.stats.clone(),
        // Ctrl-C in the terminal closes the window.
        quit: Some(crate::cancel::token().clone()),
    };
    nerf_asset_view::run(options)?;
    Ok(Status::Success)
}
