//! `--backend cpu|wgpu|auto`: what each choice means, in one place.
//!
//! `auto` takes wgpu on a hardware adapter, or on the adapter `NERF_ASSET_ADAPTER` names (even
//! a software one: the user asked for it); with only a software adapter (lavapipe, llvmpipe,
//! SwiftShader) or none it takes the CPU backend, which is faster than a software GPU, and
//! says so. `wgpu` takes whatever adapter exists and fails without one.

use std::fmt;
use std::str::FromStr;

use nerf_asset_core::BackendError;
use nerf_asset_cpu::Cpu;

use crate::any::AnyBackend;

/// Which backend to run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// The CPU reference backend.
    Cpu,
    /// The GPU backend on any adapter, software ones included (fails when none exists).
    Wgpu,
    /// wgpu on a hardware adapter or the one `NERF_ASSET_ADAPTER` names, else the CPU.
    #[default]
    Auto,
}

impl BackendChoice {
    /// Every choice with a one-line description (for `--help` listings).
    pub const ALL: [(BackendChoice, &'static str); 3] = [
        (BackendChoice::Cpu, "the CPU reference backend"),
        (
            BackendChoice::Wgpu,
            "the GPU backend on any adapter (fails when none exists)",
        ),
        (
            BackendChoice::Auto,
            "wgpu on a hardware adapter or the one NERF_ASSET_ADAPTER names, else the cpu",
        ),
    ];
}

impl FromStr for BackendChoice {
    type Err = crate::Error;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "cpu" => Ok(BackendChoice::Cpu),
            "wgpu" | "gpu" => Ok(BackendChoice::Wgpu),
            "auto" => Ok(BackendChoice::Auto),
            _ => Err(crate::Error::UnknownBackend(s.to_string())),
        }
    }
}

impl fmt::Display for BackendChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BackendChoice::Cpu => "cpu",
            BackendChoice::Wgpu => "wgpu",
            BackendChoice::Auto => "auto",
        })
    }
}

/// Whether `NERF_ASSET_ADAPTER` names an adapter.
fn adapter_named() -> bool {
    std::env::var("NERF_ASSET_ADAPTER").is_ok_and(|v| !v.is_empty())
}

/// One line: driver messages may span several.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Creates the backend `choice` asks for, with a note saying which and why.
pub(crate) fn select(choice: BackendChoice) -> Result<(AnyBackend, String), BackendError> {
    match choice {
        BackendChoice::Cpu => Ok((AnyBackend::Cpu(Cpu::new()), "cpu requested".into())),
        BackendChoice::Wgpu => {
            let b = AnyBackend::open_wgpu()?;
            let note = format!("wgpu requested: {}", b.name_line());
            Ok((b, note))
        }
        BackendChoice::Auto => match AnyBackend::open_wgpu() {
            Ok(b) if !b.is_software_adapter() || adapter_named() => {
                let why = if adapter_named() {
                    "the adapter NERF_ASSET_ADAPTER names"
                } else {
                    "a hardware adapter"
                };
                let note = format!("auto: using wgpu on {why}: {}", b.name_line());
                Ok((b, note))
            }
            Ok(b) => Ok((
                AnyBackend::Cpu(Cpu::new()),
                format!(
                    "auto: using the cpu backend: the only GPU adapter is the software {} (use --backend wgpu to force it)",
                    b.name_line()
                ),
            )),
            Err(e) => Ok((
                AnyBackend::Cpu(Cpu::new()),
                format!("auto: using the cpu backend: {}", one_line(&e.to_string())),
            )),
        },
    }
}
