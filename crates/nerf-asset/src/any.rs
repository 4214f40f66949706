//! Runtime backend choice: [`BackendChoice`], the [`AnyBackend`] / [`AnyModel`] enums (a
//! [`Backend`] themselves), and adapter listing.

use std::fmt;
use std::str::FromStr;

use glam::Vec3;
use nerf_asset_core::{Backend, BackendError, Camera, Image, Model, RenderOptions};
use nerf_asset_cpu::{Cpu, CpuModel};

#[cfg(feature = "wgpu")]
pub use nerf_asset_wgpu::AdapterSummary;

/// What wgpu reports about one adapter (built without the `wgpu` feature: never produced).
#[cfg(not(feature = "wgpu"))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub driver: String,
    pub driver_info: String,
    pub device_type: String,
}

/// Every adapter wgpu sees (empty without the `wgpu` feature).
pub fn adapters() -> Vec<AdapterSummary> {
    #[cfg(feature = "wgpu")]
    {
        nerf_asset_wgpu::adapters()
    }
    #[cfg(not(feature = "wgpu"))]
    {
        Vec::new()
    }
}

/// `--backend cpu|wgpu|auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    Cpu,
    Wgpu,
    /// wgpu when an adapter exists, else the CPU.
    #[default]
    Auto,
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

/// Which backend an [`AnyBackend`] holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendKind {
    Cpu,
    Wgpu,
}

impl fmt::Display for BackendKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Wgpu => "wgpu",
        })
    }
}

/// A backend chosen at run time. Cheap to clone (the wgpu device is shared).
#[derive(Clone, Debug)]
pub enum AnyBackend {
    Cpu(Cpu),
    #[cfg(feature = "wgpu")]
    Wgpu(nerf_asset_wgpu::Wgpu),
}

/// A model prepared by an [`AnyBackend`].
pub enum AnyModel {
    Cpu(Box<CpuModel>),
    #[cfg(feature = "wgpu")]
    Wgpu(nerf_asset_wgpu::WgpuModel),
}

impl fmt::Debug for AnyModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AnyModel::Cpu(_) => f.write_str("AnyModel::Cpu"),
            #[cfg(feature = "wgpu")]
            AnyModel::Wgpu(m) => write!(f, "AnyModel::Wgpu({m:?})"),
        }
    }
}

impl AnyBackend {
    /// Creates the backend `choice` asks for, with a note saying which and why.
    /// `Wgpu` without an adapter is an error ([`BackendError::NoAdapter`]); `Auto` falls back
    /// to the CPU and says why.
    pub fn select(choice: BackendChoice) -> Result<(AnyBackend, String), BackendError> {
        match choice {
            BackendChoice::Cpu => Ok((AnyBackend::Cpu(Cpu::new()), "cpu requested".into())),
            BackendChoice::Wgpu => AnyBackend::wgpu().map(|b| (b, "wgpu requested".into())),
            BackendChoice::Auto => match AnyBackend::wgpu() {
                Ok(b) => {
                    let soft = match &b {
                        #[cfg(feature = "wgpu")]
                        AnyBackend::Wgpu(w) if w.adapter().device_type == "Cpu" => {
                            " (a software adapter)"
                        }
                        _ => "",
                    };
                    Ok((b, format!("auto: chose wgpu, an adapter exists{soft}")))
                }
                Err(e) => Ok((
                    AnyBackend::Cpu(Cpu::new()),
                    format!("auto: chose the cpu because wgpu is unavailable: {e}"),
                )),
            },
        }
    }

    #[cfg(feature = "wgpu")]
    fn wgpu() -> Result<AnyBackend, BackendError> {
        nerf_asset_wgpu::Wgpu::new().map(AnyBackend::Wgpu)
    }

    #[cfg(not(feature = "wgpu"))]
    fn wgpu() -> Result<AnyBackend, BackendError> {
        Err(BackendError::NoAdapter(
            "nerf-asset was built without the wgpu feature".into(),
        ))
    }

    pub fn kind(&self) -> BackendKind {
        match self {
            AnyBackend::Cpu(_) => BackendKind::Cpu,
            #[cfg(feature = "wgpu")]
            AnyBackend::Wgpu(_) => BackendKind::Wgpu,
        }
    }
}

fn mismatch() -> BackendError {
    BackendError::InvalidInput("the model was prepared by another backend".into())
}

/// Forwards a call to the backend and model of the same kind.
macro_rules! forward {
    ($self:ident, $m:ident, $b:ident, $pm:ident => $call:expr) => {
        match ($self, $m) {
            (AnyBackend::Cpu($b), AnyModel::Cpu($pm)) => $call,
            #[cfg(feature = "wgpu")]
            (AnyBackend::Wgpu($b), AnyModel::Wgpu($pm)) => $call,
            #[allow(unreachable_patterns)]
            _ => Err(mismatch()),
        }
    };
}

impl Backend for AnyBackend {
    type Model = AnyModel;

    fn name(&self) -> String {
        match self {
            AnyBackend::Cpu(b) => b.name(),
            #[cfg(feature = "wgpu")]
            AnyBackend::Wgpu(b) => b.name(),
        }
    }

    fn prepare(&self, model: &Model) -> Result<AnyModel, BackendError> {
        match self {
            AnyBackend::Cpu(b) => b.prepare(model).map(|m| AnyModel::Cpu(Box::new(m))),
            #[cfg(feature = "wgpu")]
            AnyBackend::Wgpu(b) => b.prepare(model).map(AnyModel::Wgpu),
        }
    }

    fn render(
        &self,
        m: &AnyModel,
        camera: &Camera,
        o: &RenderOptions,
    ) -> Result<Image, BackendError> {
        forward!(self, m, b, pm => b.render(pm, camera, o))
    }

    fn hash_indices(
        &self,
        m: &AnyModel,
        pts: &[Vec3],
        level: usize,
    ) -> Result<Vec<[u32; 8]>, BackendError> {
        forward!(self, m, b, pm => b.hash_indices(pm, pts, level))
    }

    fn encode(&self, m: &AnyModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        forward!(self, m, b, pm => b.encode(pm, pts))
    }

    fn spatial(&self, m: &AnyModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        forward!(self, m, b, pm => b.spatial(pm, pts))
    }

    fn view(&self, m: &AnyModel, feats: &[f32], dirs: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        forward!(self, m, b, pm => b.view(pm, feats, dirs))
    }

    fn density_nodes(&self, m: &AnyModel, shape: [usize; 3]) -> Result<Vec<f32>, BackendError> {
        forward!(self, m, b, pm => b.density_nodes(pm, shape))
    }

    fn occupancy(&self, m: &AnyModel, pts: &[Vec3]) -> Result<Vec<bool>, BackendError> {
        forward!(self, m, b, pm => b.occupancy(pm, pts))
    }
}
