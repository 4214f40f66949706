//! [`Scene`]: one asset prepared on an [`Engine`], ready to render, query, bake and probe.

use glam::Vec3;
use nerf_asset_core::{
    resolve_orbit, Asset, Backend, BackendError, Camera, CameraRequest, Control, Conventions,
    Image, Model, OrbitParams, QueryOutput, RenderOptions,
};

use crate::any::{AnyBackend, AnyModel, BackendKind};
use crate::engine::{fallback_note, Engine};
use crate::orbit::CameraRanges;
use crate::Error;

/// An asset prepared on an engine's backend. Every operation takes `&mut self` because under
/// `auto` a device fault re-prepares the scene on the CPU (one note) and carries on there.
pub struct Scene {
    engine: Engine,
    prepared: AnyModel,
    model: Model,
    orbit: OrbitParams,
    ranges: CameraRanges,
    options: RenderOptions,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("engine", &self.engine)
            .field("prepared", &self.prepared)
            .finish()
    }
}

/// What a scene keeps of its asset besides the model: the camera and colour settings.
struct Settings {
    orbit: OrbitParams,
    ranges: CameraRanges,
    options: RenderOptions,
}

impl Settings {
    fn of(asset: &Asset) -> Settings {
        Settings {
            orbit: resolve_orbit(asset, &CameraRequest::default()).0,
            ranges: CameraRanges::of(asset),
            options: RenderOptions::from_asset(asset),
        }
    }
}

impl Scene {
    pub(crate) fn prepare(
        engine: Engine,
        asset: &Asset,
        conventions: &Conventions,
    ) -> Result<Scene, Error> {
        let settings = Settings::of(asset);
        Scene::on_engine(engine, Model::new(asset, conventions)?, settings)
    }

    pub(crate) fn prepare_owned(
        engine: Engine,
        asset: Asset,
        conventions: &Conventions,
    ) -> Result<Scene, Error> {
        let settings = Settings::of(&asset);
        Scene::on_engine(engine, Model::from_asset(asset, conventions)?, settings)
    }

    /// The scene of `model` on `engine`, with its asset's camera and colour settings.
    fn on_engine(mut engine: Engine, model: Model, settings: Settings) -> Result<Scene, Error> {
        let prepared = match engine.backend().prepare(&model) {
            Err(e) if engine.fall_back(&e) => engine.backend().prepare(&model)?,
            r => r?,
        };
        Ok(Scene {
            engine,
            prepared,
            model,
            orbit: settings.orbit,
            ranges: settings.ranges,
            options: settings.options,
        })
    }

    /// The engine this scene runs on (after a fallback: the CPU).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    pub fn kind(&self) -> BackendKind {
        self.engine.kind()
    }

    /// The backend's name (wgpu: adapter, API and driver).
    pub fn name(&self) -> String {
        self.engine.name()
    }

    /// The backend-independent prepared model (shapes, `q_tau`, bbox, dt, conventions).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The backend's prepared model, for [`Backend`] calls on [`Scene::backend`].
    pub fn prepared(&self) -> &AnyModel {
        &self.prepared
    }

    pub fn backend(&self) -> &AnyBackend {
        self.engine.backend()
    }

    /// The asset's default orbit (its `camera_*` values, 50 degree field of view).
    pub fn default_orbit(&self) -> OrbitParams {
        self.orbit
    }

    /// The ranges the asset lets a viewer orbit in (its `camera_*_minmax`).
    pub fn camera_ranges(&self) -> CameraRanges {
        self.ranges
    }

    /// The camera at the asset's default orbit for a `width x height` image.
    pub fn default_camera(&self, width: u32, height: u32) -> Camera {
        Camera::orbit(&self.orbit, width, height)
    }

    /// The asset's render options: its background, exposure, gamma and colour temperature,
    /// 1 spp, both skips on.
    pub fn default_options(&self) -> RenderOptions {
        self.options.clone()
    }

    /// A `width x height` frame from the asset's default camera with its own options.
    pub fn render_default(&mut self, width: u32, height: u32) -> Result<Image, Error> {
        let camera = self.default_camera(width, height);
        let options = self.default_options();
        self.render(&camera, &options, &Control::NONE)
    }

    /// Renders one frame under `control` (progress; cancellation per tile on the
    /// CPU, per wavefront sync on wgpu, failing with [`BackendError::Cancelled`]).
    pub fn render(
        &mut self,
        camera: &Camera,
        options: &RenderOptions,
        control: &Control,
    ) -> Result<Image, Error> {
        self.with_fallback(|b, m, _| b.render_controlled(m, camera, options, control))
    }

    /// Renders into `target`, a buffer on the wgpu device this scene runs on
    /// ([`Scene::frame_buffer`]), without reading the pixels back (row-major RGBA f32, the values [`Scene::render`]'s image
    /// holds; see [`nerf_asset_wgpu::Wgpu::render_to_buffer`]). A viewer that presents with
    /// the same device draws them from there. No CPU fallback: the buffer belongs to that
    /// device, so a CPU scene is an error.
    #[cfg(feature = "wgpu")]
    pub fn render_to_buffer(
        &self,
        camera: &Camera,
        options: &RenderOptions,
        control: &Control,
        target: &crate::FrameBuffer,
    ) -> Result<nerf_asset_core::RenderStats, Error> {
        match (self.engine.backend(), &self.prepared) {
            (AnyBackend::Wgpu(b), AnyModel::Wgpu(m)) => {
                Ok(b.render_to_buffer(m, camera, options, control, target.buffer())?)
            }
            _ => Err(Error::Backend(BackendError::InvalidInput(
                "render_to_buffer: this scene runs on the CPU backend; only a wgpu scene renders into a device buffer".into(),
            ))),
        }
    }

    /// SEMANTICS.md sections 5-7 per point: raw spatial output, sigma, diffuse, features and,
    /// with `dirs` (one per point), raw vdep output and sample colour.
    pub fn query(&mut self, pts: &[Vec3], dirs: Option<&[Vec3]>) -> Result<QueryOutput, Error> {
        self.with_fallback(|b, m, model| b.query(m, model, pts, dirs))
    }

    /// Raw spatial output 0 at every node of a density grid of `shape` (storage order).
    pub fn density_nodes(&mut self, shape: [usize; 3]) -> Result<Vec<f32>, Error> {
        self.with_fallback(|b, m, _| b.density_nodes(m, shape))
    }

    /// SEMANTICS.md section 8 occupancy of each point.
    pub fn occupancy(&mut self, pts: &[Vec3]) -> Result<Vec<bool>, Error> {
        self.with_fallback(|b, m, _| b.occupancy(m, pts))
    }

    /// SEMANTICS.md section 8 distance value at each point (what the distance skip reads).
    pub fn distance(&mut self, pts: &[Vec3]) -> Result<Vec<f32>, Error> {
        self.with_fallback(|b, m, _| b.distance(m, pts))
    }

    /// Raw spatial MLP output, stride `model().spatial_outputs()`.
    pub fn spatial(&mut self, pts: &[Vec3]) -> Result<Vec<f32>, Error> {
        self.with_fallback(|b, m, _| b.spatial(m, pts))
    }

    /// Raw vdep MLP output from raw spatial features and directions.
    pub fn view(&mut self, feats: &[f32], dirs: &[Vec3]) -> Result<Vec<f32>, Error> {
        self.with_fallback(|b, m, _| b.view(m, feats, dirs))
    }

    /// Encoded hash-grid features, stride `levels * features`.
    pub fn encode(&mut self, pts: &[Vec3]) -> Result<Vec<f32>, Error> {
        self.with_fallback(|b, m, _| b.encode(m, pts))
    }

    /// The 8 corner table indices of `level` at each point.
    pub fn hash_indices(&mut self, pts: &[Vec3], level: usize) -> Result<Vec<[u32; 8]>, Error> {
        self.with_fallback(|b, m, _| b.hash_indices(m, pts, level))
    }

    /// Moves the scene to the CPU after `fault` when its engine falls back; returns whether
    /// it did (the engine sent one note).
    pub fn fall_back(&mut self, fault: &BackendError) -> Result<bool, Error> {
        let adapter = self.engine.backend().name_line();
        let mut cpu = self.engine.clone();
        if !cpu.fall_back_silently(fault) {
            return Ok(false);
        }
        self.prepared = cpu.backend().prepare(&self.model)?;
        self.engine = cpu;
        self.engine.send_note(&fallback_note(&adapter, fault));
        Ok(true)
    }

    /// `work` once on the scene's backend and prepared model, without a fallback.
    pub(crate) fn attempt<T>(
        &self,
        work: impl Fn(&AnyBackend, &AnyModel, &Model) -> Result<T, BackendError>,
    ) -> Result<T, BackendError> {
        work(self.engine.backend(), &self.prepared, &self.model)
    }

    fn with_fallback<T>(
        &mut self,
        work: impl Fn(&AnyBackend, &AnyModel, &Model) -> Result<T, BackendError>,
    ) -> Result<T, Error> {
        match self.attempt(&work) {
            Err(e) if self.fall_back(&e)? => Ok(self.attempt(&work)?),
            r => Ok(r?),
        }
    }
}
