//! The WGSL module and its compute pipelines, created once per width bucket per backend
//! instance and lazily per entry point (a model never triggers a recompile of a bucket that
//! already exists).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use nerf_asset_core::BackendError;

use crate::context::Gpu;

pub(crate) const SOURCE: &str = include_str!("shaders/nerf.wgsl");

/// The WGSL module for one width bucket: `MAXW` and the Rust-side constants substituted.
pub fn source(width: u32) -> String {
    SOURCE
        .replace("{{MAXW}}", &width.to_string())
        .replace("{{CONSTANTS}}", &crate::layout::wgsl_constants())
}

/// Private-array sizes the shader is compiled for; a model uses the smallest that fits.
pub const WIDTH_BUCKETS: [u32; 4] = [64, 128, 256, 512];

/// The entry points of nerf.wgsl.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    HashIndices,
    Encode,
    Spatial,
    View,
    DensityNodes,
    Occupancy,
    Distance,
    /// The wavefront renderer's kernels (the `wave` pipeline layout).
    RayInit,
    RayMarch,
    RayFinish,
    Resolve,
}

impl Stage {
    pub fn entry(self) -> &'static str {
        match self {
            Stage::HashIndices => "hash_indices",
            Stage::Encode => "encode",
            Stage::Spatial => "spatial",
            Stage::View => "view",
            Stage::DensityNodes => "density_nodes",
            Stage::Occupancy => "occupancy",
            Stage::Distance => "distance_probe",
            Stage::RayInit => "ray_init",
            Stage::RayMarch => "ray_march",
            Stage::RayFinish => "ray_finish",
            Stage::Resolve => "resolve",
        }
    }

    /// Whether the stage binds the renderer's job group (`Layouts::wave`).
    pub fn is_render(self) -> bool {
        matches!(
            self,
            Stage::RayInit | Stage::RayMarch | Stage::RayFinish | Stage::Resolve
        )
    }
}

/// Smallest bucket holding `width`, if any.
pub fn bucket_for(width: usize) -> Option<u32> {
    WIDTH_BUCKETS.iter().copied().find(|&b| width <= b as usize)
}

/// Bind group layouts: group 0 = model for every entry point; group 1 = the probe job
/// (uniform, input, output) or the render job (uniform, pixels, rays, counters). Together at
/// most 8 storage buffers per stage, the WebGPU default.
pub struct Layouts {
    pub model: wgpu::BindGroupLayout,
    pub job: wgpu::BindGroupLayout,
    pub pipeline: wgpu::PipelineLayout,
    pub wave: wgpu::BindGroupLayout,
    pub wave_pipeline: wgpu::PipelineLayout,
}

fn entry(binding: u32, ty: wgpu::BufferBindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl Layouts {
    pub fn new(device: &wgpu::Device) -> Layouts {
        let ro = wgpu::BufferBindingType::Storage { read_only: true };
        let rw = wgpu::BufferBindingType::Storage { read_only: false };
        let uni = wgpu::BufferBindingType::Uniform;
        let model = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("nerf model"),
            entries: &[
                entry(0, uni),
                entry(1, ro),
                entry(2, ro),
                entry(3, ro),
                entry(4, ro),
                entry(5, ro),
            ],
        });
        let job = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("nerf job"),
            entries: &[entry(0, uni), entry(1, ro), entry(2, rw)],
        });
        let pipeline = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("nerf"),
            bind_group_layouts: &[Some(&model), Some(&job)],
            immediate_size: 0,
        });
        let wave = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("nerf render job"),
            entries: &[entry(0, uni), entry(2, rw), entry(4, rw), entry(5, rw)],
        });
        let wave_pipeline = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("nerf render"),
            bind_group_layouts: &[Some(&model), Some(&wave)],
            immediate_size: 0,
        });
        Layouts {
            model,
            job,
            pipeline,
            wave,
            wave_pipeline,
        }
    }
}

/// One compiled module (one width bucket) and its pipelines.
pub struct Kernels {
    module: wgpu::ShaderModule,
    pipelines: Mutex<HashMap<Stage, Arc<wgpu::ComputePipeline>>>,
}

impl Kernels {
    pub fn new(gpu: &Gpu, width: u32) -> Result<Kernels, BackendError> {
        let src = source(width);
        let module = gpu.scoped("compiling nerf.wgsl", || {
            gpu.device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("nerf.wgsl"),
                    source: wgpu::ShaderSource::Wgsl(src.into()),
                })
        })?;
        Ok(Kernels {
            module,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    pub fn pipeline(
        &self,
        gpu: &Gpu,
        layouts: &Layouts,
        stage: Stage,
    ) -> Result<Arc<wgpu::ComputePipeline>, BackendError> {
        let mut map = self
            .pipelines
            .lock()
            .map_err(|_| BackendError::Other("pipeline cache poisoned".into()))?;
        if let Some(p) = map.get(&stage) {
            return Ok(p.clone());
        }
        let p = gpu.scoped(stage.entry(), || {
            gpu.device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(stage.entry()),
                    layout: Some(if stage.is_render() {
                        &layouts.wave_pipeline
                    } else {
                        &layouts.pipeline
                    }),
                    module: &self.module,
                    entry_point: Some(stage.entry()),
                    compilation_options: Default::default(),
                    cache: None,
                })
        })?;
        let p = Arc::new(p);
        map.insert(stage, p.clone());
        Ok(p)
    }
}
