//! The renderer's host side: validate options, tile the image into launches that fit the
//! limits, assemble pixels, depth and counters.

use std::time::{Duration, Instant};

use nerf_asset_core::{BackendError, Camera, CoreError, Image, RenderOptions, RenderStats};

use crate::dispatch::launch;
use crate::layout::JobParams;
use crate::pipelines::Stage;
use crate::WgpuModel;

/// Rays per launch: one 1920 x 1080 frame at 1 spp fits in one.
const MAX_RAYS_PER_LAUNCH: usize = 1 << 21;

/// Where the time of a render went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RenderTiming {
    /// Wall time including upload, dispatch and readback.
    pub wall: Duration,
    /// Sum over launches of the compute-pass time from timestamp queries (None if unsupported).
    pub gpu: Option<Duration>,
    /// Number of launches (image tiles).
    pub launches: usize,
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

pub fn render(
    m: &WgpuModel,
    camera: &Camera,
    o: &RenderOptions,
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
    let flags = o.distance_skip as u32 | (o.occupancy_skip as u32) << 1;
    let spp = (n * n) as usize;
    let limit_words = m.shared.gpu.limits.max_storage_buffer_binding_size as usize / 4;
    let per = (MAX_RAYS_PER_LAUNCH / spp).clamp(1, (limit_words / 5).max(1));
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
        let count = per.min(pixels - offset);
        let job = JobParams {
            count: count as u32,
            offset: offset as u32,
            flags,
            width: camera.width,
            height: camera.height,
            spp_side: n,
            eye: v4(camera.eye, camera.tan_half_fov),
            forward: v4(camera.forward, 0.0),
            right: v4(camera.right, 0.0),
            up: v4(camera.up, 0.0),
            background: [o.background[0], o.background[1], o.background[2], 0.0],
            tone: [tone[0], tone[1], tone[2], 1.0],
            ..Default::default()
        };
        let r = launch(m, Stage::Render, job, &[], count * 5, true)?;
        rgba.extend(r.output[..count * 4].iter().map(|&b| f32::from_bits(b)));
        if o.depth {
            depth.extend(r.output[count * 4..].iter().map(|&b| f32::from_bits(b)));
        }
        for g in r.stats.chunks_exact(5) {
            stats.steps += g[0] as u64;
            stats.samples_evaluated += g[1] as u64;
            stats.skipped_occupancy += g[2] as u64;
            stats.skipped_distance += g[3] as u64;
        }
        if let Some(ns) = r.gpu_ns {
            *timing.gpu.get_or_insert(Duration::ZERO) += Duration::from_nanos(ns as u64);
        }
        timing.launches += 1;
        offset += count;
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
