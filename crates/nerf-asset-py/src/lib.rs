//! `nerf-asset-py`: the Python module `nerf_asset` (pyo3, built by maturin as an abi3 wheel):
//! numpy in, numpy out, on the facade engine and the tools. It holds no engine logic: each
//! function converts arguments, releases the GIL, calls the facade (or the tools for bake,
//! calibrate, mesh and the `inspect --json` overview) and converts the result.
//!
//! What it is not: a second engine (everything runs through `nerf_asset::Engine` and
//! `Scene`), nor a CLI. Errors become the `NerfAssetError` hierarchy ([`errors`]); the GIL is
//! released during every computation, so Python threads (and Ray workers) run in parallel.
//! The stubs are `nerf_asset.pyi` beside Cargo.toml; the tests are `tests/*.py` (pytest, run
//! by `cargo xtask test`).

mod asset;
mod engines;
mod errors;
mod fit;
mod interrupt;
mod save;

use std::path::PathBuf;
use std::time::Instant;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use nerf_asset::format::Limits;
use nerf_asset::{AssetFile, BackendChoice, Conventions};

pub use asset::Asset;

/// `"cpu" | "wgpu" | "auto"` as the facade's choice.
fn parse_backend(s: &str) -> PyResult<BackendChoice> {
    s.parse().map_err(|_| {
        PyValueError::new_err(format!(
            "backend={s:?}: expected \"cpu\", \"wgpu\" or \"auto\""
        ))
    })
}

/// A JSON value as the Python object `json.loads` would give.
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| PyValueError::new_err(format!("cannot write JSON: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Conventions from a dict with SEMANTICS.md names (absent keys take the defaults).
fn conventions(py: Python<'_>, c: Option<&Bound<'_, PyAny>>) -> PyResult<Conventions> {
    let Some(c) = c else {
        return Ok(Conventions::default());
    };
    let text: String = py.import("json")?.call_method1("dumps", (c,))?.extract()?;
    Conventions::from_json(&text).map_err(|e| {
        errors::with_fields(
            errors::ConventionsError::new_err(format!("conventions: {e}")),
            None,
            None,
        )
    })
}

/// Opens `path` (.gltf or .glb), validates it and picks the extension node with glTF node
/// index `node` (default: the first). `conventions`: a dict with SEMANTICS.md names, e.g.
/// `{"grid_mode": "tcnn"}`. `threads`: run the CPU backend on a pool of its own with this
/// many threads instead of the process-wide one. Raises `ValidationError` (with `problems`)
/// for an invalid file, `FormatError` for one that cannot be read.
#[pyfunction]
#[pyo3(signature = (path, node=None, conventions=None, threads=None))]
fn open(
    py: Python<'_>,
    path: PathBuf,
    node: Option<usize>,
    conventions: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
) -> PyResult<Asset> {
    let conventions = crate::conventions(py, conventions)?;
    let (file, index, size, wall) = py
        .detach(|| -> Result<_, nerf_asset::Error> {
            let start = Instant::now();
            let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            let file = AssetFile::open(&path)?;
            let index = file.node_position(node)?;
            Ok((file, index, size, start.elapsed()))
        })
        .map_err(|e| errors::to_py(e, Some(&path)))?;
    Ok(Asset::new(file, index, conventions, threads, size, wall))
}

/// Every problem in the file, errors first: a list of dicts with `severity`, `code`, `path`
/// (dotted, as in messages), `pointer` (RFC 6901) and `message`. An empty list: valid.
/// Raises `FormatError` only when the file cannot be read at all.
#[pyfunction]
fn validate<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Vec<Bound<'py, PyDict>>> {
    if path.is_dir() {
        return Err(errors::with_fields(
            errors::FormatError::new_err(format!(
                "{}: is a directory, expected a .gltf or .glb file",
                path.display()
            )),
            Some(&path),
            None,
        ));
    }
    let report = py
        .detach(|| nerf_asset::format::validate_path(&path, &Limits::default()))
        .map_err(|e| errors::to_py(e.into(), Some(&path)))?
        .0;
    use nerf_asset::format::Severity;
    [Severity::Error, Severity::Warning, Severity::Info]
        .into_iter()
        .flat_map(|s| report.with_severity(s))
        .map(|p| errors::problem_dict(py, p))
        .collect()
}

/// The GPU adapters wgpu sees: dicts with `name`, `backend`, `driver`, `driver_info` and
/// `device_type`.
#[pyfunction]
fn adapters(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    let list = py.detach(nerf_asset::adapters);
    list.into_iter()
        .map(|a| {
            let d = PyDict::new(py);
            d.set_item("name", a.name)?;
            d.set_item("backend", a.backend)?;
            d.set_item("driver", a.driver)?;
            d.set_item("driver_info", a.driver_info)?;
            d.set_item("device_type", a.device_type)?;
            Ok(d)
        })
        .collect()
}

/// Writes `image` ((H, W) gray, or (H, W, C) with C = 1..4: gray, gray + alpha, RGB, RGBA;
/// values in [0, 1], clamped) as a PNG of `bit_depth` 8 or 16 with the encoder
/// `nerf-asset render` uses (SEMANTICS.md section 11 quantization). An existing file is
/// kept unless `overwrite=True`.
#[pyfunction]
#[pyo3(signature = (path, image, bit_depth=8, overwrite=false))]
fn save_png(
    py: Python<'_>,
    path: PathBuf,
    image: &Bound<'_, PyAny>,
    bit_depth: u8,
    overwrite: bool,
) -> PyResult<()> {
    use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
    let depth = match bit_depth {
        8 => nerf_asset::BitDepth::Eight,
        16 => nerf_asset::BitDepth::Sixteen,
        b => {
            return Err(PyValueError::new_err(format!(
                "bit_depth: {b} is not 8 or 16"
            )))
        }
    };
    let arr = py
        .import("numpy")?
        .call_method1(
            "ascontiguousarray",
            (real_array(py, image, "image")?, "float32"),
        )?
        .cast_into::<PyArrayDyn<f32>>()?;
    let shape = arr.shape().to_vec();
    let (h, w, c) = match shape.as_slice() {
        [h, w] => (*h, *w, 1),
        [h, w, c] if (1..=4).contains(c) => (*h, *w, *c),
        _ => {
            return Err(PyValueError::new_err(format!(
                "image: expected shape (H, W) or (H, W, 1..4), got {shape:?}"
            )))
        }
    };
    let ro = arr.readonly();
    let data = ro.as_slice()?;
    py.detach(|| -> Result<(), nerf_asset::Error> {
        let png = nerf_asset::encode_png(
            nerf_asset::FloatImage {
                width: w as u32,
                height: h as u32,
                channels: c,
                data,
            },
            depth,
        )?;
        save::write_file(&path, &png, overwrite)
    })
    .map_err(|e| errors::to_py(e, Some(&path)))
}

/// `obj` as a numpy array of real numbers (ints or floats), or a `TypeError` naming `name`:
/// numpy would also turn bools, numeric strings and objects into floats.
pub(crate) fn real_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let given = py
        .import("numpy")?
        .call_method1("asarray", (obj,))
        .map_err(|e| PyValueError::new_err(format!("{name}: not an array: {e}")))?;
    let dtype = given.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{name}: expected real numbers (an int or float array), got a {} array",
            dtype.str()?
        )));
    }
    Ok(given)
}

/// Load, validate, render and query ADOBE_nerf_asset glTF neural assets: numpy in, numpy
/// out, with the GIL released during every computation.
#[pymodule]
#[pyo3(name = "nerf_asset")]
fn nerf_asset_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(open, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(adapters, m)?)?;
    m.add_function(wrap_pyfunction!(save_png, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_images, m)?)?;
    m.add_class::<Asset>()?;
    errors::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
