//! The tools crate's error type.

use thiserror::Error;

use nerf_asset_core::{BackendError, CoreError};

/// Errors of synthetic-asset construction, bake, density checks, calibration and query I/O.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ToolsError {
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error(transparent)]
    Core(#[from] CoreError),
    /// A synthetic shape or option that cannot be built.
    #[error("invalid synthetic asset parameters: {0}")]
    Synth(String),
    /// A bake option or asset field that cannot be baked.
    #[error("cannot bake: {0}")]
    Bake(String),
    /// A file that could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// Malformed input data, naming the file and where in it.
    #[error("{path}: {location}: {message}")]
    Input {
        path: String,
        location: String,
        message: String,
    },
    /// A benchmarked stage that failed ([`crate::bench`]).
    #[error("bench stage {stage}: {source}")]
    Stage {
        stage: &'static str,
        #[source]
        source: BackendError,
    },
    /// The engine's own error (a frame request, a render, PNG encoding).
    #[error(transparent)]
    Engine(#[from] nerf_asset::Error),
    /// A file extension the command does not handle.
    #[error("{path}: unsupported file type (expected {expected})")]
    UnsupportedFormat {
        path: String,
        expected: &'static str,
    },
}

impl nerf_asset::DeviceFault for ToolsError {
    fn device_fault(&self) -> Option<&BackendError> {
        match self {
            ToolsError::Backend(b) | ToolsError::Stage { source: b, .. } => b.device_fault(),
            ToolsError::Engine(e) => e.device_fault(),
            _ => None,
        }
    }
}

impl ToolsError {
    /// Whether a cancellation token stopped the work.
    pub fn is_cancelled(&self) -> bool {
        match self {
            ToolsError::Engine(e) => e.is_cancelled(),
            ToolsError::Stage { source, .. } => matches!(source, BackendError::Cancelled),
            e => matches!(e, ToolsError::Backend(BackendError::Cancelled)),
        }
    }

    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> ToolsError {
        ToolsError::Io {
            path: path.display().to_string(),
            source,
        }
    }

    pub(crate) fn input(
        path: &std::path::Path,
        location: impl Into<String>,
        message: impl Into<String>,
    ) -> ToolsError {
        ToolsError::Input {
            path: path.display().to_string(),
            location: location.into(),
            message: message.into(),
        }
    }
}
