//! The backend a computing command runs on, chosen at run time by `--backend cpu|wgpu|auto`,
//! plus the shared `--backend` / `--conventions` arguments.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nerf_asset_core::{Backend, Camera, Conventions, Image, Model, RenderOptions};
use nerf_asset_cpu::{Cpu, CpuModel};

/// Which backend to run on.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// The CPU reference backend.
    Cpu,
    /// The GPU backend (fails when no adapter exists).
    Wgpu,
    /// wgpu when an adapter exists, else the CPU (says which and why).
    #[default]
    Auto,
}

/// `--backend` and `--conventions`, shared by every computing command.
#[derive(clap::Args, Debug, Clone)]
pub struct ComputeArgs {
    /// Backend: cpu, wgpu, or auto (wgpu when an adapter exists, else cpu).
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
}

/// Reads a Conventions JSON file; errors name the file and the key.
pub fn read_conventions(path: &Path) -> Result<Conventions> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read conventions", path.display()))?;
    Conventions::from_json(&text)
        .with_context(|| format!("{}: invalid conventions", path.display()))
}

/// A model prepared on the chosen backend.
pub enum Engine {
    Cpu { backend: Cpu, model: CpuModel },
}

impl Engine {
    /// Prepares `model` on the backend `choice` resolves to. Returns the engine and, for
    /// `auto`, a note saying which backend was picked and why.
    pub fn new(choice: BackendChoice, model: &Model) -> Result<(Engine, Option<String>)> {
        match choice {
            BackendChoice::Cpu => Ok((Self::cpu(model)?, None)),
            BackendChoice::Wgpu => anyhow::bail!(
                "--backend wgpu: this build has no wgpu backend yet (use --backend cpu)"
            ),
            BackendChoice::Auto => Ok((
                Self::cpu(model)?,
                Some("auto picked cpu: this build has no wgpu backend yet".into()),
            )),
        }
    }

    fn cpu(model: &Model) -> Result<Engine> {
        let backend = Cpu::new();
        let model = backend
            .prepare(model)
            .context("preparing the model on the cpu")?;
        Ok(Engine::Cpu { backend, model })
    }

    pub fn name(&self) -> String {
        match self {
            Engine::Cpu { backend, .. } => backend.name(),
        }
    }

    /// Renders one frame; `progress(done, total)` may be called from worker threads.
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
        }
    }
}
