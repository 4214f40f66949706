//! Frames that stay on the GPU: the wgpu engine renders into a facade
//! [`FrameBuffer`] on the window's own device ([`nerf_asset::Scene::frame_buffer`],
//! [`nerf_asset::Scene::render_to_buffer`]) and an egui paint callback draws that buffer
//! into the view, so a wgpu frame is never read back to be shown. Screenshots read it back
//! once ([`FrameBuffer::read_pixels`]).

use egui_wgpu::{CallbackResources, CallbackTrait, ScreenDescriptor};
use nerf_asset::FrameBuffer;
use wgpu::util::DeviceExt;

const SHADER: &str = r#"
struct Dims { size: vec2<u32>, pad: vec2<u32> };
@group(0) @binding(0) var<storage, read> pixels: array<vec4<f32>>;
@group(0) @binding(1) var<uniform> dims: Dims;

struct VOut { @builtin(position) pos: vec4<f32>, @location(0) uv: vec2<f32> };

// One triangle covering the viewport egui sets to the view's rect.
@vertex fn vs(@builtin(vertex_index) i: u32) -> VOut {
    var p = array<vec2<f32>, 3>(vec2(-1.0, -1.0), vec2(3.0, -1.0), vec2(-1.0, 3.0));
    var o: VOut;
    o.pos = vec4(p[i], 0.0, 1.0);
    o.uv = vec2((p[i].x + 1.0) * 0.5, (1.0 - p[i].y) * 0.5);
    return o;
}

// Nearest pixel of the frame, quantized as the uploaded texture is (round(255 v) of the
// clamped value, NaN as 0), written to the non-sRGB framebuffer egui paints on.
@fragment fn fs(v: VOut) -> @location(0) vec4<f32> {
    let w = dims.size.x;
    let h = dims.size.y;
    let x = min(u32(max(v.uv.x, 0.0) * f32(w)), w - 1u);
    let y = min(u32(max(v.uv.y, 0.0) * f32(h)), h - 1u);
    let raw = pixels[y * w + x].rgb;
    let c = select(clamp(raw, vec3(0.0), vec3(1.0)), vec3(0.0), raw != raw);
    return vec4(round(c * 255.0) / 255.0, 1.0);
}
"#;

/// The pipeline that draws a [`FrameBuffer`], kept in egui-wgpu's callback resources.
pub struct FramePipeline {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    bind: Option<wgpu::BindGroup>,
}

impl FramePipeline {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> FramePipeline {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("nerf-asset-view frame"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("nerf-asset-view frame"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(1, wgpu::BufferBindingType::Uniform),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("nerf-asset-view frame"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("nerf-asset-view frame"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            multiview_mask: None,
            cache: None,
        });
        FramePipeline {
            pipeline,
            layout,
            bind: None,
        }
    }
}

/// Draws one [`FrameBuffer`] into the rect it is painted at.
pub struct FrameCallback(pub FrameBuffer);

impl CallbackTrait for FrameCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        _queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(p) = resources.get_mut::<FramePipeline>() else {
            return Vec::new();
        };
        let dims = [self.0.width(), self.0.height(), 0, 0];
        let dims: Vec<u8> = dims.iter().flat_map(|v| v.to_le_bytes()).collect();
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("nerf-asset-view frame size"),
            contents: &dims,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        p.bind = Some(device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("nerf-asset-view frame"),
            layout: &p.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.0.buffer().as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: uniform.as_entire_binding(),
                },
            ],
        }));
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        let Some(p) = resources.get::<FramePipeline>() else {
            return;
        };
        let Some(bind) = &p.bind else { return };
        pass.set_pipeline(&p.pipeline);
        pass.set_bind_group(0, bind, &[]);
        pass.draw(0..3, 0..1);
    }
}
