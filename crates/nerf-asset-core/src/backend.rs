//! The [`Backend`] trait: what every backend (CPU, wgpu) provides.
//!
//! Design: associated types with static dispatch, so library users pay nothing for the
//! abstraction and a model prepared by one backend cannot be handed to another; runtime
//! choice is an enum in the facade crate. The batched stage probes exist so that one
//! conformance suite and the CPU-vs-GPU differential suite can check every stage, not just
//! final pixels. Shapes that vary with the asset (levels, features, layer sizes) come from
//! the [`Model`]: outputs are flat arrays with the model's strides.

use glam::Vec3;

use crate::camera::Camera;
use crate::control::Control;
use crate::error::BackendError;
use crate::model::Model;
use crate::query::{check_query_lengths, QueryOutput};
use crate::render::{Image, RenderOptions};

/// Portable: proper use gives equivalent results on every backend, within SEMANTICS.md section 14.
pub trait Backend: Send + Sync {
    /// The model uploaded/prepared for this backend.
    type Model: Send + Sync;

    /// Human-readable backend name (wgpu: adapter, backend API and driver).
    fn name(&self) -> String;

    /// Prepares a core [`Model`] (an asset read under its conventions) for this backend.
    fn prepare(&self, model: &Model) -> Result<Self::Model, BackendError>;

    /// Renders one frame (SEMANTICS.md sections 9-11).
    fn render(
        &self,
        m: &Self::Model,
        camera: &Camera,
        options: &RenderOptions,
    ) -> Result<Image, BackendError> {
        self.render_controlled(m, camera, options, &Control::NONE)
    }

    /// [`Backend::render`] under a caller's [`Control`]: progress is reported as work
    /// finishes and cancellation is polled at a fine grain (CPU: per tile; wgpu: at
    /// every host sync of the wavefront), failing with [`BackendError::Cancelled`].
    fn render_controlled(
        &self,
        m: &Self::Model,
        camera: &Camera,
        options: &RenderOptions,
        control: &Control,
    ) -> Result<Image, BackendError>;

    /// The 8 corner table indices of `level` at each point (SEMANTICS.md section 4, corner order bit0 = x).
    fn hash_indices(
        &self,
        m: &Self::Model,
        pts: &[Vec3],
        level: usize,
    ) -> Result<Vec<[u32; 8]>, BackendError>;

    /// Encoded features, stride `levels * features` (level-major).
    fn encode(&self, m: &Self::Model, pts: &[Vec3]) -> Result<Vec<f32>, BackendError>;

    /// Raw spatial MLP output `s`, stride `Model::spatial_outputs()`.
    fn spatial(&self, m: &Self::Model, pts: &[Vec3]) -> Result<Vec<f32>, BackendError>;

    /// Raw vdep MLP output `v`, stride `Model::vdep_outputs()`, from raw spatial features
    /// (`s[4..]`, stride `Model::n_spatial_features`; `feature_activation` is applied inside)
    /// and directions (normalized inside).
    fn view(&self, m: &Self::Model, feats: &[f32], dirs: &[Vec3])
        -> Result<Vec<f32>, BackendError>;

    /// Raw spatial output 0 at every node of a density grid of `shape`, in storage order
    /// (`grid_order`) at node positions (`grid_align`): the input of a density bake.
    fn density_nodes(&self, m: &Self::Model, shape: [usize; 3]) -> Result<Vec<f32>, BackendError>;

    /// SEMANTICS.md section 8 occupancy of each point (largest q of its 8 nodes >= q_tau).
    fn occupancy(&self, m: &Self::Model, pts: &[Vec3]) -> Result<Vec<bool>, BackendError>;

    /// SEMANTICS.md section 8 distance value at each point (`distance_max * s^2`, `s` the
    /// trilinear sample of the distance grid's `q / 255`): what the marcher's distance skip reads.
    fn distance(&self, m: &Self::Model, pts: &[Vec3]) -> Result<Vec<f32>, BackendError>;

    /// Everything SEMANTICS.md sections 5-7 define per point: raw spatial output, sigma,
    /// diffuse, activated features and, when `dirs` is given (one per point, normalized
    /// inside), the raw vdep output and the per-sample colour. `model` is the core model
    /// `m` was prepared from. The provided composition runs [`Backend::spatial`] and
    /// [`Backend::view`] and composes with [`QueryOutput::compose`]; a backend may fuse the
    /// passes but must give the same values.
    fn query(
        &self,
        m: &Self::Model,
        model: &Model,
        pts: &[Vec3],
        dirs: Option<&[Vec3]>,
    ) -> Result<QueryOutput, BackendError> {
        check_query_lengths(pts, dirs)?;
        let spatial = self.spatial(m, pts)?;
        let vdep = match dirs {
            Some(d) => Some(self.view(m, &QueryOutput::raw_features(&spatial, model), d)?),
            None => None,
        };
        QueryOutput::compose(model, spatial, vdep)
    }
}
