//! `nerf-asset-cpu`: the CPU reference backend of nerf-asset (rayon).
//!
//! What it is for: every stage of SEMANTICS.md (hash-grid encoding, both MLPs, sample
//! colour, grid sampling and occupancy) batched and parallel, the per-point [`Cpu::query`]
//! behind the CLI's `query`, and the ray-marching renderer ([`Backend::render_controlled`]).
//! It is the reference the GPU backend is compared against. What it is not: no file I/O,
//! no CLI, no GPU code; it depends on the format and core crates only.
//!
//! Speed: the f16 hash table is read in place (lookups are cache-miss bound, so half the
//! footprint beats pre-decoding to f32) with per-level prefetch; samples are evaluated in
//! structure-of-arrays batches of 64 lanes whose layer loops autovectorize, instantiated
//! twice (generic SSE2, and AVX2 + FMA + F16C chosen at run time, see `simd`). The march
//! takes 8 rays a step in SIMD lanes (`render::lanes`), bit-identical to the one-ray march
//! that `RenderOptions::block_skip = false` keeps as its reference.
//! `NERF_ASSET_CPU_NO_SIMD=1` forces the generic path. [`corners`] makes the encoder's corner
//! kernel public (the trainer gathers and scatters with it), [`avx2`] the dispatch.

// Channel and lane loops index several arrays at once, mirroring SEMANTICS.md's formulas.
#![allow(clippy::needless_range_loop)]

pub mod avx2;
mod batch;
pub mod corners;
mod huge;
mod prepared;
mod render;
mod simd;
mod stages;

use std::sync::Arc;

use glam::Vec3;
use nerf_asset_core::{Backend, BackendError, Camera, Control, Image, Model, RenderOptions};

pub use nerf_asset_core::QueryOutput;
pub use prepared::CpuModel;
pub use render::{tile_count, TILE};

/// The CPU backend. Cheap to clone; runs on rayon's global pool unless built with
/// [`Cpu::with_threads`].
#[derive(Clone, Default)]
pub struct Cpu {
    pool: Option<Arc<rayon::ThreadPool>>,
    no_simd: bool,
}

impl std::fmt::Debug for Cpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cpu")
            .field("threads", &self.threads())
            .field("simd", &self.simd())
            .finish()
    }
}

impl Cpu {
    /// The backend on rayon's global thread pool.
    pub fn new() -> Cpu {
        Cpu::default()
    }

    /// The backend on its own pool of `n` threads (`n = 0`: rayon's default count).
    pub fn with_threads(n: usize) -> Result<Cpu, BackendError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| BackendError::Other(format!("cannot start {n} threads: {e}")))?;
        Ok(Cpu {
            pool: Some(Arc::new(pool)),
            no_simd: false,
        })
    }

    /// Disables the AVX2 + FMA path (results then come from the generic path; both agree
    /// within SEMANTICS.md section 14).
    pub fn without_simd(mut self) -> Cpu {
        self.no_simd = true;
        self
    }

    /// Threads this backend runs on.
    pub fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }

    /// Whether the AVX2 + FMA path is in use.
    pub fn simd(&self) -> bool {
        !self.no_simd && simd::fma_available()
    }

    fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }

    /// Raw spatial output 0 at nodes `first .. first + out.len()` (storage order) of a grid of
    /// `shape` over the model's bbox, into `out`: lets a baker stream a large grid in slices
    /// with progress, without holding all of it as f32.
    pub fn density_nodes_into(
        &self,
        m: &CpuModel,
        shape: [usize; 3],
        first: usize,
        out: &mut [f32],
    ) -> Result<(), BackendError> {
        let fma = self.simd();
        self.install(|| stages::density_nodes_into(m, shape, first, out, fma))
    }
}

impl Backend for Cpu {
    type Model = CpuModel;

    fn name(&self) -> String {
        format!(
            "cpu ({} threads, {})",
            self.threads(),
            if self.simd() { "avx2+fma" } else { "generic" }
        )
    }

    fn prepare(&self, model: &Model) -> Result<CpuModel, BackendError> {
        Ok(self.install(|| CpuModel::new(model)))
    }

    /// Progress counts pixels, reported from worker threads after each tile of [`TILE`] x
    /// [`TILE`] pixels; cancellation is polled before each band of [`TILE`]-pixel rows.
    fn render_controlled(
        &self,
        m: &CpuModel,
        camera: &Camera,
        options: &RenderOptions,
        control: &Control,
    ) -> Result<Image, BackendError> {
        let fma = self.simd();
        self.install(|| render::render(m, camera, options, control, fma))
    }

    fn hash_indices(
        &self,
        m: &CpuModel,
        pts: &[Vec3],
        level: usize,
    ) -> Result<Vec<[u32; 8]>, BackendError> {
        let fma = self.simd();
        self.install(|| stages::hash_indices(m, pts, level, fma))
    }

    fn encode(&self, m: &CpuModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let fma = self.simd();
        self.install(|| stages::encode(m, pts, fma))
    }

    fn spatial(&self, m: &CpuModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let fma = self.simd();
        self.install(|| stages::spatial(m, pts, fma))
    }

    fn view(&self, m: &CpuModel, feats: &[f32], dirs: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let fma = self.simd();
        self.install(|| stages::view(m, feats, dirs, fma))
    }

    fn density_nodes(&self, m: &CpuModel, shape: [usize; 3]) -> Result<Vec<f32>, BackendError> {
        let n: usize = shape.iter().product();
        let mut out = vec![0.0; n];
        self.density_nodes_into(m, shape, 0, &mut out)?;
        Ok(out)
    }

    fn occupancy(&self, m: &CpuModel, pts: &[Vec3]) -> Result<Vec<bool>, BackendError> {
        self.install(|| stages::occupancy(m, pts))
    }

    fn distance(&self, m: &CpuModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        self.install(|| stages::distance(m, pts))
    }

    /// One fused parallel pass per chunk (every stage, so nothing runs serially after the
    /// MLPs), applying core's reference functions per lane: the same values as the
    /// provided composition. `model` is ignored (the prepared model holds it).
    fn query(
        &self,
        m: &CpuModel,
        _model: &Model,
        pts: &[Vec3],
        dirs: Option<&[Vec3]>,
    ) -> Result<QueryOutput, BackendError> {
        let fma = self.simd();
        self.install(|| stages::query(m, pts, dirs, fma))
    }
}
