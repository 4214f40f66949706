//! The backend a computing command runs on, chosen at run time by `--backend cpu|wgpu|auto`,
//! plus the shared `--backend` / `--conventions` arguments.
//!
//! Library functions generic over `B: Backend` (reconstruct, bake, ...) are called through
//! [`with_backend!`], which stamps the call out once per backend.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nerf_asset::wgpu::{Wgpu, WgpuOptions};
use nerf_asset_core::{Backend, Camera, Conventions, Image, Model, RenderOptions};
use nerf_asset_cpu::Cpu;

/// Which backend to run on.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// The CPU reference backend.
    Cpu,
    /// The GPU backend (fails when no adapter exists).
    Wgpu,
    /// wgpu on a hardware adapter, else the CPU (says which and why).
    #[default]
    Auto,
}

/// `--backend` and `--conventions`, shared by every computing command.
#[derive(clap::Args, Debug, Clone)]
pub struct ComputeArgs {
    /// Backend: cpu, wgpu, or auto (wgpu on a hardware adapter, else cpu).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Conventions JSON (SEMANTICS.md names verbatim; absent keys take the defaults).
    #[arg(long, value_name = "FILE")]
    pub conventions: Option<PathBuf>,
}

impl ComputeArgs {
    pub fn conventions(&self) -> Result<Conventions> {
        match &self.conventions {
            None => Ok(Conventions::default()),
            Some(p) => read_conventions(p),
        }
    }

    /// The backend, printing a note on stderr when `auto` had to choose.
    pub fn backend(&self) -> Result<AnyBackend> {
        let (b, note) = AnyBackend::pick(self.backend)?;
        if let Some(n) = note {
            eprintln!("note: {n}");
        }
        Ok(b)
    }
}

/// Reads a Conventions JSON file; errors name the file and the key.
pub fn read_conventions(path: &Path) -> Result<Conventions> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read conventions", path.display()))?;
    Conventions::from_json(&text)
        .with_context(|| format!("{}: invalid conventions", path.display()))
}

/// The wgpu backend on the primary APIs (Vulkan, Metal, DX12) unless `WGPU_BACKEND` says
/// otherwise: probing OpenGL through EGL prints driver noise on headless machines.
fn open_wgpu() -> Result<Wgpu, nerf_asset_core::BackendError> {
    let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
    Wgpu::with_options(&WgpuOptions {
        backends: Some(backends),
        ..WgpuOptions::default()
    })
}

/// One of the backends, chosen at run time.
pub enum AnyBackend {
    Cpu(Cpu),
    Wgpu(Wgpu),
}

/// Runs `$body` with `$b` bound to the concrete backend inside `$any`.
macro_rules! with_backend {
    ($any:expr, $b:ident => $body:expr) => {
        match $any {
            $crate::engine::AnyBackend::Cpu($b) => $body,
            $crate::engine::AnyBackend::Wgpu($b) => $body,
        }
    };
}
pub(crate) use with_backend;

impl AnyBackend {
    /// Resolves `choice`. `auto` takes wgpu on a hardware adapter; with only a software
    /// adapter (lavapipe, llvmpipe) or none it takes the CPU backend, which is faster than a
    /// software GPU, and says so.
    pub fn pick(choice: BackendChoice) -> Result<(AnyBackend, Option<String>)> {
        match choice {
            BackendChoice::Cpu => Ok((AnyBackend::Cpu(Cpu::new()), None)),
            BackendChoice::Wgpu => {
                let w = open_wgpu().context("--backend wgpu")?;
                Ok((AnyBackend::Wgpu(w), None))
            }
            BackendChoice::Auto => match open_wgpu() {
                Ok(w) if w.adapter().device_type != "Cpu" => {
                    let note = format!("auto: using wgpu on {}", w.adapter().describe());
                    Ok((AnyBackend::Wgpu(w), Some(note)))
                }
                Ok(w) => Ok((
                    AnyBackend::Cpu(Cpu::new()),
                    Some(format!(
                        "auto: using the cpu backend: the only GPU adapter is the software {} (use --backend wgpu to force it)",
                        w.adapter().describe()
                    )),
                )),
                Err(e) => Ok((
                    AnyBackend::Cpu(Cpu::new()),
                    Some(format!("auto: using the cpu backend: {e}")),
                )),
            },
        }
    }

    pub fn name(&self) -> String {
        with_backend!(self, b => b.name())
    }

    /// The facade's runtime-dispatch backend (one `Backend` impl for library code that is
    /// generic over the backend and need not be stamped out per backend).
    pub fn into_facade(self) -> nerf_asset::AnyBackend {
        match self {
            AnyBackend::Cpu(b) => nerf_asset::AnyBackend::Cpu(b),
            AnyBackend::Wgpu(b) => nerf_asset::AnyBackend::Wgpu(b),
        }
    }

    /// Prepares `model` for rendering.
    pub fn prepare(self, model: &Model) -> Result<Engine> {
        Ok(match self {
            AnyBackend::Cpu(backend) => {
                let model = backend
                    .prepare(model)
                    .context("preparing the model on the cpu")?;
                Engine::Cpu {
                    backend,
                    model: Box::new(model),
                }
            }
            AnyBackend::Wgpu(backend) => {
                let model = backend
                    .prepare(model)
                    .context("preparing the model on wgpu")?;
                Engine::Wgpu { backend, model }
            }
        })
    }
}

/// A model prepared on the chosen backend.
pub enum Engine {
    Cpu {
        backend: Cpu,
        // Boxed: the CPU model is much larger than the wgpu handle.
        model: Box<nerf_asset_cpu::CpuModel>,
    },
    Wgpu {
        backend: Wgpu,
        model: <Wgpu as Backend>::Model,
    },
}

impl Engine {
    pub fn name(&self) -> String {
        match self {
            Engine::Cpu { backend, .. } => backend.name(),
            Engine::Wgpu { backend, .. } => backend.name(),
        }
    }

    /// Renders one frame; `progress(done, total)` may be called from worker threads (the
    /// wgpu backend reports only the end).
    pub fn render(
        &self,
        camera: &Camera,
        options: &RenderOptions,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Image> {
        match self {
            Engine::Cpu { backend, model } => {
                Ok(backend.render_with_progress(model, camera, options, progress)?)
            }
            Engine::Wgpu { backend, model } => {
                let image = backend.render(model, camera, options)?;
                let tiles = nerf_asset_cpu::tile_count(camera.width, camera.height);
                progress(tiles, tiles);
                Ok(image)
            }
        }
    }
}
