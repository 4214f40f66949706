//! `nerf_asset.Asset`: one extension node of an opened file, with its conventions, and the
//! scenes it has prepared per backend. Every method releases the GIL while it computes.

use std::path::{Path, PathBuf};
use std::time::Duration;

use glam::Vec3;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use nerf_asset::{
    AssetFile, BackendError, BackendKind, CameraRequest, Control, Conventions, CoreError, Error,
    FrameRequest, QueryOutput,
};
use nerf_asset_tools::{bake, calibrate, mesh, turntable};

use crate::engines::{EngineKey, Scenes, SharedScene};
use crate::errors::{problem_dict, to_py, tools_to_py, with_fields, NerfAssetError};
use crate::interrupt::interruptible;
use crate::{json_to_py, parse_backend};

/// One `ADOBE_nerf_asset` node of a `.gltf` / `.glb` file, ready to query, render, bake,
/// calibrate, export its mesh and save. Create it with `nerf_asset.open(path)`.
#[pyclass(module = "nerf_asset", frozen)]
pub struct Asset {
    file: AssetFile,
    /// Position of the node in `file.document.nodes`.
    index: usize,
    conventions: Conventions,
    threads: Option<usize>,
    size: u64,
    wall: Duration,
    scenes: Scenes,
    /// The report of the fit that made this asset (`fit_mesh`, `fit_images`), else None.
    fit_report: Option<Py<PyAny>>,
}

impl Asset {
    pub fn new(
        file: AssetFile,
        index: usize,
        conventions: Conventions,
        threads: Option<usize>,
        size: u64,
        wall: Duration,
    ) -> Asset {
        Asset {
            file,
            index,
            conventions,
            threads,
            size,
            wall,
            scenes: Scenes::default(),
            fit_report: None,
        }
    }

    /// The asset with the report of the fit that made it.
    pub fn with_fit_report(mut self, report: Py<PyAny>) -> Asset {
        self.fit_report = Some(report);
        self
    }

    fn path(&self) -> &Path {
        &self.file.path
    }

    fn asset(&self) -> &nerf_asset::format::Asset {
        &self.file.document.nodes[self.index].asset
    }

    fn node_index(&self) -> usize {
        self.file.document.nodes[self.index].node_index
    }

    fn key(&self, backend: &str) -> PyResult<EngineKey> {
        Ok(EngineKey {
            choice: parse_backend(backend)?,
            threads: self.threads,
        })
    }

    fn err(&self, e: Error) -> PyErr {
        to_py(e, Some(self.path()))
    }

    fn scene(&self, key: EngineKey) -> Result<SharedScene, Error> {
        self.scenes.get(key, |engine| {
            engine.prepare(self.asset(), &self.conventions)
        })
    }

    /// The query in chunks of [`QUERY_CHUNK`] points, `token` polled between them (one
    /// chunk takes a fraction of a second), the outputs appended in order.
    fn query_chunked(
        &self,
        key: EngineKey,
        pts: &[Vec3],
        dirs: Option<&[Vec3]>,
        token: &nerf_asset::CancelToken,
    ) -> Result<QueryOutput, Error> {
        let scene = self.scene(key)?;
        let mut out: Option<QueryOutput> = None;
        for (i, chunk) in pts.chunks(QUERY_CHUNK).enumerate() {
            if token.is_cancelled() {
                return Err(Error::Backend(BackendError::Cancelled));
            }
            let d = dirs.map(|d| &d[i * QUERY_CHUNK..i * QUERY_CHUNK + chunk.len()]);
            let q = scene.query(chunk, d)?;
            match &mut out {
                None => out = Some(q),
                Some(o) => append_query(o, q),
            }
        }
        match out {
            Some(q) => Ok(q),
            // No points: the backend's own answer for an empty query.
            None => scene.query(pts, dirs),
        }
    }

    /// The engine (for the tools' generic bake and calibrate, which take a backend).
    fn engine(&self, key: EngineKey) -> Result<nerf_asset::Engine, Error> {
        crate::engines::engine(key)
    }
}

/// Points per query chunk: Ctrl-C is seen between chunks.
const QUERY_CHUNK: usize = 1 << 20;

/// `b`'s points after `a`'s (same model, same strides).
fn append_query(a: &mut QueryOutput, b: QueryOutput) {
    a.len += b.len;
    a.spatial.extend_from_slice(&b.spatial);
    a.sigma.extend_from_slice(&b.sigma);
    a.diffuse.extend_from_slice(&b.diffuse);
    a.features.extend_from_slice(&b.features);
    a.vdep.extend_from_slice(&b.vdep);
    a.color.extend_from_slice(&b.color);
}

/// Points or directions as an `(N, 3)` float32 array (converted when given anything else
/// numpy can read as one).
fn vec3_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let np = py.import("numpy")?;
    let given = crate::real_array(py, obj, name)?;
    let arr = np
        .call_method1("ascontiguousarray", (given, "float32"))
        .map_err(|e| PyValueError::new_err(format!("{name}: not a float array: {e}")))?;
    let arr = arr.cast_into::<PyArrayDyn<f32>>()?;
    let shape = arr.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape (N, 3), got {shape:?}"
        )));
    }
    Ok(arr)
}

/// `n` or `(nx, ny, nz)`.
fn shape3(v: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<[usize; 3]>> {
    let v: Option<Vec<usize>> = match v {
        None => None,
        Some(o) => Some(match o.extract::<usize>() {
            Ok(n) => vec![n],
            Err(_) => o.extract::<Vec<usize>>().map_err(|_| {
                PyValueError::new_err(format!("{name}: expected n or (nx, ny, nz)"))
            })?,
        }),
    };
    match v.as_deref() {
        None => Ok(None),
        Some([n]) => Ok(Some([*n; 3])),
        Some([a, b, c]) => Ok(Some([*a, *b, *c])),
        Some(other) => Err(PyValueError::new_err(format!(
            "{name}: expected n or (nx, ny, nz), got {other:?}"
        ))),
    }
}

#[pymethods]
impl Asset {
    /// The file this asset was read from.
    #[getter(path)]
    fn py_path(&self) -> PathBuf {
        self.file.path.clone()
    }

    /// The glTF node index of this extension node.
    #[getter(node)]
    fn py_node(&self) -> usize {
        self.node_index()
    }

    /// The overview `nerf-asset inspect --json` prints for the file (every extension node).
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let nodes: Vec<_> = self.file.document.nodes.iter().collect();
        let v = nerf_asset_tools::inspect::overview(
            self.path(),
            self.size,
            &self.file,
            &nodes,
            self.wall,
        );
        json_to_py(py, &v)
    }

    /// The load's warnings, as dicts like `validate()`'s.
    #[getter]
    fn warnings<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.file.warnings().map(|p| problem_dict(py, p)).collect()
    }

    /// The conventions this asset runs under, as a dict with SEMANTICS.md names.
    #[getter]
    fn conventions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(self.conventions).map_err(|e| {
            PyValueError::new_err(format!("conventions cannot be written as JSON: {e}"))
        })?;
        json_to_py(py, &v)
    }

    /// The figures of the fit that made this asset (`fit_mesh`, `fit_images`: the dict the
    /// CLI's `--report` writes), or None for an opened file.
    #[getter]
    fn fit_report(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.fit_report.as_ref().map(|r| r.clone_ref(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "<nerf_asset.Asset {} node {}>",
            self.path().display(),
            self.node_index()
        )
    }

    /// Evaluates the network at `points` ((N, 3) float32, asset frame) and, with `dirs`
    /// (one per point), the view-dependent part. Returns float32 arrays named as in
    /// `nerf-asset query`'s .npz: spatial (N, S), sigma (N,), diffuse (N, 3), features
    /// (N, F) and, with dirs, vdep (N, V) and color (N, 3). Inputs that are already
    /// C-contiguous float32 are read in place (do not modify them while the query runs);
    /// outputs are handed to numpy without a copy.
    #[pyo3(signature = (points, dirs=None, backend="auto"))]
    fn query<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        dirs: Option<&Bound<'py, PyAny>>,
        backend: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let key = self.key(backend)?;
        let pts_arr = vec3_array(py, points, "points")?;
        let dirs_arr = dirs.map(|d| vec3_array(py, d, "dirs")).transpose()?;
        let pts_ro = pts_arr.readonly();
        let dirs_ro = dirs_arr.as_ref().map(|d| d.readonly());
        let pts: &[Vec3] = bytemuck::cast_slice(pts_ro.as_slice()?);
        let dirs: Option<&[Vec3]> = match &dirs_ro {
            Some(d) => Some(bytemuck::cast_slice(d.as_slice()?)),
            None => None,
        };
        if let Some(d) = dirs {
            if d.len() != pts.len() {
                return Err(PyValueError::new_err(format!(
                    "dirs: {} directions for {} points (one per point)",
                    d.len(),
                    pts.len()
                )));
            }
        }
        let q = interruptible(py, |token| self.query_chunked(key, pts, dirs, token))?
            .map_err(|e| self.err(e))?;
        let n = q.len;
        let out = PyDict::new(py);
        let arr2 = |v: Vec<f32>, cols: usize| {
            Array2::from_shape_vec((n, cols), v)
                .map_err(|e| PyValueError::new_err(format!("query output shape: {e}")))
        };
        out.set_item(
            "spatial",
            arr2(q.spatial, q.spatial_stride)?.into_pyarray(py),
        )?;
        out.set_item("sigma", Array1::from_vec(q.sigma).into_pyarray(py))?;
        out.set_item(
            "diffuse",
            arr2(q.diffuse.into_flattened(), 3)?.into_pyarray(py),
        )?;
        out.set_item(
            "features",
            arr2(q.features, q.feature_stride)?.into_pyarray(py),
        )?;
        if dirs.is_some() {
            out.set_item("vdep", arr2(q.vdep, q.vdep_stride)?.into_pyarray(py))?;
            out.set_item("color", arr2(q.color.into_flattened(), 3)?.into_pyarray(py))?;
        }
        Ok(out)
    }

    /// Renders one frame as an (H, W, 4) float32 array (RGBA in [0, 1], alpha = 1 - final
    /// transmittance), the same frame `nerf-asset render` writes. Camera values default to
    /// the asset's own and are clamped to its `*_minmax` ranges with a Python warning
    /// (`unclamped=True` keeps them); colour options default to the asset's. With
    /// `depth=True` returns `(rgba, depth)`, depth (H, W) the expected termination distance
    /// (0 where nothing was hit). `pose`: a 4 x 4 camera-to-world matrix (rows) in the
    /// Blender / NeRF convention (the camera looks along its -Z, image y up), in the asset
    /// frame, as `render --poses` reads from transforms.json; `fov` is then its vertical
    /// field of view, and azim / elev / dist / lookat must not be given.
    #[pyo3(signature = (
        width=800, height=800, *, azim=None, elev=None, dist=None, lookat=None, fov=None,
        spp=1, background=None, exposure=None, gamma=None, color_temperature=None,
        skip=true, unclamped=false, depth=false, backend="auto", pose=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
        azim: Option<f32>,
        elev: Option<f32>,
        dist: Option<f32>,
        lookat: Option<[f32; 3]>,
        fov: Option<f32>,
        spp: u32,
        background: Option<[f32; 3]>,
        exposure: Option<f32>,
        gamma: Option<f32>,
        color_temperature: Option<f32>,
        skip: bool,
        unclamped: bool,
        depth: bool,
        backend: &str,
        pose: Option<[[f32; 4]; 4]>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let key = self.key(backend)?;
        if pose.is_some()
            && (azim.is_some() || elev.is_some() || dist.is_some() || lookat.is_some())
        {
            return Err(PyValueError::new_err(
                "pose: give either pose or azim / elev / dist / lookat",
            ));
        }
        let asset = self.asset();
        // The engine's frame request: the same checks, defaults and clamping as `render`
        // and `serve`'s /render.
        let request = FrameRequest {
            camera: CameraRequest {
                dist,
                elev,
                azim,
                lookat,
                fov_deg: fov,
                width,
                height,
                unclamped,
            },
            background,
            exposure,
            gamma,
            color_temperature,
            spp: Some(spp),
            no_skip: !skip,
            depth,
        };
        let frame = request.resolve(asset).map_err(|e| match e {
            Error::Core(CoreError::Option { option, message }) => {
                PyValueError::new_err(format!("{option}: {message}"))
            }
            other => self.err(other),
        })?;
        if !frame.warnings.is_empty() {
            let w = py.import("warnings")?;
            for msg in frame.warnings {
                w.call_method1("warn", (msg,))?;
            }
        }
        let (mut camera, options) = (frame.camera, frame.options);
        if let Some(rows) = pose {
            let c2w = glam::Mat4::from_cols_array_2d(&rows).transpose();
            let fov = fov.unwrap_or(nerf_asset::core::camera::DEFAULT_FOV_DEG);
            camera = nerf_asset_fit::poses::camera_from_pose(c2w, fov, width, height)
                .map_err(|e| PyValueError::new_err(format!("pose: {e}")))?;
        }
        let image = interruptible(py, |token| {
            let control = Control::new().cancel(token);
            self.scene(key)?.render(&camera, &options, &control)
        })?
        .map_err(|e| self.err(e))?;
        let (h, w) = (image.height as usize, image.width as usize);
        let rgba = Array3::from_shape_vec((h, w, 4), image.rgba)
            .map_err(|e| PyValueError::new_err(format!("render output shape: {e}")))?
            .into_pyarray(py)
            .into_any();
        match image.depth {
            Some(d) if depth => {
                let d = Array2::from_shape_vec((h, w), d)
                    .map_err(|e| PyValueError::new_err(format!("depth output shape: {e}")))?
                    .into_pyarray(py)
                    .into_any();
                Ok(PyTuple::new(py, [rgba, d])?.into_any())
            }
            _ => Ok(rgba),
        }
    }

    /// Renders a turntable (`frames` frames orbiting the asset's azimuth range, as `render`
    /// would frame by frame) to `path`: `.gif`, `.mp4` (needs ffmpeg) or a numbered pattern
    /// like `frames_%04d.png`, the same files `nerf-asset render --turntable` writes. Every
    /// file appears at the end or none does; an existing one is kept (an error) unless
    /// `overwrite=True`.
    #[pyo3(signature = (
        path, frames=36, *, fps=24, width=400, height=400, elev=None, dist=None, lookat=None,
        fov=None, spp=1, background=None, exposure=None, gamma=None, color_temperature=None,
        skip=true, overwrite=false, backend="auto"
    ))]
    #[allow(clippy::too_many_arguments)]
    fn turntable(
        &self,
        py: Python<'_>,
        path: PathBuf,
        frames: u32,
        fps: u32,
        width: u32,
        height: u32,
        elev: Option<f32>,
        dist: Option<f32>,
        lookat: Option<[f32; 3]>,
        fov: Option<f32>,
        spp: u32,
        background: Option<[f32; 3]>,
        exposure: Option<f32>,
        gamma: Option<f32>,
        color_temperature: Option<f32>,
        skip: bool,
        overwrite: bool,
        backend: &str,
    ) -> PyResult<()> {
        let key = self.key(backend)?;
        let request = FrameRequest {
            camera: CameraRequest {
                dist,
                elev,
                azim: None,
                lookat,
                fov_deg: fov,
                width,
                height,
                unclamped: false,
            },
            background,
            exposure,
            gamma,
            color_temperature,
            spp: Some(spp),
            no_skip: !skip,
            depth: false,
        };
        request.check().map_err(|e| match e {
            Error::Core(CoreError::Option { option, message }) => {
                PyValueError::new_err(format!("{option}: {message}"))
            }
            other => self.err(other),
        })?;
        let spec = turntable::Turntable::new(&path, frames, fps, overwrite)
            .map_err(|e| tools_to_py(e, &path))?;
        let scene = self.scene(key).map_err(|e| self.err(e))?;
        interruptible(py, |token| {
            let mut scene = scene.write();
            let control = Control::new().cancel(token);
            turntable::write(&mut scene, self.asset(), &request, &spec, &control)
        })?
        .map(|_| ())
        .map_err(|e| tools_to_py(e, &path))
    }

    /// Recomputes the density and distance grids from the network (SEMANTICS.md section
    /// 8), keeping every other field; returns a new Asset (not saved: call `save`).
    /// `density_shape` / `distance_shape`: n or (nx, ny, nz), default the asset's.
    #[pyo3(signature = (density_shape=None, distance_shape=None, backend="auto"))]
    fn bake(
        &self,
        py: Python<'_>,
        density_shape: Option<&Bound<'_, PyAny>>,
        distance_shape: Option<&Bound<'_, PyAny>>,
        backend: &str,
    ) -> PyResult<Asset> {
        let (density_shape, distance_shape) = (
            shape3(density_shape, "density_shape")?,
            shape3(distance_shape, "distance_shape")?,
        );
        let key = self.key(backend)?;
        let baked = interruptible(py, |token| -> PyResult<nerf_asset::format::Asset> {
            let options = bake::BakeOptions {
                density_shape,
                distance_shape,
                cancel: Some(token.clone()),
            };
            let mut engine = self.engine(key).map_err(|e| self.err(e))?;
            let (asset, _report) = engine
                .run(|b| bake::bake(b, self.asset(), &self.conventions, &options, &mut |_| {}))
                .map_err(|e| tools_to_py(e, self.path()))?;
            Ok(asset)
        })??;
        let mut file = self.file.clone();
        file.document.nodes[self.index].asset = baked;
        Ok(Asset::new(
            file,
            self.index,
            self.conventions,
            self.threads,
            self.size,
            self.wall,
        ))
    }

    /// SEMANTICS.md section 13: ranks the convention combinations the density grid can tell
    /// apart. Returns the dict `nerf-asset calibrate --json` prints (`rows`, `winner`, ...);
    /// `winner` can be passed back as `open(path, conventions=...)`.
    #[pyo3(signature = (samples=None, seed=None, backend="auto"))]
    fn calibrate<'py>(
        &self,
        py: Python<'py>,
        samples: Option<usize>,
        seed: Option<u64>,
        backend: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut options = calibrate::CalibrateOptions::default();
        if let Some(s) = samples {
            if s < 2 {
                return Err(PyValueError::new_err("samples: must be at least 2"));
            }
            options.samples = s;
        }
        if let Some(s) = seed {
            options.seed = s;
        }
        let key = self.key(backend)?;
        let value = interruptible(py, |token| -> PyResult<serde_json::Value> {
            options.cancel = Some(token.clone());
            let mut engine = self.engine(key).map_err(|e| self.err(e))?;
            let cal = engine
                .run(|b| calibrate::calibrate(b, self.asset(), &self.conventions, &options))
                .map_err(|e| tools_to_py(e, self.path()))?;
            serde_json::to_value(&cal)
                .map_err(|e| PyValueError::new_err(format!("calibration as JSON: {e}")))
        })??;
        json_to_py(py, &value)
    }

    /// The stored coarse mesh as `(verts, faces)`: (V, 3) float32 positions in the asset
    /// frame and (F, 3) uint32 vertex indices, as `nerf-asset mesh` exports it.
    fn mesh<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let tri = py
            .detach(|| mesh::stored_mesh(&self.file.document, self.index))
            .map_err(|e| {
                with_fields(
                    NerfAssetError::new_err(format!(
                        "{}: node {}: {e}",
                        self.path().display(),
                        self.node_index()
                    )),
                    Some(self.path()),
                    Some(format!(
                        "nodes[{}].extensions.ADOBE_nerf_asset.mesh_verts",
                        self.node_index()
                    )),
                )
            })?;
        let (nv, nf) = (tri.vertex_count(), tri.face_count());
        let verts = Array2::from_shape_vec((nv, 3), tri.positions.into_flattened())
            .map_err(|e| PyValueError::new_err(format!("mesh shape: {e}")))?;
        let faces = Array2::from_shape_vec((nf, 3), tri.faces.into_flattened())
            .map_err(|e| PyValueError::new_err(format!("mesh shape: {e}")))?;
        PyTuple::new(
            py,
            [
                verts.into_pyarray(py).into_any(),
                faces.into_pyarray(py).into_any(),
            ],
        )
    }

    /// Writes the whole document (this asset's node included, e.g. after `bake`) to `path`:
    /// `.gltf` or `.glb` by its extension. An existing file is kept unless `overwrite=True`;
    /// the file is written beside the target and renamed into place.
    #[pyo3(signature = (path, overwrite=false))]
    fn save(&self, py: Python<'_>, path: PathBuf, overwrite: bool) -> PyResult<()> {
        py.detach(|| crate::save::save(&self.file.document, &path, overwrite))
            .map_err(|e| to_py(e, Some(&path)))
    }

    /// Which backend `backend` resolves to for this asset (preparing it there): "cpu" or
    /// "wgpu", after any fallback.
    #[pyo3(signature = (backend="auto"))]
    fn backend_kind(&self, py: Python<'_>, backend: &str) -> PyResult<String> {
        let key = self.key(backend)?;
        let scene = py.detach(|| self.scene(key)).map_err(|e| self.err(e))?;
        let kind = scene.kind();
        Ok(match kind {
            BackendKind::Cpu => "cpu".into(),
            _ => "wgpu".into(),
        })
    }
}
