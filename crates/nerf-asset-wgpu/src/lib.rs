//! `nerf-asset-wgpu`: the GPU backend of nerf-asset (wgpu, WGSL compute kernels).
//!
//! What it is for: [`Wgpu`] implements [`nerf_asset_core::Backend`] with one WGSL module
//! (`src/shaders/nerf.wgsl`) holding a kernel per stage (hash indices, encoding, spatial and
//! view-dependent MLPs, density-grid nodes, occupancy, distance) and the full renderer of SEMANTICS.md
//! sections 9-11. Each kernel transcribes core's scalar reference functions in the same
//! operation order, so results agree with the CPU backend within SEMANTICS.md section 14.
//! What it is not: it does no file I/O, makes no convention decisions of its own (those live
//! in core's [`Model`]) and never depends on the CPU backend.
//!
//! Design notes:
//! - The f16 table is uploaded as packed u32 words and decoded with `unpack2x16float` (no
//!   `shader-f16` requirement); the u8 grids are packed four per word.
//! - The device is created with the adapter's own limits (a 512^3 density grid is exactly the
//!   default 128 MiB binding limit); assets beyond them fail with [`BackendError::DeviceLimit`].
//! - Shapes come from the model: the shader's private arrays are sized by a width bucket
//!   ([`pipelines::WIDTH_BUCKETS`]), compiled once per backend instance and bucket.
//! - Large batches and images are split into launches that fit the buffer limits, and each
//!   launch uses a 2D workgroup grid (65535 per dimension).
//! - The renderer is a wavefront (`render.rs`): ray state lives in a storage buffer and each
//!   dispatch advances every live ray by a bounded amount of work, so no invocation hits a
//!   driver's per-invocation loop limit (Mesa llvmpipe: 65535 loop back-edges). The split
//!   never changes a ray's result.

pub mod context;
mod dispatch;
pub mod layout;
pub mod pipelines;
pub mod render;
pub mod web;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use glam::Vec3;
use nerf_asset_core::{
    Backend, BackendError, Camera, Control, Image, Model, RenderOptions, RenderStats, SkipBlocks,
};
use wgpu::util::DeviceExt;

use context::Gpu;
pub use context::{adapters, AdapterSummary, WgpuOptions};
use dispatch::launch;
use layout::{JobParams, ModelParams};
use pipelines::{Kernels, Layouts, Stage};
pub use render::{RenderTiming, WaveCosts};
/// The wgpu this backend is built on, for callers that hand it their own device or buffers.
pub use wgpu;

/// Items per launch for the stage probes (bounded further by the buffer limits).
const MAX_BATCH: usize = 1 << 20;

/// State shared by a backend and every model it prepared.
struct Shared {
    gpu: Gpu,
    layouts: Layouts,
    kernels: Mutex<HashMap<u32, Arc<Kernels>>>,
}

/// The wgpu backend: one device, its pipelines, and the models prepared on it. Cheap to clone.
#[derive(Clone)]
pub struct Wgpu {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for Wgpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Wgpu({})", self.name())
    }
}

/// A model uploaded to the device: buffers, the model bind group and its kernels.
pub struct WgpuModel {
    shared: Arc<Shared>,
    kernels: Arc<Kernels>,
    bind: wgpu::BindGroup,
    levels: usize,
    features: usize,
    spatial_out: usize,
    vdep_out: usize,
    n_feat: usize,
    width: u32,
    /// The renderer's work bounds for this model's shapes.
    costs: render::WaveCosts,
    /// Workgroups per dispatch dimension (the device limit unless lowered for a test).
    max_dim: u32,
    /// Keeps the model buffers alive as long as the bind group.
    _buffers: Vec<wgpu::Buffer>,
}

impl std::fmt::Debug for WgpuModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WgpuModel")
            .field("levels", &self.levels)
            .field("features", &self.features)
            .field("width_bucket", &self.width)
            .finish()
    }
}

impl Wgpu {
    /// The default adapter (high performance), or the one `NERF_ASSET_ADAPTER` names.
    pub fn new() -> Result<Wgpu, BackendError> {
        Wgpu::with_options(&WgpuOptions::default())
    }

    pub fn with_options(opts: &WgpuOptions) -> Result<Wgpu, BackendError> {
        Ok(Wgpu::on(Gpu::new(opts)?))
    }

    /// The backend on a device the caller opened (e.g. the one a window presents with), so
    /// that [`Wgpu::render_to_buffer`]'s frames can be drawn without leaving the GPU.
    pub fn with_device(
        info: &wgpu::AdapterInfo,
        device: wgpu::Device,
        queue: wgpu::Queue,
    ) -> Result<Wgpu, BackendError> {
        Ok(Wgpu::on(Gpu::from_device(info, device, queue)?))
    }

    fn on(gpu: Gpu) -> Wgpu {
        let layouts = Layouts::new(&gpu.device);
        Wgpu {
            shared: Arc::new(Shared {
                gpu,
                layouts,
                kernels: Mutex::new(HashMap::new()),
            }),
        }
    }

    /// The device this backend runs on (buffers for [`Wgpu::render_to_buffer`] are made on it).
    pub fn device(&self) -> &wgpu::Device {
        &self.shared.gpu.device
    }

    /// The queue this backend submits on (a read-back of a [`Wgpu::render_to_buffer`] frame).
    pub fn queue(&self) -> &wgpu::Queue {
        &self.shared.gpu.queue
    }

    /// The adapter this backend runs on.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.shared.gpu.adapter
    }

    /// The device limits in force (the adapter's own).
    pub fn limits(&self) -> &wgpu::Limits {
        &self.shared.gpu.limits
    }

    /// Fault injection for tests: the device is destroyed (`wgpu::Device::destroy`, wgpu's
    /// real device-loss path) just before GPU operation `n + 1` (see [`context`]), so later
    /// calls fail with [`BackendError::DeviceLost`]. Same as
    /// `NERF_ASSET_TEST_LOSE_DEVICE=after-N-ops`.
    pub fn lose_device_after_ops(&self, n: u64) {
        self.shared.gpu.lose_device_after_ops(n);
    }

    /// Whether GPU timestamp queries are available (see [`Wgpu::render_timed`]).
    pub fn has_timestamps(&self) -> bool {
        self.shared.gpu.timestamps
    }

    fn kernels(&self, width: u32) -> Result<Arc<Kernels>, BackendError> {
        let mut map = self
            .shared
            .kernels
            .lock()
            .map_err(|_| BackendError::Other("kernel cache poisoned".into()))?;
        if let Some(k) = map.get(&width) {
            return Ok(k.clone());
        }
        let k = Arc::new(Kernels::new(&self.shared.gpu, width)?);
        map.insert(width, k.clone());
        Ok(k)
    }

    fn check_binding(&self, what: &'static str, bytes: u64) -> Result<(), BackendError> {
        let l = &self.shared.gpu.limits;
        let max = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
        if bytes > max {
            return Err(BackendError::DeviceLimit {
                limit: what,
                requested: bytes,
                maximum: max,
            });
        }
        Ok(())
    }

    /// Renders and reports the wall and GPU (timestamp-query) time of the compute passes.
    pub fn render_timed(
        &self,
        m: &WgpuModel,
        camera: &Camera,
        options: &RenderOptions,
    ) -> Result<(Image, RenderTiming), BackendError> {
        render::render(m, camera, options, &Control::NONE)
    }

    /// Renders like [`Backend::render`] but leaves the pixels on the device: `target` (at
    /// least `width * height * 16` bytes, `STORAGE` or not, with `COPY_DST`) receives
    /// row-major RGBA f32, the values `render`'s image would hold. Nothing is read back but
    /// the few words per batch that say how many rays still march. Depth is not produced.
    pub fn render_to_buffer(
        &self,
        m: &WgpuModel,
        camera: &Camera,
        options: &RenderOptions,
        control: &Control,
        target: &wgpu::Buffer,
    ) -> Result<RenderStats, BackendError> {
        render::render_to_buffer(m, camera, options, control, target)
    }

    /// Raw spatial output like [`Backend::spatial`], plus the summed GPU time of the launches.
    pub fn spatial_timed(
        &self,
        m: &WgpuModel,
        pts: &[Vec3],
    ) -> Result<(Vec<f32>, Option<f64>), BackendError> {
        point_stage(m, Stage::Spatial, pts, m.spatial_out, 0)
            .map(|(w, ns)| (w.into_iter().map(f32::from_bits).collect(), ns))
    }
}

impl WgpuModel {
    /// Caps the workgroups per dispatch dimension below the device's limit (at least 1), so
    /// that a test crosses the 2-D dispatch split (dispatch::grid) with a few workgroups
    /// instead of 65535; results must not change.
    pub fn set_max_workgroups_per_dimension(&mut self, n: u32) {
        let limit = self.shared.gpu.limits.max_compute_workgroups_per_dimension;
        self.max_dim = n.clamp(1, limit);
    }
}

fn max_items(m: &WgpuModel, words_per_item: usize) -> usize {
    let limit = m.shared.gpu.limits.max_storage_buffer_binding_size as usize;
    (limit / 4 / words_per_item.max(1)).clamp(1, MAX_BATCH)
}

fn flat_points(pts: &[Vec3]) -> Vec<f32> {
    pts.iter().flat_map(|p| p.to_array()).collect()
}

/// Runs a per-point stage over `pts` in launches, `stride` output words per point.
fn point_stage(
    m: &WgpuModel,
    stage: Stage,
    pts: &[Vec3],
    stride: usize,
    level: u32,
) -> Result<(Vec<u32>, Option<f64>), BackendError> {
    let mut out = Vec::with_capacity(pts.len() * stride);
    let mut gpu_ns: Option<f64> = None;
    for chunk in pts.chunks(max_items(m, stride.max(3))) {
        let job = JobParams {
            count: chunk.len() as u32,
            level,
            ..Default::default()
        };
        let r = launch(m, stage, job, &flat_points(chunk), chunk.len() * stride)?;
        out.extend_from_slice(&r.output);
        if let Some(ns) = r.gpu_ns {
            *gpu_ns.get_or_insert(0.0) += ns;
        }
    }
    Ok((out, gpu_ns))
}

fn to_f32(words: Vec<u32>) -> Vec<f32> {
    words.into_iter().map(f32::from_bits).collect()
}

impl Backend for Wgpu {
    type Model = WgpuModel;

    fn name(&self) -> String {
        format!("wgpu: {}", self.adapter().describe())
    }

    fn prepare(&self, model: &Model) -> Result<WgpuModel, BackendError> {
        let width = layout::max_width(model);
        let bucket = pipelines::bucket_for(width).ok_or(BackendError::DeviceLimit {
            limit: "widest MLP layer, encoding or vdep input",
            requested: width as u64,
            maximum: *pipelines::WIDTH_BUCKETS.last().unwrap_or(&0) as u64,
        })?;
        let elements = (model.levels * model.table_size * model.features) as u64;
        if elements >= 1 << 31 {
            return Err(BackendError::DeviceLimit {
                limit: "hash table elements (u32 indexing)",
                requested: elements,
                maximum: (1 << 31) - 1,
            });
        }
        for g in [&model.density, &model.distance] {
            let n = g.shape.iter().map(|&s| s as u64).product::<u64>();
            if n > u32::MAX as u64 {
                return Err(BackendError::DeviceLimit {
                    limit: "grid nodes (u32 indexing)",
                    requested: n,
                    maximum: u32::MAX as u64,
                });
            }
        }
        let table = layout::pack_f16(&model.table);
        let (mut weights, meta) = layout::pack_network(model);
        if weights.is_empty() {
            weights.push(0.0);
        }
        let density = layout::pack_u8(&model.density.data);
        // The skip blocks' bits follow the distance grid's words in its buffer (a binding of
        // their own would exceed WebGPU's default of 8 storage buffers per stage).
        let mut distance = layout::pack_u8(&model.distance.data);
        let blocks = SkipBlocks::new(model);
        let blocks_offset = distance.len() as u32;
        distance.extend_from_slice(&blocks.words);
        self.check_binding(
            "max_storage_buffer_binding_size (hash table)",
            table.len() as u64 * 4,
        )?;
        self.check_binding(
            "max_storage_buffer_binding_size (MLP weights)",
            weights.len() as u64 * 4,
        )?;
        self.check_binding(
            "max_storage_buffer_binding_size (density grid)",
            density.len() as u64 * 4,
        )?;
        self.check_binding(
            "max_storage_buffer_binding_size (distance grid)",
            distance.len() as u64 * 4,
        )?;
        let kernels = self.kernels(bucket)?;
        let mut params = ModelParams::new(model);
        let d = blocks.dims.map(|v| v as u32);
        params.blocks = [d[0], d[1], d[2], blocks_offset];
        let gpu = &self.shared.gpu;
        let device = &gpu.device;
        let (bind, buffers) = gpu.scoped("uploading the model", || {
            let storage = |label: &str, bytes: &[u8]| {
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: bytes,
                    usage: wgpu::BufferUsages::STORAGE,
                })
            };
            let buffers = vec![
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("params"),
                    contents: bytemuck::bytes_of(&params),
                    usage: wgpu::BufferUsages::UNIFORM,
                }),
                storage("hash table", bytemuck::cast_slice(&table)),
                storage("weights", bytemuck::cast_slice(&weights)),
                storage("meta", bytemuck::cast_slice(&meta)),
                storage("density grid", bytemuck::cast_slice(&density)),
                storage("distance grid", bytemuck::cast_slice(&distance)),
            ];
            let entries: Vec<wgpu::BindGroupEntry> = buffers
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
            let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("nerf model"),
                layout: &self.shared.layouts.model,
                entries: &entries,
            });
            (bind, buffers)
        })?;
        gpu.wait("uploading the model")?;
        Ok(WgpuModel {
            shared: self.shared.clone(),
            kernels,
            bind,
            levels: model.levels,
            features: model.features,
            spatial_out: model.spatial_outputs(),
            vdep_out: model.vdep_outputs(),
            n_feat: model.n_spatial_features,
            width: bucket,
            costs: render::WaveCosts::new(model),
            max_dim: gpu.limits.max_compute_workgroups_per_dimension,
            _buffers: buffers,
        })
    }

    fn render_controlled(
        &self,
        m: &WgpuModel,
        camera: &Camera,
        options: &RenderOptions,
        control: &Control,
    ) -> Result<Image, BackendError> {
        render::render(m, camera, options, control).map(|(img, _)| img)
    }

    fn hash_indices(
        &self,
        m: &WgpuModel,
        pts: &[Vec3],
        level: usize,
    ) -> Result<Vec<[u32; 8]>, BackendError> {
        if level >= m.levels {
            return Err(BackendError::InvalidInput(format!(
                "level {level} out of range: the model has {} levels",
                m.levels
            )));
        }
        let (w, _) = point_stage(m, Stage::HashIndices, pts, 8, level as u32)?;
        Ok(w.chunks_exact(8)
            .map(|c| {
                let mut a = [0u32; 8];
                a.copy_from_slice(c);
                a
            })
            .collect())
    }

    fn encode(&self, m: &WgpuModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        point_stage(m, Stage::Encode, pts, m.levels * m.features, 0).map(|(w, _)| to_f32(w))
    }

    fn spatial(&self, m: &WgpuModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        self.spatial_timed(m, pts).map(|(v, _)| v)
    }

    fn view(&self, m: &WgpuModel, feats: &[f32], dirs: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let nf = m.n_feat;
        if feats.len() != dirs.len() * nf {
            return Err(BackendError::InvalidInput(format!(
                "view: {} feature values for {} directions, expected {} per direction",
                feats.len(),
                dirs.len(),
                nf
            )));
        }
        let mut out = Vec::with_capacity(dirs.len() * m.vdep_out);
        let per = max_items(m, m.vdep_out.max(nf + 3));
        for (ci, dchunk) in dirs.chunks(per).enumerate() {
            let start = ci * per;
            let mut input = feats[start * nf..(start + dchunk.len()) * nf].to_vec();
            let aux = input.len() as u32;
            input.extend(flat_points(dchunk));
            let job = JobParams {
                count: dchunk.len() as u32,
                aux,
                ..Default::default()
            };
            let r = launch(m, Stage::View, job, &input, dchunk.len() * m.vdep_out)?;
            out.extend(r.output.into_iter().map(f32::from_bits));
        }
        Ok(out)
    }

    fn density_nodes(&self, m: &WgpuModel, shape: [usize; 3]) -> Result<Vec<f32>, BackendError> {
        let total = shape.iter().map(|&s| s as u64).product::<u64>();
        if total > u32::MAX as u64 {
            return Err(BackendError::DeviceLimit {
                limit: "density grid nodes (u32 indexing)",
                requested: total,
                maximum: u32::MAX as u64,
            });
        }
        let total = total as usize;
        let mut out = Vec::with_capacity(total);
        let per = max_items(m, 1);
        let mut offset = 0usize;
        while offset < total {
            let count = per.min(total - offset);
            let job = JobParams {
                count: count as u32,
                offset: offset as u32,
                shape: [shape[0] as u32, shape[1] as u32, shape[2] as u32, 0],
                ..Default::default()
            };
            let r = launch(m, Stage::DensityNodes, job, &[], count)?;
            out.extend(r.output.into_iter().map(f32::from_bits));
            offset += count;
        }
        Ok(out)
    }

    fn occupancy(&self, m: &WgpuModel, pts: &[Vec3]) -> Result<Vec<bool>, BackendError> {
        point_stage(m, Stage::Occupancy, pts, 1, 0)
            .map(|(w, _)| w.into_iter().map(|x| x != 0).collect())
    }

    fn distance(&self, m: &WgpuModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        point_stage(m, Stage::Distance, pts, 1, 0).map(|(w, _)| to_f32(w))
    }
}

#[cfg(test)]
mod tests;
