//! The `NerfAssetError` exception hierarchy and the one mapping from the engine's errors.
//! Every exception carries `file` (the path, or None) and `field` (the JSON path of the first
//! problem, or None), and its message names both, as the CLI's one-line errors do.

use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use nerf_asset::format::{Report, Severity};
use nerf_asset::Error;
// The engine's error types, named apart from the Python exception classes defined here.
use nerf_asset::{BackendError as RustBackendError, FormatError as RustFormatError};

pyo3::create_exception!(
    nerf_asset,
    NerfAssetError,
    PyException,
    "Base of every error nerf_asset raises; `file` and `field` name where."
);
pyo3::create_exception!(
    nerf_asset,
    FormatError,
    NerfAssetError,
    "The file cannot be used as an asset: unreadable, not glTF/GLB, no extension node, cannot be written."
);
pyo3::create_exception!(
    nerf_asset,
    ValidationError,
    FormatError,
    "The file was read but validation found errors; `problems` lists every one."
);
pyo3::create_exception!(
    nerf_asset,
    ConventionsError,
    NerfAssetError,
    "The conventions (or the asset under them) cannot be used."
);
pyo3::create_exception!(
    nerf_asset,
    BackendError,
    NerfAssetError,
    "The backend failed: no adapter, device lost, out of memory, a device limit."
);
pyo3::create_exception!(
    nerf_asset,
    CancelledError,
    BackendError,
    "The work was cancelled before it finished."
);

/// Registers the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("NerfAssetError", py.get_type::<NerfAssetError>())?;
    m.add("FormatError", py.get_type::<FormatError>())?;
    m.add("ValidationError", py.get_type::<ValidationError>())?;
    m.add("ConventionsError", py.get_type::<ConventionsError>())?;
    m.add("BackendError", py.get_type::<BackendError>())?;
    m.add("CancelledError", py.get_type::<CancelledError>())?;
    Ok(())
}

/// One problem as the dict `validate()` returns: severity, code, path (dotted, as in the
/// CLI's messages), pointer (RFC 6901) and message.
pub fn problem_dict<'py>(
    py: Python<'py>,
    p: &nerf_asset::format::Problem,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("severity", p.severity.as_str())?;
    d.set_item("code", p.code.as_str())?;
    d.set_item("path", &p.path)?;
    d.set_item("pointer", p.pointer())?;
    d.set_item("message", &p.message)?;
    Ok(d)
}

/// The Python exception for an engine error about `file` (when the error does not name it).
pub fn to_py(err: Error, file: Option<&std::path::Path>) -> PyErr {
    Python::attach(|py| match build(py, err, file) {
        Ok(e) | Err(e) => e,
    })
}

/// An error from the tools (bake, calibrate, mesh) about `file`.
pub fn tools_to_py(err: nerf_asset_tools::ToolsError, file: &std::path::Path) -> PyErr {
    match err {
        nerf_asset_tools::ToolsError::Backend(b) => to_py(Error::Backend(b), Some(file)),
        nerf_asset_tools::ToolsError::Engine(e) => to_py(e, Some(file)),
        other => with_fields(
            NerfAssetError::new_err(format!("{}: {other}", file.display())),
            Some(file),
            None,
        ),
    }
}

fn build(py: Python<'_>, err: Error, file: Option<&std::path::Path>) -> PyResult<PyErr> {
    let prefix = |msg: String| match file {
        Some(f) if !msg.starts_with(&*f.to_string_lossy()) => format!("{}: {msg}", f.display()),
        _ => msg,
    };
    Ok(match err {
        Error::Format(f) => {
            let report = f.report().cloned();
            let named = format_file(&f).map(|p| p.to_path_buf());
            let file = named.as_deref().or(file);
            let msg = prefix(f.to_string());
            match report {
                Some(report) => {
                    let e = ValidationError::new_err(msg);
                    let problems: Vec<_> = report_errors(&report)
                        .map(|p| problem_dict(py, p))
                        .collect::<PyResult<_>>()?;
                    e.value(py).setattr("problems", problems)?;
                    let field = report_errors(&report).next().map(|p| p.path.clone());
                    with_fields(e, file, field)
                }
                None => with_fields(FormatError::new_err(msg), file, None),
            }
        }
        Error::Backend(RustBackendError::Cancelled) => with_fields(
            CancelledError::new_err(prefix("cancelled".into())),
            file,
            None,
        ),
        Error::Backend(b) => with_fields(BackendError::new_err(prefix(b.to_string())), file, None),
        Error::UnknownBackend(name) => pyo3::exceptions::PyValueError::new_err(format!(
            "backend={name:?}: expected \"cpu\", \"wgpu\" or \"auto\""
        )),
        Error::Core(c) => with_fields(ConventionsError::new_err(prefix(c.to_string())), file, None),
        Error::File { path, message } => with_fields(
            FormatError::new_err(format!("{}: {message}", path.display())),
            Some(&path),
            None,
        ),
        Error::Io { path, source } => with_fields(
            FormatError::new_err(format!("{}: {source}", path.display())),
            Some(&path),
            None,
        ),
        other => with_fields(
            NerfAssetError::new_err(prefix(other.to_string())),
            file,
            None,
        ),
    })
}

fn report_errors(report: &Report) -> impl Iterator<Item = &nerf_asset::format::Problem> {
    report.with_severity(Severity::Error)
}

fn format_file(f: &RustFormatError) -> Option<&std::path::Path> {
    match f {
        RustFormatError::Invalid { file, .. }
        | RustFormatError::LimitExceeded { file, .. }
        | RustFormatError::Write { file, .. } => file.as_deref(),
        RustFormatError::Io { path, .. } => Some(path),
        _ => None,
    }
}

/// Sets `file` and `field` on the exception value.
pub fn with_fields(e: PyErr, file: Option<&std::path::Path>, field: Option<String>) -> PyErr {
    Python::attach(|py| {
        let v = e.value(py);
        let file = file.map(|f| f.display().to_string());
        // Setting attributes on a fresh exception instance cannot fail.
        let _ = v.setattr("file", file);
        let _ = v.setattr("field", field);
        if !v.hasattr("problems").unwrap_or(false) {
            let _ = v.setattr("problems", Vec::<Py<PyAny>>::new());
        }
    });
    e
}
