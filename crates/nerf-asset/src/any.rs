//! The [`AnyBackend`] / [`AnyModel`] enums (a [`Backend`] themselves, so generic code runs on
//! a backend chosen at run time) and adapter listing.

use std::fmt;

use glam::Vec3;
use nerf_asset_core::{
    Backend, BackendError, Camera, Control, Image, Model, QueryOutput, RenderOptions,
};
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
    /// The wgpu backend on the primary APIs ([`nerf_asset_wgpu::WgpuOptions::primary`]).
    #[cfg(feature = "wgpu")]
    pub(crate) fn open_wgpu() -> Result<AnyBackend, BackendError> {
        nerf_asset_wgpu::Wgpu::with_options(&nerf_asset_wgpu::WgpuOptions::primary())
            .map(AnyBackend::Wgpu)
    }

    #[cfg(not(feature = "wgpu"))]
    pub(crate) fn open_wgpu() -> Result<AnyBackend, BackendError> {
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

    /// The adapter's one-line description (wgpu), or the CPU backend's name.
    pub fn name_line(&self) -> String {
        match self {
            AnyBackend::Cpu(b) => b.name(),
            #[cfg(feature = "wgpu")]
            AnyBackend::Wgpu(w) => w.adapter().describe(),
        }
    }

    /// Whether the backend can time its GPU work ([`AnyBackend::render_timed`]): wgpu on an
    /// adapter with timestamp queries.
    pub fn has_timestamps(&self) -> bool {
        match self {
            AnyBackend::Cpu(_) => false,
            #[cfg(feature = "wgpu")]
            AnyBackend::Wgpu(w) => w.has_timestamps(),
        }
    }

    /// [`Backend::render`] plus the GPU time of its compute passes where the backend can
    /// measure it ([`AnyBackend::has_timestamps`]), for benchmarks.
    pub fn render_timed(
        &self,
        m: &AnyModel,
        camera: &Camera,
        o: &RenderOptions,
    ) -> Result<(Image, Option<std::time::Duration>), BackendError> {
        match (self, m) {
            (AnyBackend::Cpu(b), AnyModel::Cpu(pm)) => b.render(pm, camera, o).map(|i| (i, None)),
            #[cfg(feature = "wgpu")]
            (AnyBackend::Wgpu(b), AnyModel::Wgpu(pm)) => {
                b.render_timed(pm, camera, o).map(|(i, t)| (i, t.gpu))
            }
            #[allow(unreachable_patterns)]
            _ => Err(mismatch()),
        }
    }

    /// Whether this is wgpu on a software adapter (lavapipe, llvmpipe, SwiftShader).
    pub fn is_software_adapter(&self) -> bool {
        match self {
            AnyBackend::Cpu(_) => false,
            #[cfg(feature = "wgpu")]
            AnyBackend::Wgpu(w) => w.adapter().device_type == "Cpu",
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

    fn render_controlled(
        &self,
        m: &AnyModel,
        camera: &Camera,
        o: &RenderOptions,
        control: &Control,
    ) -> Result<Image, BackendError> {
        forward!(self, m, b, pm => b.render_controlled(pm, camera, o, control))
    }

    fn query(
        &self,
        m: &AnyModel,
        model: &Model,
        pts: &[Vec3],
        dirs: Option<&[Vec3]>,
    ) -> Result<QueryOutput, BackendError> {
        forward!(self, m, b, pm => b.query(pm, model, pts, dirs))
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

    fn distance(&self, m: &AnyModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        forward!(self, m, b, pm => b.distance(pm, pts))
    }
}
