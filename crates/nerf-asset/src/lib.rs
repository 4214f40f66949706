//! `nerf-asset`: the engine every nerf-asset front end runs on — open an `ADOBE_nerf_asset`
//! glTF file, choose a backend once (CPU or GPU, with the same results within SEMANTICS.md
//! section 14), prepare the asset, then render, query, bake and probe it, with progress,
//! cancellation and the `auto` device-fault fallback.
//!
//! What it is for: [`open`] (an [`AssetFile`]), [`Engine`] (the backend chosen by
//! [`BackendChoice`]: `cpu`, `wgpu` or `auto`), [`Scene`] (an asset prepared on an engine),
//! [`SharedScene`] (a scene many threads compute on, falling back once),
//! [`Control`] (a [`CancelToken`] and a progress callback for long work), [`CameraRanges`]
//! (the orbit clamping every viewer shares), [`FrameRequest`] (a frame's overrides, checked
//! and resolved), [`save_png`], a wgpu engine on a caller's device with the
//! `FrameBuffer`s it renders into (a viewer's window), and re-exports of the format and core
//! crates. The backends themselves are not re-exported: front ends reach them only through
//! [`Engine`] and [`AnyBackend`]. What it is not: file formats beyond opening and PNG output
//! (see [`format`]), conventions and reference semantics (see [`core`]), kernels (the
//! `nerf-asset-cpu` and `nerf-asset-wgpu` crates), or the table formats, bakes, turntables
//! and reports of `nerf-asset-tools`.
//!
//! Features: `cpu` (always available; the reference backend), `wgpu` (default; the GPU
//! backend through wgpu, on any adapter including Mesa's lavapipe).
//!
//! # Render an asset
//!
//! ```
//! use nerf_asset::{BackendChoice, Engine};
//! # let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/valid/two-spheres.gltf");
//! let file = nerf_asset::open(path)?;
//! let engine = Engine::new(BackendChoice::Auto)?;
//! eprintln!("{}: {}", engine.name(), engine.note());
//! let mut scene = engine.prepare(file.asset(), &Default::default())?;
//! let image = scene.render_default(64, 64)?;
//! # let out = std::env::temp_dir().join(format!("nerf-asset-doc-{}.png", std::process::id()));
//! nerf_asset::save_png(&image, &out, nerf_asset::Overwrite::Force)?;
//! # std::fs::remove_file(&out).unwrap();
//! # Ok::<(), nerf_asset::Error>(())
//! ```
//!
//! # What `auto` means
//!
//! [`BackendChoice::Auto`] takes wgpu on a hardware adapter, or on the adapter
//! `NERF_ASSET_ADAPTER` names (even a software one); with only a software adapter (lavapipe,
//! llvmpipe) or none it takes the CPU, which is faster than a software GPU.
//! [`Engine::note`] says which and why. Under `auto`, a device fault on wgpu (device lost,
//! out of device memory, a device limit) moves the work to the CPU with one note
//! ([`Engine::on_note`]); `cpu` and `wgpu` are never moved.
//!
//! # Cancel a long render
//!
//! ```
//! use nerf_asset::{BackendError, CancelToken, Control, Engine, Error};
//! # let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/valid/two-spheres.gltf");
//! let file = nerf_asset::open(path)?;
//! let mut scene = Engine::cpu().prepare(file.asset(), &Default::default())?;
//! let token = CancelToken::new();
//! // Cancel from the progress callback after the first tile (a UI thread would do it on input).
//! let stop = |done: usize, _total: usize| if done >= 1 { token.cancel() };
//! let control = Control::new().cancel(&token).progress(&stop);
//! let camera = scene.default_camera(256, 256);
//! let result = scene.render(&camera, &scene.default_options(), &control);
//! assert!(matches!(result, Err(Error::Backend(BackendError::Cancelled))));
//! # Ok::<(), nerf_asset::Error>(())
//! ```
//!
//! # Static dispatch
//!
//! Generic code (the tools, the test suites) runs on any backend through the [`Backend`]
//! trait; a model prepared by one backend cannot be given to another. [`AnyBackend`] is the
//! enum behind [`Engine`] ([`Engine::backend`]), itself a [`Backend`] (with [`AnyModel`]).
//! ```
//! use nerf_asset::{Backend, Engine, Model};
//! # let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/valid/two-spheres.gltf");
//! let file = nerf_asset::open(path)?;
//! let model = Model::new(file.asset(), &Default::default())?;
//! let engine = Engine::cpu_threads(2)?;
//! let cpu = engine.backend();
//! let prepared = cpu.prepare(&model)?;
//! let raw = cpu.spatial(&prepared, &[glam::Vec3::ZERO])?;
//! assert_eq!(raw.len(), model.spatial_outputs());
//! # Ok::<(), nerf_asset::Error>(())
//! ```

mod any;
mod choice;
#[cfg(feature = "wgpu")]
mod device;
mod engine;
mod fault;
mod file;
mod frame;
mod orbit;
mod png;
mod scene;
mod shared;

use std::path::PathBuf;

pub use nerf_asset_core as core;
/// The CPU encoder's corner kernel (indices, weights, prefetch) and its AVX2 dispatch, for the
/// trainer's gather, scatter and MLP loops: one implementation of SEMANTICS.md section 4 for
/// rendering and training.
pub use nerf_asset_cpu::{avx2, corners};
pub use nerf_asset_format as format;

pub use any::{adapters, AdapterSummary, AnyBackend, AnyModel, BackendKind};
pub use choice::BackendChoice;
#[cfg(feature = "wgpu")]
pub use device::FrameBuffer;
pub use engine::Engine;
pub use fault::DeviceFault;
pub use file::{open, AssetFile};
pub use frame::{FrameRequest, ResolvedFrame, MAX_FRAME_PIXELS};
pub use nerf_asset_core::{
    resolve_orbit, Asset, Backend, BackendError, Camera, CameraRequest, CancelToken, Control,
    Conventions, CoreError, Image, Model, OrbitParams, ProgressFn, QueryOutput, RenderOptions,
    RenderStats,
};
pub use nerf_asset_format::{FormatError, Limits, Overwrite};
pub use orbit::{CameraRanges, UNCLAMPED_ELEV_LIMIT};
pub use png::{
    encode_png, encode_png_with, quantize16, quantize8, save_png, BitDepth, FloatImage,
    PngCompression, PngError,
};
pub use scene::Scene;
pub use shared::SharedScene;

/// Errors of the engine. Backend and core errors stay typed ([`Error::Backend`] carries
/// [`BackendError::Cancelled`] when a [`CancelToken`] stopped the work).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    Core(#[from] CoreError),
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error("unknown backend {0:?}: expected cpu, wgpu or auto")]
    UnknownBackend(String),
    /// A file that opened but cannot be used as asked (a directory, no extension node, a
    /// node that does not carry the extension).
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Png(#[from] PngError),
}

impl Error {
    /// Whether a [`CancelToken`] stopped the work.
    pub fn is_cancelled(&self) -> bool {
        matches!(self, Error::Backend(BackendError::Cancelled))
    }
}
