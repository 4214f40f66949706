//! The trainer's error type.

use thiserror::Error;

use nerf_asset_core::{BackendError, CoreError};
use nerf_asset_tools::error::ToolsError;

/// Errors of network construction, training and export.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FitError {
    /// A network shape the format cannot store, or an option out of range.
    #[error("invalid fit options: {0}")]
    Options(String),
    /// The source of supervision cannot be used (empty bounds, NaN, ...).
    #[error("{0}")]
    Source(String),
    /// Training stopped by the caller's cancel token; nothing was produced.
    #[error("cancelled")]
    Cancelled,
    /// Training diverged (a non-finite loss).
    #[error("training diverged at step {step} (loss {loss})")]
    Diverged { step: u64, loss: f32 },
    /// The mesh could not be read (the message names the file).
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
    /// A transforms.json or one of its images could not be used (the message names it).
    #[error(transparent)]
    Poses(#[from] crate::poses::PosesError),
    /// The held-out evaluation failed.
    #[error(transparent)]
    Eval(#[from] crate::eval::EvalError),
    #[error(transparent)]
    Engine(#[from] nerf_asset::Error),
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error(transparent)]
    Core(#[from] CoreError),
    #[error(transparent)]
    Tools(#[from] ToolsError),
}
