//! The backend a computing command runs on, chosen at run time by `--backend cpu|wgpu|auto`,
//! plus the shared `--backend` / `--conventions` arguments.
//!
//! Library functions generic over `B: Backend` (reconstruct, bake, ...) are called through
//! [`with_backend!`], which stamps the call out once per backend.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nerf_asset::wgpu::{Wgpu, WgpuOptions};
use nerf_asset_core::{Backend, BackendError, Camera, Conventions, Image, Model, RenderOptions};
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
    /// Resolves `choice`. `auto` takes wgpu on a hardware adapter, or on the adapter
    /// `NERF_ASSET_ADAPTER` names (even a software one: the user asked for it); with only a
    /// software adapter (lavapipe, llvmpipe) or none it takes the CPU backend, which is faster
    /// than a software GPU, and says so.
    pub fn pick(choice: BackendChoice) -> Result<(AnyBackend, Option<String>)> {
        match choice {
            BackendChoice::Cpu => Ok((AnyBackend::Cpu(Cpu::new()), None)),
            BackendChoice::Wgpu => {
                let w = open_wgpu().context("--backend wgpu")?;
                Ok((AnyBackend::Wgpu(w), None))
            }
            BackendChoice::Auto => match open_wgpu() {
                Ok(w) if w.adapter().device_type != "Cpu" || adapter_named() => {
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
                    Some(format!("auto: using the cpu backend: {}", flat(&e.to_string()))),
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
}

/// Whether `NERF_ASSET_ADAPTER` names an adapter.
fn adapter_named() -> bool {
    std::env::var("NERF_ASSET_ADAPTER").is_ok_and(|v| !v.is_empty())
}

/// One line: driver messages may span several.
fn flat(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The device fault in `e`'s chain (device lost, out of device memory, a device limit), if any.
pub fn device_fault(e: &anyhow::Error) -> Option<&BackendError> {
    e.chain().find_map(|c| {
        let b =
            c.downcast_ref::<BackendError>().or_else(|| match c
                .downcast_ref::<nerf_asset_tools::error::ToolsError>()
            {
                Some(nerf_asset_tools::error::ToolsError::Backend(b)) => Some(b),
                _ => None,
            })?;
        b.is_device_fault().then_some(b)
    })
}

/// The one-line stderr note of an `auto` fallback, naming the adapter and the reason.
fn fallback_note(adapter: &str, fault: &BackendError) -> String {
    format!(
        "note: auto: wgpu on {adapter} failed ({}); continuing on the cpu backend",
        flat(&fault.to_string())
    )
}

impl ComputeArgs {
    /// Runs `work` on the chosen backend and returns its result and the backend that produced
    /// it. With `--backend auto`, a device fault while on wgpu (device lost, out of device
    /// memory, a device limit) prints one note and runs `work` again on the cpu; `work` must
    /// therefore not have written outputs yet (commands write through `output::atomically`
    /// after or inside it, so a failed first run leaves nothing).
    pub fn run<T>(
        &self,
        mut work: impl FnMut(&AnyBackend) -> Result<T>,
    ) -> Result<(T, AnyBackend)> {
        let backend = self.backend()?;
        match work(&backend) {
            Ok(v) => Ok((v, backend)),
            Err(e) => {
                let adapter = match &backend {
                    AnyBackend::Wgpu(w) if self.backend == BackendChoice::Auto => {
                        w.adapter().describe()
                    }
                    _ => return Err(e),
                };
                let Some(fault) = device_fault(&e) else {
                    return Err(e);
                };
                eprintln!("{}", fallback_note(&adapter, fault));
                let cpu = AnyBackend::Cpu(Cpu::new());
                let v = work(&cpu)?;
                Ok((v, cpu))
            }
        }
    }

    /// Prepares `model` on the chosen backend; with `auto`, a device fault (on prepare or on
    /// any later render) moves the work to the cpu with one note.
    pub fn engine<'m>(&self, model: &'m Model) -> Result<Engine<'m>> {
        let auto = self.backend == BackendChoice::Auto;
        let backend = self.backend()?;
        let prepared = match Prepared::new(backend, model) {
            Ok(p) => p,
            Err((adapter, fault)) if auto && fault.is_device_fault() => {
                eprintln!("{}", fallback_note(&adapter, &fault));
                Prepared::cpu(model)?
            }
            Err((_, fault)) => {
                return Err(anyhow::Error::new(fault).context("preparing the model on wgpu"))
            }
        };
        Ok(Engine {
            prepared,
            model,
            auto,
        })
    }
}

/// A model prepared on one backend.
enum Prepared {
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

impl Prepared {
    fn cpu(model: &Model) -> Result<Prepared> {
        let backend = Cpu::new();
        let model = backend
            .prepare(model)
            .context("preparing the model on the cpu")?;
        Ok(Prepared::Cpu {
            backend,
            model: Box::new(model),
        })
    }

    /// The error comes with the adapter's description for the fallback note.
    fn new(backend: AnyBackend, model: &Model) -> Result<Prepared, (String, BackendError)> {
        match backend {
            AnyBackend::Cpu(backend) => match backend.prepare(model) {
                Ok(m) => Ok(Prepared::Cpu {
                    backend,
                    model: Box::new(m),
                }),
                Err(e) => Err((String::new(), e)),
            },
            AnyBackend::Wgpu(backend) => match backend.prepare(model) {
                Ok(m) => Ok(Prepared::Wgpu { backend, model: m }),
                Err(e) => Err((backend.adapter().describe(), e)),
            },
        }
    }
}

/// A model prepared on the chosen backend, able to fall back to the cpu under `auto`.
pub struct Engine<'m> {
    prepared: Prepared,
    model: &'m Model,
    auto: bool,
}

impl Engine<'_> {
    pub fn name(&self) -> String {
        match &self.prepared {
            Prepared::Cpu { backend, .. } => backend.name(),
            Prepared::Wgpu { backend, .. } => backend.name(),
        }
    }

    /// Renders one frame; `progress(done, total)` may be called from worker threads (the
    /// wgpu backend reports only the end). Ctrl-C stops the CPU renderer between bands of
    /// tiles ([`BackendError::Cancelled`]). Under `auto`, a device fault on wgpu prints one
    /// note, re-prepares the model on the cpu and renders there (and every later frame).
    pub fn render(
        &mut self,
        camera: &Camera,
        options: &RenderOptions,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Image> {
        crate::cancel::check()?;
        let fault = match &self.prepared {
            Prepared::Cpu { backend, model } => {
                return Ok(backend.render_cancellable(
                    model,
                    camera,
                    options,
                    progress,
                    crate::cancel::flag(),
                )?)
            }
            Prepared::Wgpu { backend, model } => match backend.render(model, camera, options) {
                Ok(image) => {
                    let tiles = nerf_asset_cpu::tile_count(camera.width, camera.height);
                    progress(tiles, tiles);
                    return Ok(image);
                }
                Err(e) if self.auto && e.is_device_fault() => (backend.adapter().describe(), e),
                Err(e) => return Err(e.into()),
            },
        };
        eprintln!("{}", fallback_note(&fault.0, &fault.1));
        self.prepared = Prepared::cpu(self.model)?;
        self.render(camera, options, progress)
    }
}
