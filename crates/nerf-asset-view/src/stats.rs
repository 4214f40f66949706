//! `--stats FILE.json`: per-frame times, the resolution used, and the time to convergence.

use std::path::Path;
use std::time::Duration;

use nerf_asset::Overwrite;
use serde::Serialize;

use crate::scheduler::Stage;
use crate::ViewError;

/// One rendered (not cancelled) frame.
#[derive(Debug, Clone, Serialize)]
pub struct Frame {
    /// Seconds since the window opened, when the frame was shown.
    pub at_s: f64,
    /// Render time, milliseconds.
    pub render_ms: f64,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// `moving`, `full` or `refine`.
    pub stage: &'static str,
    pub backend: String,
    /// Drawn from the device buffer it was rendered into (a wgpu frame: no readback).
    pub on_device: bool,
    /// Resident memory of the process when the frame was shown, bytes (Linux; 0 elsewhere).
    pub rss_bytes: u64,
}

/// Everything `--stats` writes.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Stats {
    pub window: [u32; 2],
    pub frames: Vec<Frame>,
    /// Seconds from the last input to convergence, one entry per convergence.
    pub convergence_s: Vec<f64>,
    /// Seconds from the last input to the first full-resolution 1 spp frame.
    pub full_resolution_s: Vec<f64>,
    /// Refinements cancelled by input.
    pub cancelled: u64,
    /// Frames the window presented (UI included).
    pub presented: u64,
    /// Errors the window showed (a bad file dropped or reloaded, a failed render).
    pub errors: Vec<String>,
    /// Every capture and screenshot written.
    pub captures: Vec<Capture>,
    /// Every window capture written (`capture_window`).
    pub window_captures: Vec<WindowCapture>,
    /// Median render time of the moving frames, milliseconds.
    pub median_moving_ms: Option<f64>,
}

pub fn stage_name(stage: Stage) -> &'static str {
    match stage {
        Stage::Moving => "moving",
        Stage::Full => "full",
        Stage::Refine => "refine",
        Stage::Converged => "converged",
    }
}

impl Stats {
    pub fn finish(&mut self) {
        let mut moving: Vec<f64> = self
            .frames
            .iter()
            .filter(|f| f.stage == "moving")
            .map(|f| f.render_ms)
            .collect();
        moving.sort_by(f64::total_cmp);
        self.median_moving_ms = (!moving.is_empty()).then(|| moving[moving.len() / 2]);
    }

    /// Publishes the statistics as pretty JSON at `path` (replacing a file there only
    /// under [`Overwrite::Force`]).
    pub fn write(&self, path: &Path, overwrite: Overwrite) -> Result<(), ViewError> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| ViewError::Failed(format!("{}: {e}", path.display())))?;
        Ok(nerf_asset_publish::publish_bytes(
            path,
            (text + "\n").as_bytes(),
            overwrite,
        )?)
    }
}

pub fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The process's resident set size from /proc/self/statm (0 where unavailable).
pub fn rss_bytes() -> u64 {
    let Ok(text) = std::fs::read_to_string("/proc/self/statm") else {
        return 0;
    };
    let pages: u64 = text
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or(0);
    pages * 4096
}

/// A capture of the whole window as presented.
#[derive(Debug, Clone, Serialize)]
pub struct WindowCapture {
    pub path: std::path::PathBuf,
    /// Where the settings panel was, physical pixels `[x0, y0, x1, y1]` (the rest of the
    /// window is the 3D view).
    pub panel: [u32; 4],
}

/// A capture or screenshot and the camera and options it shows, so that `render` can be
/// run at the same camera (tests, reproducible screenshots).
#[derive(Debug, Clone, Serialize)]
pub struct Capture {
    pub path: std::path::PathBuf,
    pub dist: f32,
    pub elev: f32,
    pub azim: f32,
    pub lookat: [f32; 3],
    pub fov: f32,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub skips: bool,
    pub background: [f32; 3],
    pub exposure: f32,
    pub gamma: f32,
    pub color_temperature: f32,
    pub backend: String,
    /// glTF node index shown.
    pub node: usize,
}
