//! The crate's error type.

use crate::problem::{Code, Report, Severity};
use std::path::PathBuf;

/// Why a file could not be loaded or written.
///
/// Display is one line naming the file (when known) and the field of the first error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FormatError {
    /// Validation found errors; the full report (warnings included) is attached.
    #[error("{}", summary(file.as_ref(), report))]
    Invalid {
        file: Option<PathBuf>,
        report: Report,
    },
    /// A shape exceeded the reader's [`crate::Limits`] (nothing was decoded).
    #[error("{}", summary(file.as_ref(), report))]
    LimitExceeded {
        file: Option<PathBuf>,
        report: Report,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Publishing the written file failed (it exists and was kept, or an I/O step failed).
    #[error(transparent)]
    Publish(#[from] nerf_asset_publish::PublishError),
    /// The document cannot be written (a node index that does not exist, a file too large
    /// for GLB, an unsupported output extension, ...).
    #[error("{}{message}", file.as_ref().map(|f| format!("{}: ", f.display())).unwrap_or_default())]
    Write {
        file: Option<PathBuf>,
        message: String,
    },
}

fn summary(file: Option<&PathBuf>, report: &Report) -> String {
    let mut s = String::new();
    if let Some(f) = file {
        s.push_str(&format!("{}: ", f.display()));
    }
    let mut errors = report.errors();
    match errors.next() {
        Some(first) => {
            s.push_str(&first.to_string());
            let more = errors.count();
            if more > 0 {
                s.push_str(&format!(" (and {more} more)"));
            }
        }
        None => s.push_str("invalid asset"),
    }
    s
}

impl FormatError {
    /// Builds `Invalid` or, when every error is a limit, `LimitExceeded`.
    pub(crate) fn from_report(report: Report) -> Self {
        let limit_only = report
            .errors()
            .all(|p| p.code == Code::LimitExceeded && p.severity == Severity::Error);
        if limit_only && report.has_errors() {
            FormatError::LimitExceeded { file: None, report }
        } else {
            FormatError::Invalid { file: None, report }
        }
    }

    /// The report, for `Invalid` and `LimitExceeded`.
    pub fn report(&self) -> Option<&Report> {
        match self {
            FormatError::Invalid { report, .. } | FormatError::LimitExceeded { report, .. } => {
                Some(report)
            }
            _ => None,
        }
    }

    /// Attaches the file name (used by `from_path` / `write_path`).
    pub(crate) fn with_file(mut self, path: PathBuf) -> Self {
        match &mut self {
            FormatError::Invalid { file, .. }
            | FormatError::LimitExceeded { file, .. }
            | FormatError::Write { file, .. } => *file = Some(path),
            FormatError::Io { .. } | FormatError::Publish(_) => {}
        }
        self
    }

    pub(crate) fn write(message: impl Into<String>) -> Self {
        FormatError::Write {
            file: None,
            message: message.into(),
        }
    }
}
