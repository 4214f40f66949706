//! `nerf-asset`: the facade users depend on — load an `ADOBE_nerf_asset`, render and query
//! it on the CPU or the GPU with the same results (SEMANTICS.md section 14).
//!
//! What it is for: re-exporting the format and core crates and both backends, and choosing
//! a backend at run time. What it is not: file formats (see [`format`]), conventions and
//! reference semantics (see [`core`]), or kernels (see [`cpu`], [`wgpu`]).
//!
//! Features: `cpu` (always available; the reference backend), `wgpu` (default; the GPU
//! backend through wgpu, on any adapter including Mesa's lavapipe).
//!
//! # Two ways in
//!
//! **Static dispatch** (library users who know their backend): use the backend type
//! directly through the [`Backend`] trait; a model prepared by one backend cannot be given
//! to another.
//! ```no_run
//! use nerf_asset::{Backend, Model, cpu::Cpu};
//! # fn demo(asset: &nerf_asset::Asset) -> Result<(), Box<dyn std::error::Error>> {
//! let model = Model::new(asset, &Default::default())?;
//! let cpu = Cpu::new();
//! let prepared = cpu.prepare(&model)?;
//! let sigma = cpu.spatial(&prepared, &[glam::Vec3::ZERO])?;
//! # let _ = sigma; Ok(()) }
//! ```
//!
//! **Runtime choice** (the CLI's `--backend cpu|wgpu|auto`): [`Renderer::new`] with a
//! [`BackendChoice`]. [`BackendChoice::Auto`] takes wgpu when an adapter exists and the
//! CPU otherwise; [`Renderer::backend_note`] says which and why. [`AnyBackend`] is the enum
//! behind it, itself a [`Backend`] (with [`AnyModel`]), so generic code (the compare tool,
//! the test suites) runs on either. [`adapters`] lists what wgpu sees (`nerf-asset adapters`).
//! ```no_run
//! use nerf_asset::{BackendChoice, Camera, RenderOptions, Renderer};
//! # fn demo(asset: &nerf_asset::Asset) -> Result<(), Box<dyn std::error::Error>> {
//! let r = Renderer::new(asset, BackendChoice::Auto, &Default::default())?;
//! eprintln!("{}", r.describe());
//! let cam = Camera::look_at(glam::Vec3::new(2.0, -2.0, 2.0), glam::Vec3::ZERO, 50.0, 64, 64);
//! let image = r.render(&cam, &RenderOptions::from_asset(asset))?;
//! # let _ = image; Ok(()) }
//! ```
//! For the CLI: parse `--backend` with `BackendChoice::from_str` ("cpu", "wgpu", "auto"),
//! select once with [`AnyBackend::select`] (device creation is the slow part), then build
//! one [`Renderer::with_backend`] per asset. `query` uses [`Renderer::spatial`] /
//! [`Renderer::view`] / [`Renderer::occupancy`], `bake` and `check-density` use
//! [`Renderer::density_nodes`]; exit code 2 on a [`BackendError::NoAdapter`] when `wgpu` was
//! demanded.

mod any;

pub use nerf_asset_core as core;
pub use nerf_asset_cpu as cpu;
pub use nerf_asset_format as format;
#[cfg(feature = "wgpu")]
pub use nerf_asset_wgpu as wgpu;

pub use any::{adapters, AdapterSummary, AnyBackend, AnyModel, BackendChoice, BackendKind};
pub use nerf_asset_core::{
    Asset, Backend, BackendError, Camera, CameraRequest, Conventions, CoreError, Image, Model,
    RenderOptions, RenderStats,
};

use glam::Vec3;

/// Errors of the facade.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Core(#[from] CoreError),
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error("unknown backend {0:?}: expected cpu, wgpu or auto")]
    UnknownBackend(String),
}

/// An asset prepared on a backend chosen at run time.
pub struct Renderer {
    backend: AnyBackend,
    model: AnyModel,
    core: Model,
    note: String,
    /// Chosen by `auto`: a device fault may move it to the CPU ([`Renderer::render_or_fall_back`]).
    auto: bool,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("backend", &self.backend.name())
            .field("note", &self.note)
            .finish()
    }
}

impl Renderer {
    /// Prepares `asset` under `conventions` on the chosen backend.
    pub fn new(
        asset: &Asset,
        choice: BackendChoice,
        conventions: &Conventions,
    ) -> Result<Renderer, Error> {
        let (backend, note) = AnyBackend::select(choice)?;
        let mut r = match Renderer::with_backend(backend, asset, conventions) {
            Err(Error::Backend(e)) if choice == BackendChoice::Auto && e.is_device_fault() => {
                let mut r =
                    Renderer::with_backend(AnyBackend::Cpu(cpu::Cpu::new()), asset, conventions)?;
                r.note = format!("auto: wgpu failed to prepare the model ({e}); using the cpu");
                r.auto = true;
                return Ok(r);
            }
            r => r?,
        };
        r.note = note;
        r.auto = choice == BackendChoice::Auto;
        Ok(r)
    }

    /// Prepares `asset` on an already selected backend (cheap to clone, shares its device).
    pub fn with_backend(
        backend: AnyBackend,
        asset: &Asset,
        conventions: &Conventions,
    ) -> Result<Renderer, Error> {
        let core = Model::new(asset, conventions)?;
        let model = backend.prepare(&core)?;
        let note = format!("{} backend requested", backend.kind());
        Ok(Renderer {
            backend,
            model,
            core,
            note,
            auto: false,
        })
    }

    /// Moves this renderer to the CPU backend after `fault` (a device fault on wgpu) when it
    /// was chosen by `auto`; returns whether it did. The note then says why.
    pub fn fall_back(&mut self, fault: &BackendError) -> Result<bool, BackendError> {
        if !self.auto || self.kind() != BackendKind::Wgpu || !fault.is_device_fault() {
            return Ok(false);
        }
        let adapter = self.backend.name();
        let backend = AnyBackend::Cpu(cpu::Cpu::new());
        self.model = backend.prepare(&self.core)?;
        self.backend = backend;
        self.note = format!("auto: {adapter} failed ({fault}); fell back to the cpu");
        Ok(true)
    }

    /// [`Renderer::render`] that, for a renderer chosen by `auto`, answers a device fault
    /// (device lost, out of device memory, a device limit) by moving to the CPU
    /// ([`Renderer::fall_back`]) and rendering there. A `wgpu` or `cpu` choice is never moved.
    pub fn render_or_fall_back(
        &mut self,
        camera: &Camera,
        options: &RenderOptions,
    ) -> Result<Image, BackendError> {
        match self.render(camera, options) {
            Err(e) if self.fall_back(&e)? => self.render(camera, options),
            r => r,
        }
    }

    /// Which backend runs, e.g. `wgpu: llvmpipe (Vulkan, ...) (auto: found an adapter)`.
    pub fn describe(&self) -> String {
        format!("{} ({})", self.backend.name(), self.note)
    }

    /// Why this backend was chosen (for `auto`: the adapter found, or why none was usable).
    pub fn backend_note(&self) -> &str {
        &self.note
    }

    pub fn backend(&self) -> &AnyBackend {
        &self.backend
    }

    pub fn kind(&self) -> BackendKind {
        self.backend.kind()
    }

    /// The backend-independent prepared model (shapes, `q_tau`, bbox, dt).
    pub fn model(&self) -> &Model {
        &self.core
    }

    /// The backend's prepared model, for [`Backend`] calls on [`Renderer::backend`].
    pub fn prepared(&self) -> &AnyModel {
        &self.model
    }

    pub fn render(&self, camera: &Camera, options: &RenderOptions) -> Result<Image, BackendError> {
        self.backend.render(&self.model, camera, options)
    }

    pub fn hash_indices(&self, pts: &[Vec3], level: usize) -> Result<Vec<[u32; 8]>, BackendError> {
        self.backend.hash_indices(&self.model, pts, level)
    }

    pub fn encode(&self, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        self.backend.encode(&self.model, pts)
    }

    pub fn spatial(&self, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        self.backend.spatial(&self.model, pts)
    }

    pub fn view(&self, feats: &[f32], dirs: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        self.backend.view(&self.model, feats, dirs)
    }

    pub fn density_nodes(&self, shape: [usize; 3]) -> Result<Vec<f32>, BackendError> {
        self.backend.density_nodes(&self.model, shape)
    }

    pub fn occupancy(&self, pts: &[Vec3]) -> Result<Vec<bool>, BackendError> {
        self.backend.occupancy(&self.model, pts)
    }
}
