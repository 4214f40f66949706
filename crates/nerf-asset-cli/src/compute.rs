//! `--backend` and `--conventions`, the arguments every computing command shares, and the
//! facade [`Engine`] they select. The engine holds the backend policy (what `auto` means, the
//! device-fault fallback); this module only parses arguments and prints the engine's notes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nerf_asset::{BackendChoice, Conventions, Engine};

/// Which backend to run on (the facade's [`BackendChoice`], as a clap value).
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendArg {
    /// The CPU reference backend.
    Cpu,
    /// The GPU backend on any adapter (fails when no adapter exists).
    Wgpu,
    /// wgpu on a hardware adapter or the one NERF_ASSET_ADAPTER names, else the cpu (says
    /// which and why).
    #[default]
    Auto,
}

impl From<BackendArg> for BackendChoice {
    fn from(b: BackendArg) -> BackendChoice {
        match b {
            BackendArg::Cpu => BackendChoice::Cpu,
            BackendArg::Wgpu => BackendChoice::Wgpu,
            BackendArg::Auto => BackendChoice::Auto,
        }
    }
}

/// `--backend` and `--conventions`, shared by every computing command.
#[derive(clap::Args, Debug, Clone)]
pub struct ComputeArgs {
    /// Backend: cpu, wgpu, or auto (wgpu on a hardware adapter or the one NERF_ASSET_ADAPTER
    /// names, else cpu).
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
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

    /// The engine `--backend` asks for. Its notes (what `auto` chose and why, a fallback as
    /// it happens) go to stderr as `note: ...` lines.
    pub fn engine(&self) -> Result<Engine> {
        let engine = self.engine_unannounced()?;
        self.announce(&engine);
        Ok(engine)
    }

    /// [`ComputeArgs::engine`] without the note on what `auto` chose, for a caller that
    /// creates the engine while it loads the file and speaks only once the file is good
    /// ([`ComputeArgs::announce`]).
    pub fn engine_unannounced(&self) -> Result<Engine> {
        Ok(Engine::new(self.backend.into())
            .with_context(|| format!("--backend {}", BackendChoice::from(self.backend)))?
            .on_note(|n| eprintln!("note: {n}")))
    }

    /// The note on what `auto` chose and why (nothing for an explicit `--backend`).
    pub fn announce(&self, engine: &Engine) {
        if self.backend == BackendArg::Auto {
            eprintln!("note: {}", engine.note());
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
