//! The renderer's host side: validate options, tile the image into launches that fit the
//! limits, and drive the wavefront of nerf.wgsl (`ray_init`, `ray_march` rounds until no
//! ray is live, `ray_finish`, `resolve`); assemble pixels, depth and counters.
//!
//! Each `ray_march` round gives every live ray a fixed amount of work: `slots` samples, each
//! after at most [`STEPS_PER_SLOT`] march steps. The slot count comes from a per-round budget
//! of loop back-edges, counted from the model's shapes ([`WaveCosts`]), so that no invocation
//! ever reaches Mesa llvmpipe's loop limiter (65535 back-edges per invocation, all loops
//! together: past it every loop silently runs once). How the work is split never changes a
//! ray's result: its samples are taken in order with the same f32 operations.
//!
//! The host reads the live-ray counter only after batches of rounds (1, 2, 4, ... 32), so a
//! frame costs a handful of synchronisations.

use std::time::{Duration, Instant};

use nerf_asset_core::{
    BackendError, Camera, Control, CoreError, Image, Model, RenderOptions, RenderStats,
};

use crate::dispatch::{grid, pass_ns, read_back, storage};
use crate::layout::JobParams;
use crate::pipelines::Stage;
use crate::WgpuModel;

/// Rays per tile: one 1920 x 1080 frame at 1 spp fits in one (when the binding limit allows).
pub(crate) const MAX_RAYS_PER_TILE: usize = 1 << 21;

/// March steps (skips included) a ray may take looking for its next sample within one slot.
pub const STEPS_PER_SLOT: u32 = 64;

/// Loop back-edges per invocation per round on CPU adapters (llvmpipe's limit is 65535).
pub const CPU_ROUND_BUDGET: u32 = 32_768;

/// On real GPUs: bounds the length of one dispatch (watchdogs) while keeping rounds few.
pub const GPU_ROUND_BUDGET: u32 = 1 << 18;

/// Most rounds between two reads of the live-ray counter.
pub(crate) const MAX_BATCH: u32 = 32;

/// Words of ray state before the deferred feature sums (`R_FS` in nerf.wgsl).
pub(crate) const STATE_WORDS: usize = 18;

/// Where the time of a render went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RenderTiming {
    /// Wall time including upload, dispatch and readback.
    pub wall: Duration,
    /// Sum over submissions of the compute-pass time from timestamp queries (None if
    /// unsupported).
    pub gpu: Option<Duration>,
    /// Number of launches (image tiles).
    pub launches: usize,
    /// `ray_march` dispatches over all tiles.
    pub rounds: usize,
    /// Submissions the host waited for (live-counter reads and the final readback).
    pub syncs: usize,
}

/// Upper bounds, in loop back-edges, of the march kernel's work, from the model's shapes.
/// Loops with a constant trip count (the 8 corners) are counted too, although compilers
/// usually unroll them: over-counting only costs rounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaveCosts {
    /// One evaluated sample: encoding, spatial MLP, feature activation, vdep or Fs update.
    pub sample: u32,
    /// One march step (a skip): the loop itself and the two 8-corner grid lookups.
    pub step: u32,
    /// Once per round: the direction encoding.
    pub fixed: u32,
    /// Most march iterations one ray can take: `2 ceil(diagonal / dt) + 16` (a step advances
    /// t by at least about dt / 2 in f32, or ends the ray).
    pub max_iters: u32,
    /// `split_diffuse_vdep` with `color_mode` deferred: Fs per ray and the `ray_finish` pass.
    pub deferred: bool,
    /// `n_spatial_features` (words of Fs per ray in deferred).
    pub n_feat: u32,
}

fn mlp_cost(layers: &[nerf_asset_core::model::DenseLayer]) -> u64 {
    1 + layers
        .iter()
        .map(|l| 1 + (l.n_out * (1 + l.n_in) + l.n_out) as u64)
        .sum::<u64>()
}

impl WaveCosts {
    pub fn new(m: &Model) -> WaveCosts {
        let (l, f) = (m.levels as u64, m.features as u64);
        let encode = 1 + l * (1 + f + 8 * (1 + f));
        let nf = m.n_spatial_features as u64;
        let freqs = m.viewdir_pos_freq as u64;
        let deferred = m.split_diffuse_vdep
            && m.conventions.color_mode == nerf_asset_core::ColorMode::Deferred;
        let colour = if deferred {
            nf
        } else {
            6 * freqs + mlp_cost(&m.vdep)
        };
        let sample = encode + mlp_cost(&m.spatial) + nf + colour + 16;
        let diag = (m.bbox_max - m.bbox_min).length() as f64;
        let steps = (diag / m.dt as f64).ceil();
        let max_iters = if steps.is_finite() {
            2.0 * steps + 16.0
        } else {
            u32::MAX as f64
        };
        WaveCosts {
            sample: sample.min(u32::MAX as u64) as u32,
            step: 17,
            fixed: (freqs + 16) as u32,
            max_iters: max_iters.min(u32::MAX as f64) as u32,
            deferred,
            n_feat: nf as u32,
        }
    }

    /// Sample slots per round within `budget` back-edges (at least 1).
    pub fn slots(&self, budget: u32) -> u32 {
        let per_slot = STEPS_PER_SLOT as u64 * self.step as u64 + self.sample as u64 + 2;
        let free = (budget as u64).saturating_sub(self.fixed as u64);
        (free / per_slot).clamp(1, 4096) as u32
    }

    /// Rounds after which every ray must be done, with `slots` per round: each slot of a live
    /// ray takes at least one march iteration.
    pub fn max_rounds(&self, slots: u32) -> u32 {
        self.max_iters.div_ceil(slots.max(1)).saturating_add(2)
    }

    /// Words of state per ray.
    pub fn ray_words(&self) -> usize {
        STATE_WORDS
            + if self.deferred {
                self.n_feat as usize
            } else {
                0
            }
    }
}

/// The per-round budget for this backend's adapter: `NERF_ASSET_WGPU_ROUND_BUDGET` when set
/// (tuning), else [`CPU_ROUND_BUDGET`] on CPU adapters (llvmpipe, SwiftShader, WARP) and
/// [`GPU_ROUND_BUDGET`] elsewhere.
pub fn round_budget(m: &WgpuModel) -> u32 {
    if let Some(b) = std::env::var("NERF_ASSET_WGPU_ROUND_BUDGET")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
    {
        return b;
    }
    if m.shared.gpu.adapter.device_type == "Cpu" {
        CPU_ROUND_BUDGET
    } else {
        GPU_ROUND_BUDGET
    }
}

/// Per-channel tone scale `2^(x / g) k^(1 / g)` (SEMANTICS.md section 11).
fn tone_scale(o: &RenderOptions) -> Result<[f32; 3], BackendError> {
    if o.gamma.is_nan() || o.gamma <= 0.0 || !o.gamma.is_finite() {
        return Err(CoreError::Option {
            option: "gamma",
            message: format!("{} must be a finite number > 0", o.gamma),
        }
        .into());
    }
    Ok(nerf_asset_core::Tone::new(o.exposure, o.gamma, o.color_temperature).scale)
}

fn v4(v: glam::Vec3, w: f32) -> [f32; 4] {
    [v.x, v.y, v.z, w]
}

/// Renders one frame. Progress counts pixels, reported after each tile (launch); `control`
/// is polled before each tile and at every host sync of the march (at most `MAX_BATCH` = 32
/// dispatches apart), so a cancel stops within one batch of dispatches.
pub fn render(
    m: &WgpuModel,
    camera: &Camera,
    o: &RenderOptions,
    control: &Control,
) -> Result<(Image, RenderTiming), BackendError> {
    render_with(m, camera, o, control, round_budget(m), MAX_RAYS_PER_TILE)
}

/// [`render`] into a device buffer (see [`crate::Wgpu::render_to_buffer`]).
pub fn render_to_buffer(
    m: &WgpuModel,
    camera: &Camera,
    o: &RenderOptions,
    control: &Control,
    target: &wgpu::Buffer,
) -> Result<RenderStats, BackendError> {
    let pixels = camera.width as u64 * camera.height as u64;
    if target.size() < pixels * 16 || !target.usage().contains(wgpu::BufferUsages::COPY_DST) {
        return Err(BackendError::InvalidInput(format!(
            "render_to_buffer: the target holds {} bytes with usage {:?}; a {} x {} frame needs {} bytes and COPY_DST",
            target.size(),
            target.usage(),
            camera.width,
            camera.height,
            pixels * 16
        )));
    }
    let o = RenderOptions {
        depth: false,
        ..o.clone()
    };
    let (image, _) = render_into(
        m,
        camera,
        &o,
        control,
        round_budget(m),
        MAX_RAYS_PER_TILE,
        Some(target),
    )?;
    Ok(image.stats)
}

/// [`render`] with an explicit per-round budget and tile size (tests use tiny ones to force
/// many rounds and tiles).
pub fn render_with(
    m: &WgpuModel,
    camera: &Camera,
    o: &RenderOptions,
    control: &Control,
    budget: u32,
    max_rays_per_tile: usize,
) -> Result<(Image, RenderTiming), BackendError> {
    render_into(m, camera, o, control, budget, max_rays_per_tile, None)
}

/// The tile loop: pixels read back into the image, or with `target` copied on the device
/// into it (the image's `rgba` then stays empty).
pub(crate) fn render_into(
    m: &WgpuModel,
    camera: &Camera,
    o: &RenderOptions,
    control: &Control,
    budget: u32,
    max_rays_per_tile: usize,
    target: Option<&wgpu::Buffer>,
) -> Result<(Image, RenderTiming), BackendError> {
    let start = Instant::now();
    let n = o.spp_side().ok_or_else(|| CoreError::Option {
        option: "spp",
        message: format!("{} is not a positive perfect square", o.spp),
    })?;
    let (w, h) = (camera.width as usize, camera.height as usize);
    if w == 0 || h == 0 {
        return Err(BackendError::InvalidInput(format!(
            "image size {w} x {h} has no pixels"
        )));
    }
    let pixels = w as u64 * h as u64;
    if pixels > u32::MAX as u64 {
        return Err(BackendError::DeviceLimit {
            limit: "pixels per image (u32 indexing)",
            requested: pixels,
            maximum: u32::MAX as u64,
        });
    }
    let tone = tone_scale(o)?;
    use crate::layout::codes::{FLAG_BLOCK_SKIP, FLAG_DISTANCE_SKIP, FLAG_OCCUPANCY_SKIP};
    let flags = if o.distance_skip {
        FLAG_DISTANCE_SKIP
    } else {
        0
    } | if o.occupancy_skip {
        FLAG_OCCUPANCY_SKIP
    } else {
        0
    } | if o.block_skip { FLAG_BLOCK_SKIP } else { 0 };
    let spp = (n * n) as usize;
    let costs = m.costs;
    let slots = costs.slots(budget);
    let max_rounds = costs.max_rounds(slots);
    let words = costs.ray_words();
    let limits = &m.shared.gpu.limits;
    let limit_bytes = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size) as usize;
    let per = (max_rays_per_tile / spp)
        .min(limit_bytes / (4 * words * spp))
        .min(limit_bytes / 20)
        .min(u32::MAX as usize / spp)
        .max(1);
    if words * spp * 4 > limit_bytes {
        return Err(BackendError::DeviceLimit {
            limit: "max_storage_buffer_binding_size (ray state of one pixel)",
            requested: (words * spp * 4) as u64,
            maximum: limit_bytes as u64,
        });
    }
    let pixels = pixels as usize;
    let mut rgba = Vec::with_capacity(pixels * 4);
    let mut depth = Vec::with_capacity(if o.depth { pixels } else { 0 });
    let mut stats = RenderStats {
        rays: pixels as u64 * spp as u64,
        ..Default::default()
    };
    let mut timing = RenderTiming::default();
    let mut offset = 0usize;
    while offset < pixels {
        control.check()?;
        let count = per.min(pixels - offset);
        let job = JobParams {
            count: count as u32,
            offset: offset as u32,
            flags,
            width: camera.width,
            height: camera.height,
            spp_side: n,
            aux: words as u32,
            shape: [slots, STEPS_PER_SLOT, max_rounds, 0],
            eye: v4(camera.eye, camera.tan_half_fov),
            forward: v4(camera.forward, 0.0),
            right: v4(camera.right, 0.0),
            up: v4(camera.up, 0.0),
            background: [o.background[0], o.background[1], o.background[2], 0.0],
            tone: [tone[0], tone[1], tone[2], 1.0],
            ..Default::default()
        };
        let sink = target.map(|t| (t, offset as u64 * 16));
        let tile = run_tile(
            m,
            &job,
            count,
            count * spp,
            &costs,
            control,
            &mut timing,
            sink,
        )?;
        if target.is_none() {
            rgba.extend(tile.output[..count * 4].iter().map(|&b| f32::from_bits(b)));
            if o.depth {
                depth.extend(tile.output[count * 4..].iter().map(|&b| f32::from_bits(b)));
            }
        }
        for g in tile.stats.chunks_exact(5) {
            stats.steps += g[0] as u64;
            stats.samples_evaluated += g[1] as u64;
            stats.skipped_occupancy += g[2] as u64;
            stats.skipped_distance += g[3] as u64;
        }
        timing.launches += 1;
        offset += count;
        control.report(offset, pixels);
    }
    timing.wall = start.elapsed();
    Ok((
        Image {
            width: camera.width,
            height: camera.height,
            rgba,
            depth: o.depth.then_some(depth),
            stats,
        },
        timing,
    ))
}

struct Tile {
    output: Vec<u32>,
    stats: Vec<u32>,
}

/// The device objects of one tile.
struct TileBuffers {
    bind: wgpu::BindGroup,
    output: wgpu::Buffer,
    output_read: wgpu::Buffer,
    counters: wgpu::Buffer,
    stats_read: wgpu::Buffer,
    /// Timestamps (16 bytes, when supported) then the live-ray count.
    sync_read: wgpu::Buffer,
    queries: Option<(wgpu::QuerySet, wgpu::Buffer)>,
    _job: wgpu::Buffer,
    _rays: wgpu::Buffer,
}

/// Renders one tile of `count` pixels (`rays` rays) through the wavefront. With `sink`
/// (a buffer and a byte offset) the tile's RGBA is copied there on the device and not read
/// back.
#[allow(clippy::too_many_arguments)]
fn run_tile(
    m: &WgpuModel,
    job: &JobParams,
    count: usize,
    rays: usize,
    costs: &WaveCosts,
    control: &Control,
    timing: &mut RenderTiming,
    sink: Option<(&wgpu::Buffer, u64)>,
) -> Result<Tile, BackendError> {
    let gpu = &m.shared.gpu;
    let max_dim = m.max_dim;
    let ray_grid = grid(rays as u32, max_dim);
    let pix_grid = grid(count as u32, max_dim);
    let max_rounds = job.shape[2];
    let stats_words = 5 * (pix_grid.0 * pix_grid.1) as usize;
    let counter_words = max_rounds as usize + stats_words;
    let limit = gpu.limits.max_storage_buffer_binding_size;
    for words in [rays * job.aux as usize, count * 5, counter_words] {
        if words as u64 * 4 > limit {
            return Err(BackendError::DeviceLimit {
                limit: "max_storage_buffer_binding_size",
                requested: words as u64 * 4,
                maximum: limit,
            });
        }
    }
    let kernels = &m.kernels;
    let layouts = &m.shared.layouts;
    let init = kernels.pipeline(gpu, layouts, Stage::RayInit)?;
    let march = kernels.pipeline(gpu, layouts, Stage::RayMarch)?;
    let finish = kernels.pipeline(gpu, layouts, Stage::RayFinish)?;
    let resolve = kernels.pipeline(gpu, layouts, Stage::Resolve)?;
    let b = gpu.scoped("render: allocating the tile", || {
        tile_buffers(m, job, rays, count, counter_words, stats_words)
    })?;

    let compute = |label: &str, f: &dyn Fn(&mut wgpu::ComputePass)| {
        let mut enc = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        {
            let tw = b
                .queries
                .as_ref()
                .map(|(set, _)| wgpu::ComputePassTimestampWrites {
                    query_set: set,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: tw,
            });
            pass.set_bind_group(0, &m.bind, &[]);
            pass.set_bind_group(1, &b.bind, &[]);
            f(&mut pass);
        }
        if let Some((set, resolve)) = &b.queries {
            enc.resolve_query_set(set, 0..2, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, &b.sync_read, 0, Some(16));
        }
        enc
    };
    let add_gpu_time = |timing: &mut RenderTiming, words: &[u32]| {
        if b.queries.is_some() {
            if let Some(ns) = pass_ns(gpu, words) {
                *timing.gpu.get_or_insert(Duration::ZERO) += Duration::from_nanos(ns as u64);
            }
        }
    };

    // March in batches of rounds, reading the live count after each batch.
    let mut round = 0u32;
    let mut batch = 1u32;
    loop {
        let n = batch.min(max_rounds - round);
        let first = round == 0;
        gpu.scoped("render: ray_march", || {
            let mut enc = compute("ray_march", &|pass| {
                if first {
                    pass.set_pipeline(&init);
                    pass.dispatch_workgroups(ray_grid.0, ray_grid.1, 1);
                }
                pass.set_pipeline(&march);
                for _ in 0..n {
                    pass.dispatch_workgroups(ray_grid.0, ray_grid.1, 1);
                }
            });
            let last = (round + n - 1) as u64 * 4;
            enc.copy_buffer_to_buffer(&b.counters, last, &b.sync_read, 16, Some(4));
            gpu.queue.submit([enc.finish()]);
        })?;
        round += n;
        timing.rounds += n as usize;
        timing.syncs += 1;
        let w = read_back(gpu, &b.sync_read, "render: live-ray count")?;
        add_gpu_time(timing, &w);
        if w[4] == 0 {
            break;
        }
        control.check()?;
        if round >= max_rounds {
            return Err(BackendError::Other(format!(
                "render: {} rays still marching after {max_rounds} rounds (the bound for this \
                 model); this is a bug",
                w[4]
            )));
        }
        batch = (batch * 2).min(MAX_BATCH);
    }

    gpu.scoped("render: resolve", || {
        let mut enc = compute("resolve", &|pass| {
            if costs.deferred {
                pass.set_pipeline(&finish);
                pass.dispatch_workgroups(ray_grid.0, ray_grid.1, 1);
            }
            pass.set_pipeline(&resolve);
            pass.dispatch_workgroups(pix_grid.0, pix_grid.1, 1);
        });
        match sink {
            Some((target, at)) => {
                enc.copy_buffer_to_buffer(&b.output, 0, target, at, Some(count as u64 * 16))
            }
            None => enc.copy_buffer_to_buffer(&b.output, 0, &b.output_read, 0, None),
        }
        enc.copy_buffer_to_buffer(
            &b.counters,
            max_rounds as u64 * 4,
            &b.stats_read,
            0,
            Some(stats_words as u64 * 4),
        );
        gpu.queue.submit([enc.finish()]);
    })?;
    timing.syncs += 1;
    let output = match sink {
        Some(_) => Vec::new(),
        None => {
            let mut output = read_back(gpu, &b.output_read, "render: pixels")?;
            output.truncate(count * 5);
            output
        }
    };
    let stats = read_back(gpu, &b.stats_read, "render: counters")?;
    if b.queries.is_some() {
        let w = read_back(gpu, &b.sync_read, "render: timestamps")?;
        add_gpu_time(timing, &w);
    }
    Ok(Tile { output, stats })
}

fn tile_buffers(
    m: &WgpuModel,
    job: &JobParams,
    rays: usize,
    count: usize,
    counter_words: usize,
    stats_words: usize,
) -> TileBuffers {
    use wgpu::util::DeviceExt;
    use wgpu::BufferUsages as U;
    let gpu = &m.shared.gpu;
    let device = &gpu.device;
    let job_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("render job"),
        contents: bytemuck::bytes_of(job),
        usage: U::UNIFORM,
    });
    let read = U::MAP_READ | U::COPY_DST;
    // wgpu zero-initialises buffers: the live counters start at 0.
    let rays_buf = storage(device, "ray state", rays * job.aux as usize, U::STORAGE);
    let output = storage(device, "pixels", count * 5, U::STORAGE | U::COPY_SRC);
    let output_read = storage(device, "pixels readback", count * 5, read);
    let counters = storage(device, "counters", counter_words, U::STORAGE | U::COPY_SRC);
    let stats_read = storage(device, "stats readback", stats_words, read);
    let sync_read = storage(device, "sync readback", 8, read);
    let queries = gpu.timestamps.then(|| {
        let set = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("render pass time"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let resolve = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("render timestamps"),
            size: 16,
            usage: U::QUERY_RESOLVE | U::COPY_SRC,
            mapped_at_creation: false,
        });
        (set, resolve)
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("render job"),
        layout: &m.shared.layouts.wave,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: job_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: output.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 4,
                resource: rays_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 5,
                resource: counters.as_entire_binding(),
            },
        ],
    });
    TileBuffers {
        bind,
        output,
        output_read,
        counters,
        stats_read,
        sync_read,
        queries,
        _job: job_buf,
        _rays: rays_buf,
    }
}
