//! One kernel launch: upload the job, dispatch in 2D (the 65535-workgroups-per-dimension
//! limit), copy results back, optionally with GPU timestamps around the compute pass.

use wgpu::util::DeviceExt;

use nerf_asset_core::BackendError;

use crate::layout::JobParams;
use crate::pipelines::Stage;
use crate::WgpuModel;

/// Threads per workgroup (must match `WG` in nerf.wgsl).
pub const WORKGROUP: u32 = 64;

/// What came back from one launch.
pub struct Launch {
    pub output: Vec<u32>,
    /// Compute-pass time from timestamp queries, when the adapter supports them.
    pub gpu_ns: Option<f64>,
}

/// Workgroup grid `(x, y)` covering `count` items.
pub fn grid(count: u32, max_dim: u32) -> (u32, u32) {
    let groups = count.div_ceil(WORKGROUP).max(1);
    let x = groups.min(max_dim.max(1));
    (x, groups.div_ceil(x))
}

pub fn storage(
    device: &wgpu::Device,
    label: &str,
    words: usize,
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (words.max(1) * 4) as u64,
        usage,
        mapped_at_creation: false,
    })
}

pub fn read_back(
    gpu: &crate::context::Gpu,
    buf: &wgpu::Buffer,
    what: &str,
) -> Result<Vec<u32>, BackendError> {
    let slice = buf.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    gpu.wait(what)?;
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => {
            return Err(BackendError::Other(format!(
                "{what}: mapping the readback buffer failed: {e}"
            )))
        }
        Err(_) => {
            return Err(BackendError::DeviceLost(format!(
                "{what}: readback never completed"
            )))
        }
    }
    let out = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| BackendError::Other(format!("{what}: {e}")))?;
        let bytes: &[u8] = &view;
        bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    buf.unmap();
    Ok(out)
}

/// Runs the probe `stage` over `job.count` items with `input` words; returns `out_words`
/// output words.
pub fn launch(
    m: &WgpuModel,
    stage: Stage,
    job: JobParams,
    input: &[f32],
    out_words: usize,
) -> Result<Launch, BackendError> {
    let shared = &m.shared;
    let gpu = &shared.gpu;
    let device = &gpu.device;
    let pipeline = m.kernels.pipeline(gpu, &shared.layouts, stage)?;
    let (gx, gy) = grid(job.count, m.max_dim);
    let what = stage.entry();
    let limit = gpu.limits.max_storage_buffer_binding_size;
    for words in [out_words, input.len()] {
        if (words as u64) * 4 > limit {
            return Err(BackendError::DeviceLimit {
                limit: "max_storage_buffer_binding_size",
                requested: words as u64 * 4,
                maximum: limit,
            });
        }
    }
    let timestamps = gpu.timestamps;
    let res = gpu.scoped(what, || {
        let job_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("job"),
            contents: bytemuck::bytes_of(&job),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let in_words: Vec<f32> = if input.is_empty() {
            vec![0.0]
        } else {
            input.to_vec()
        };
        let in_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("input"),
            contents: bytemuck::cast_slice(&in_words),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let src = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        let dst = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
        let out_buf = storage(device, "output", out_words, src);
        let out_read = storage(device, "output readback", out_words, dst);
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("job"),
            layout: &shared.layouts.job,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: job_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: in_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: out_buf.as_entire_binding(),
                },
            ],
        });
        let queries = timestamps.then(|| {
            let set = device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("pass time"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            });
            let resolve = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps"),
                size: 16,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let read = storage(device, "timestamps readback", 4, dst);
            (set, resolve, read)
        });
        let mut enc =
            device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(what) });
        {
            let tw = queries
                .as_ref()
                .map(|(set, _, _)| wgpu::ComputePassTimestampWrites {
                    query_set: set,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(what),
                timestamp_writes: tw,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &m.bind, &[]);
            pass.set_bind_group(1, &bind, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        enc.copy_buffer_to_buffer(&out_buf, 0, &out_read, 0, None);
        if let Some((set, resolve, read)) = &queries {
            enc.resolve_query_set(set, 0..2, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, read, 0, None);
        }
        gpu.queue.submit([enc.finish()]);
        (out_read, queries.map(|(_, _, r)| r))
    })?;
    let (out_read, ts_read) = res;
    let mut output = read_back(gpu, &out_read, what)?;
    output.truncate(out_words);
    let gpu_ns = match ts_read {
        Some(r) => pass_ns(gpu, &read_back(gpu, &r, what)?),
        None => None,
    };
    Ok(Launch { output, gpu_ns })
}

/// Nanoseconds between the two u64 timestamps at the start of `w` (None if not increasing).
pub fn pass_ns(gpu: &crate::context::Gpu, w: &[u32]) -> Option<f64> {
    let t0 = w[0] as u64 | (w[1] as u64) << 32;
    let t1 = w[2] as u64 | (w[3] as u64) << 32;
    let period = gpu.queue.get_timestamp_period() as f64;
    (t1 > t0).then(|| (t1 - t0) as f64 * period)
}
