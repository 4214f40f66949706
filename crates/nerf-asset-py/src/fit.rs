//! `nerf_asset.fit_mesh` and `nerf_asset.fit_images`: the CLI's `fit mesh` / `fit images`
//! flags as keyword arguments, turned into the trainer's request (`nerf_asset_fit::request`,
//! shared with the CLI), run with the GIL released and interruptible ([`interruptible`]).
//! The optional `progress` callable gets one dict per training step and bake stage; if it
//! raises, the fit is cancelled and its exception propagates. The result is an in-memory
//! Asset (not saved: call `save`) whose `fit_report` is the CLI's `--report` dict.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use nerf_asset::format::{Document, LoadTimings, Report};
use nerf_asset::{AssetFile, CancelToken, Conventions};
use nerf_asset_fit::distill::{FitControl, FitProgress};
use nerf_asset_fit::images::{ImagesControl, ImagesProgress};
use nerf_asset_fit::request::{ImagesRequest, MeshRequest};
use nerf_asset_fit::FitError;
use nerf_asset_tools::bake::BakeProgress;

use crate::errors::{self, to_py, with_fields};
use crate::interrupt::interruptible;
use crate::Asset;

fn parse<T: std::str::FromStr>(name: &str, v: &str) -> PyResult<T>
where
    T::Err: std::fmt::Display,
{
    v.parse()
        .map_err(|e| PyValueError::new_err(format!("{name}={v:?}: {e}")))
}

/// The Python exception of a failed fit of `file`.
fn fit_to_py(e: FitError, file: &Path) -> PyErr {
    match e {
        FitError::Options(m) => PyValueError::new_err(m),
        FitError::Cancelled => to_py(
            nerf_asset::Error::Backend(nerf_asset::BackendError::Cancelled),
            Some(file),
        ),
        FitError::Engine(e) => to_py(e, Some(file)),
        FitError::Backend(b) => to_py(nerf_asset::Error::Backend(b), Some(file)),
        FitError::Tools(t) => errors::tools_to_py(t, file),
        e @ (FitError::Mesh(_) | FitError::Poses(_)) => {
            let m = e.to_string();
            let m = if m.contains(&*file.to_string_lossy()) {
                m
            } else {
                format!("{}: {m}", file.display())
            };
            with_fields(errors::FormatError::new_err(m), Some(file), None)
        }
        e => with_fields(
            errors::NerfAssetError::new_err(format!("{}: {e}", file.display())),
            Some(file),
            None,
        ),
    }
}

/// Calls the user's progress callable from the training thread; the first exception it
/// raises cancels the fit and is kept to be raised instead of the cancellation.
struct Callback<'a> {
    f: Option<&'a Py<PyAny>>,
    token: &'a CancelToken,
    raised: &'a Mutex<Option<PyErr>>,
}

impl Callback<'_> {
    fn send(&self, fill: impl FnOnce(&Bound<'_, PyDict>) -> PyResult<()>) {
        let Some(f) = self.f else { return };
        if self.token.is_cancelled() {
            return;
        }
        let r = Python::attach(|py| -> PyResult<()> {
            let d = PyDict::new(py);
            fill(&d)?;
            f.call1(py, (d,))?;
            Ok(())
        });
        if let Err(e) = r {
            let mut raised = self.raised.lock().unwrap_or_else(|p| p.into_inner());
            raised.get_or_insert(e);
            self.token.cancel();
        }
    }

    fn bake(&self, b: &BakeProgress) {
        self.send(|d| {
            d.set_item("stage", "bake")?;
            d.set_item("bake_stage", format!("{:?}", b.stage).to_lowercase())?;
            d.set_item("done", b.done)?;
            d.set_item("total", b.total)
        })
    }
}

fn step_dict(
    d: &Bound<'_, PyDict>,
    step: u64,
    total: Option<u64>,
    fraction: f64,
    loss: f64,
    samples_per_second: f64,
) -> PyResult<()> {
    d.set_item("stage", "train")?;
    d.set_item("step", step)?;
    d.set_item("total_steps", total)?;
    d.set_item("fraction", fraction)?;
    d.set_item("loss", loss)?;
    d.set_item("samples_per_second", samples_per_second)
}

/// Runs `work` interruptibly with a [`Callback`] on `progress`; a callback's exception wins
/// over the cancellation it caused.
fn run_fit<T: Send>(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    file: &Path,
    work: impl FnOnce(&Callback) -> Result<T, FitError> + Send,
) -> PyResult<T> {
    let raised = Mutex::new(None);
    let result = interruptible(py, |token| {
        work(&Callback {
            f: progress.as_ref(),
            token,
            raised: &raised,
        })
    })?;
    if let Some(e) = raised.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    result.map_err(|e| fit_to_py(e, file))
}

/// The fitted asset as an in-memory `Asset` (named after its source) with its report.
fn fitted(
    py: Python<'_>,
    source: &Path,
    asset: nerf_asset::format::Asset,
    report: &serde_json::Value,
    wall: Duration,
) -> PyResult<Asset> {
    let file = AssetFile {
        path: source.to_path_buf(),
        document: Document::from_asset(asset),
        report: Report::default(),
        timings: LoadTimings::default(),
    };
    let report = crate::json_to_py(py, report)?.unbind();
    Ok(Asset::new(file, 0, Conventions::default(), None, 0, wall).with_fit_report(report))
}

/// Distils the textured mesh at `path` (.glb, .gltf or .obj with its .mtl) into an asset, as
/// `nerf-asset fit mesh` does, with its flags as keywords: `preset` "small" | "default",
/// `steps` or `seconds` (neither: 60 s), `seed`, `appearance` "unlit" | "lit", `batch`
/// (samples per step), `threads` (0: all cores), `eval_views` held-out orbit views of
/// `eval_size` pixels scored against the mesh (0: none). `progress(dict)` is called per step
/// and bake stage. Returns the asset (not saved); `asset.fit_report` holds the figures.
#[pyfunction]
#[pyo3(signature = (path, *, preset="small", steps=None, seconds=None, seed=0, appearance="unlit", batch=None, threads=0, eval_views=20, eval_size=200, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_mesh(
    py: Python<'_>,
    path: PathBuf,
    preset: &str,
    steps: Option<u64>,
    seconds: Option<f64>,
    seed: u64,
    appearance: &str,
    batch: Option<usize>,
    threads: usize,
    eval_views: u32,
    eval_size: u32,
    progress: Option<Py<PyAny>>,
) -> PyResult<Asset> {
    let start = Instant::now();
    let request = MeshRequest {
        preset: parse("preset", preset)?,
        steps,
        seconds,
        seed,
        appearance: parse("appearance", appearance)?,
        batch,
        threads,
        eval_views,
        eval_size,
    };
    request.options().map_err(|e| fit_to_py(e, &path))?;
    let fit = run_fit(py, progress, &path, |cb| {
        let on = |p: &FitProgress| match *p {
            FitProgress::Step {
                step,
                total_steps,
                fraction,
                loss,
                sample_psnr,
                samples_per_second,
            } => cb.send(|d| {
                step_dict(d, step, total_steps, fraction, loss, samples_per_second)?;
                d.set_item("sample_psnr", sample_psnr)
            }),
            FitProgress::Bake(b) => cb.bake(&b),
        };
        let control = FitControl {
            cancel: Some(cb.token),
            progress: Some(&on),
        };
        request.run(&path, &control)
    })?;
    let report = request.report(&path, None, &fit, start.elapsed().as_secs_f64());
    fitted(py, &path, fit.asset, &report, start.elapsed())
}

/// Trains an asset on the posed images of `transforms` (a NeRF-synthetic or instant-ngp
/// transforms.json), as `nerf-asset fit images` does, with its flags as keywords: `test` /
/// `val` transforms scored through the engine (the first `views` of each; 0: all), `preset`,
/// `steps` or `seconds` (neither: 60 s), `seed`, `background` "white" | "black" | "random",
/// `threads`. `progress(dict)` is called per step and bake stage. Returns the asset (not
/// saved); `asset.fit_report` holds the figures.
#[pyfunction]
#[pyo3(signature = (transforms, *, test=None, val=None, views=0, preset="small", steps=None, seconds=None, seed=0, background="white", threads=0, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_images(
    py: Python<'_>,
    transforms: PathBuf,
    test: Option<PathBuf>,
    val: Option<PathBuf>,
    views: usize,
    preset: &str,
    steps: Option<u64>,
    seconds: Option<f64>,
    seed: u64,
    background: &str,
    threads: usize,
    progress: Option<Py<PyAny>>,
) -> PyResult<Asset> {
    let start = Instant::now();
    let request = ImagesRequest {
        test,
        val,
        views,
        preset: parse("preset", preset)?,
        steps,
        seconds,
        seed,
        background: parse("background", background)?,
        threads,
    };
    request.options().map_err(|e| fit_to_py(e, &transforms))?;
    let fit = run_fit(py, progress, &transforms, |cb| {
        let on = |p: &ImagesProgress| match *p {
            ImagesProgress::Step {
                step,
                total_steps,
                fraction,
                loss,
                test_psnr,
                samples_per_second,
            } => cb.send(|d| {
                step_dict(d, step, total_steps, fraction, loss, samples_per_second)?;
                d.set_item("test_psnr", test_psnr)
            }),
            ImagesProgress::Bake(b) => cb.bake(&b),
        };
        let control = ImagesControl {
            cancel: Some(cb.token),
            progress: Some(&on),
        };
        request.run(&transforms, &control)
    })?;
    let report = request.report(&transforms, None, &fit, start.elapsed().as_secs_f64());
    fitted(py, &transforms, fit.asset, &report, start.elapsed())
}
