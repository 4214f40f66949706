//! Errors of the core crate and the [`BackendError`] every backend returns.

use thiserror::Error;

/// Errors preparing a model or building a camera.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CoreError {
    #[error("asset shapes do not chain: {0}")]
    Shape(String),
    #[error("invalid render option {option}: {message}")]
    Option {
        option: &'static str,
        message: String,
    },
}

/// What a backend can fail with that a caller cannot anticipate, with structured fields.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BackendError {
    #[error(transparent)]
    Core(#[from] CoreError),
    #[error("no GPU adapter found: {0}")]
    NoAdapter(String),
    #[error("GPU device lost: {0}")]
    DeviceLost(String),
    #[error("out of memory: {0}")]
    OutOfMemory(String),
    #[error("asset exceeds device limit {limit}: requested {requested}, maximum {maximum}")]
    DeviceLimit {
        limit: &'static str,
        requested: u64,
        maximum: u64,
    },
    #[error("invalid input: {0}")]
    InvalidInput(String),
    #[error("backend failure: {0}")]
    Other(String),
    /// The caller's cancellation flag was set (e.g. Ctrl-C); the partial result was dropped.
    #[error("cancelled")]
    Cancelled,
}

impl BackendError {
    /// Whether the failure is the device's rather than the input's (no adapter, device lost,
    /// out of device memory, a device limit): the same work may succeed on another backend.
    pub fn is_device_fault(&self) -> bool {
        matches!(
            self,
            BackendError::NoAdapter(_)
                | BackendError::DeviceLost(_)
                | BackendError::OutOfMemory(_)
                | BackendError::DeviceLimit { .. }
        )
    }
}
