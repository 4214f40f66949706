//! `nerf-asset-view`: the interactive viewer behind `nerf-asset view` — a winit window with a
//! wgpu surface and an egui panel, showing one asset from its default camera, orbiting within
//! the asset's camera ranges, rendering progressively (a reduced resolution while the camera
//! moves, refined to full resolution and the chosen spp when it rests), scriptable
//! (`--script`) and measurable (`--stats`).
//!
//! What it is for: [`run`] with [`ViewOptions`]; the pure parts are public for tests and
//! other viewers: [`controller`] (orbit camera state), [`scheduler`] (what to render next),
//! [`script`] and [`stats`]. What it is not: an engine — rendering, clamping rules and the
//! camera model are the facade's (`nerf-asset`); this crate names wgpu only for its window:
//! the surface, and drawing frames. The wgpu backend runs on the window's own device and
//! renders into a buffer there that the view draws from ([`device_frame`]: no readback); the
//! CPU backend's image is uploaded as a texture. The two switch at run time.

mod app;
pub mod controller;
mod device_frame;
mod gfx;
mod keys;
pub mod scheduler;
pub mod script;
pub mod stats;
mod worker;

use std::path::PathBuf;
use std::time::Duration;

use nerf_asset::{BackendChoice, CameraRequest, Conventions};

pub use keys::Key;

/// Everything `nerf-asset view` passes in.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    pub file: PathBuf,
    pub backend: BackendChoice,
    /// glTF node index of the extension node to show (default: the first).
    pub node: Option<usize>,
    pub conventions: Conventions,
    /// The starting camera, as `render`'s flags give it; `width`/`height` are the window's
    /// inner size in physical pixels.
    pub camera: CameraRequest,
    /// Render overrides, as `render`'s flags (None: the asset's).
    pub spp: u32,
    pub skips: bool,
    pub background: Option<[f32; 3]>,
    pub exposure: Option<f32>,
    pub gamma: Option<f32>,
    pub color_temperature: Option<f32>,
    /// The frame time to hold while the camera moves.
    pub target: Duration,
    pub script: Option<PathBuf>,
    pub stats: Option<PathBuf>,
    /// Whether the stats file and script captures may replace existing files (`--force`);
    /// the S key's screenshots always take a free name.
    pub overwrite: nerf_asset::Overwrite,
    /// Closes the window once cancelled (a Ctrl-C handler).
    pub quit: Option<nerf_asset::CancelToken>,
}

/// Errors of the viewer; each names the file or setting at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ViewError {
    #[error(transparent)]
    Engine(#[from] nerf_asset::Error),
    #[error("{}: {message}", path.display())]
    Script { path: PathBuf, message: String },
    #[error("window: {0}")]
    Window(String),
    /// An output (`--stats`, a capture) that could not be published; names the file.
    #[error(transparent)]
    Publish(#[from] nerf_asset_publish::PublishError),
    /// The script ran but something it asked for failed (a capture, a render).
    #[error("script: {0}")]
    Failed(String),
}

/// Opens the window and runs until it is closed (or the script ends).
pub fn run(options: ViewOptions) -> Result<(), ViewError> {
    app::run(options)
}
