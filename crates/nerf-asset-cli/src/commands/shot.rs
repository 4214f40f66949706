//! The flags `render` and `view` share: image size, samples, camera, colour, node, backend,
//! skips. One struct flattened into both, so the two commands read and check them alike.

use anyhow::{anyhow, Result};
use nerf_asset::{CameraRequest, CoreError, FrameRequest};

use crate::compute::ComputeArgs;

#[derive(clap::Args, Debug)]
pub struct ShotArgs {
    /// Image (or window) width in pixels.
    #[arg(long, default_value_t = 800)]
    pub width: u32,
    /// Image (or window) height in pixels.
    #[arg(long, default_value_t = 800)]
    pub height: u32,
    /// Samples per pixel: a perfect square (1, 4, 9, ...), stratified.
    #[arg(long, default_value_t = 1)]
    pub spp: u32,
    // Every number takes a leading minus (`--elev -10`): clap would otherwise read it as a
    // flag. Values that must be positive then get our own range message, not clap's.
    /// Camera distance (default: the asset's camera_dist).
    #[arg(long, allow_negative_numbers = true)]
    pub dist: Option<f32>,
    /// Camera elevation in degrees, negative below the horizon (default: the asset's
    /// camera_elev).
    #[arg(long, allow_negative_numbers = true)]
    pub elev: Option<f32>,
    /// Camera azimuth in degrees, either sense (default: the asset's camera_azim).
    #[arg(long, allow_negative_numbers = true)]
    pub azim: Option<f32>,
    /// Look-at point X,Y,Z in the asset frame, e.g. -0.1,0,0.2 (default: the asset's
    /// camera_lookat_xyz).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub lookat: Option<[f32; 3]>,
    /// Vertical field of view in degrees.
    #[arg(long, allow_negative_numbers = true, default_value_t = nerf_asset::core::camera::DEFAULT_FOV_DEG)]
    pub fov: f32,
    /// Background R,G,B in [0, 1] (default: the asset's background_color).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub background: Option<[f32; 3]>,
    /// Exposure in stops, negative to darken (default: the asset's exposure).
    #[arg(long, allow_negative_numbers = true)]
    pub exposure: Option<f32>,
    /// Gamma (default: the asset's gamma).
    #[arg(long, allow_negative_numbers = true)]
    pub gamma: Option<f32>,
    /// Colour temperature in kelvin (default: the asset's color_temperature).
    #[arg(long, allow_negative_numbers = true)]
    pub color_temperature: Option<f32>,
    /// glTF node index of the extension node to use (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Turn off distance and occupancy skipping (the brute-force reference).
    #[arg(long)]
    pub no_skip: bool,
    /// Do not clamp camera values to the asset's *_minmax ranges.
    #[arg(long)]
    pub unclamped: bool,
}

impl ShotArgs {
    /// Range checks clap cannot express: the engine's own [`FrameRequest::check`] (the
    /// server's /render and the viewer apply the same), its messages naming our flags.
    pub fn check(&self) -> Result<()> {
        self.frame().check().map_err(flag_error)
    }

    /// The frame these flags ask for (no depth).
    pub fn frame(&self) -> FrameRequest {
        FrameRequest {
            camera: self.camera(),
            background: self.background,
            exposure: self.exposure,
            gamma: self.gamma,
            color_temperature: self.color_temperature,
            spp: Some(self.spp),
            no_skip: self.no_skip,
            depth: false,
        }
    }

    /// The camera these flags ask for; the engine fills the asset's defaults and clamps.
    pub fn camera(&self) -> CameraRequest {
        CameraRequest {
            dist: self.dist,
            elev: self.elev,
            azim: self.azim,
            lookat: self.lookat,
            fov_deg: Some(self.fov),
            width: self.width,
            height: self.height,
            unclamped: self.unclamped,
        }
    }
}

/// The engine's option error as the flag the user typed (`dist` -> `--dist`).
pub fn flag_error(e: nerf_asset::Error) -> anyhow::Error {
    match e {
        nerf_asset::Error::Core(CoreError::Option { option, message }) => {
            let flag = match option {
                "size" => "width/--height".to_string(),
                o => o.replace('_', "-"),
            };
            anyhow!("--{flag}: {message}")
        }
        other => other.into(),
    }
}

/// `X,Y,Z` (commas or spaces).
pub fn parse_vec3(s: &str) -> std::result::Result<[f32; 3], String> {
    let parts: Vec<&str> = s.split([',', ' ']).filter(|p| !p.is_empty()).collect();
    if parts.len() != 3 {
        return Err(format!("expected three numbers X,Y,Z, got {s:?}"));
    }
    let mut v = [0.0f32; 3];
    for (o, p) in v.iter_mut().zip(parts) {
        *o = p
            .parse::<f32>()
            .map_err(|_| format!("{p:?} is not a number"))?;
        if !o.is_finite() {
            return Err(format!("{p:?} is not finite"));
        }
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        shot: ShotArgs,
    }

    fn check(args: &[&str]) -> Result<()> {
        let cli = Cli::try_parse_from(std::iter::once("t").chain(args.iter().copied()))
            .map_err(|e| anyhow!("{e}"))?;
        cli.shot.check()
    }

    #[test]
    fn checks_name_the_flag() {
        assert!(check(&[]).is_ok());
        for (args, flag) in [
            (&["--dist", "-1"][..], "--dist:"),
            (&["--fov", "180"][..], "--fov:"),
            (&["--gamma", "0"][..], "--gamma:"),
            (&["--color-temperature", "-5"][..], "--color-temperature:"),
            (&["--background", "2,0,0"][..], "--background:"),
            (&["--spp", "3"][..], "--spp:"),
            (&["--width", "0"][..], "--width/--height:"),
        ] {
            let e = check(args).unwrap_err().to_string();
            assert!(e.starts_with(flag), "{args:?}: {e}");
        }
    }

    #[test]
    fn vec3_parsing() {
        assert_eq!(parse_vec3("1,2,-3").unwrap(), [1.0, 2.0, -3.0]);
        assert_eq!(parse_vec3("0.5 0.5 0.5").unwrap(), [0.5; 3]);
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,x,2").is_err());
        assert!(parse_vec3("1,inf,2").is_err());
    }
}
