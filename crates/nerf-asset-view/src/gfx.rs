//! The window's surface: a wgpu device presenting to the winit window, and egui painted on
//! it. The same device runs the wgpu backend ([`Gfx::backend`]), so its frames are drawn
//! from where they were rendered ([`crate::device_frame`]); the CPU backend's image is an
//! uploaded egui texture. The view, the panel and the overlays are one egui frame.

use std::sync::Arc;

use winit::window::Window;

use crate::ViewError;

pub struct Gfx {
    pub window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    info: wgpu::AdapterInfo,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    config: wgpu::SurfaceConfiguration,
    renderer: egui_wgpu::Renderer,
    pub egui: egui::Context,
    pub state: egui_winit::State,
}

impl Gfx {
    pub fn new(window: Arc<Window>) -> Result<Gfx, ViewError> {
        let err = |what: &str, e: &dyn std::fmt::Display| ViewError::Window(format!("{what}: {e}"));
        // WGPU_BACKEND and friends choose the API (under Xvfb: vulkan on lavapipe).
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| err("creating the window surface", &e))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: Some(&surface),
            apply_limit_buckets: false,
        }))
        .map_err(|e| err("no GPU adapter can present to this window", &e))?;
        // The adapter's own limits, as the wgpu backend asks for: a 512^3 density grid is one
        // 128 MiB binding. Timestamps when offered (the backend reports GPU time with them).
        let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("nerf-asset-view"),
            required_features: features,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| err("request_device for the window", &e))?;
        let size = window.inner_size();
        let mut config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or_else(|| ViewError::Window("the adapter cannot present to this window".into()))?;
        let caps = surface.get_capabilities(&adapter);
        // egui blends in gamma space and wants a non-sRGB framebuffer.
        config.format = egui_wgpu::preferred_framebuffer_format(&caps.formats)
            .map_err(|e| err("no framebuffer format egui can paint on", &e))?;
        config.present_mode = wgpu::PresentMode::AutoVsync;
        // Window captures (`capture_window`) copy the presented frame out, where allowed.
        if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
            config.usage |= wgpu::TextureUsages::COPY_SRC;
        }
        surface.configure(&device, &config);
        let mut renderer = egui_wgpu::Renderer::new(&device, config.format, Default::default());
        renderer
            .callback_resources
            .insert(crate::device_frame::FramePipeline::new(
                &device,
                config.format,
            ));
        let egui = egui::Context::default();
        let state = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            &*window,
            Some(window.scale_factor() as f32),
            None,
            Some(device.limits().max_texture_dimension_2d as usize),
        );
        Ok(Gfx {
            window,
            surface,
            info: adapter.get_info(),
            device,
            queue,
            config,
            renderer,
            egui,
            state,
        })
    }

    /// The wgpu engine on this window's device, so its frames never leave the GPU.
    pub fn backend(&self) -> Result<nerf_asset::Engine, String> {
        nerf_asset::Engine::wgpu_on_device(
            &self.info,
            self.device.clone(),
            self.queue.clone(),
            false,
        )
        .map_err(|e| e.to_string())
    }

    /// The view's size in physical pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.config.width, self.config.height)
    }

    pub fn resize(&mut self, width: u32, height: u32) {
        if width == 0 || height == 0 {
            return;
        }
        self.config.width = width;
        self.config.height = height;
        self.surface.configure(&self.device, &self.config);
    }

    /// Paints one egui frame; returns whether it reached the screen. With `capture`, the
    /// presented pixels are also read back and returned (RGB, 8 bits, row-major).
    pub fn paint(
        &mut self,
        mut output: egui::FullOutput,
        capture: bool,
    ) -> (bool, Option<Result<Vec<u8>, String>>) {
        self.state
            .handle_platform_output(&self.window, std::mem::take(&mut output.platform_output));
        let mut delta = std::mem::take(&mut output.textures_delta);
        for (id, deltas) in &delta.set {
            for d in deltas {
                self.renderer
                    .update_texture(&self.device, &self.queue, *id, d);
            }
        }
        let jobs = self
            .egui
            .tessellate(std::mem::take(&mut output.shapes), output.pixels_per_point);
        let shown = self.present(&jobs, output.pixels_per_point, capture);
        for id in &delta.free {
            self.renderer.free_texture(id);
        }
        // Every delta has been applied above (egui checks that on drop).
        delta.clear();
        shown
    }

    fn present(
        &mut self,
        jobs: &[egui::ClippedPrimitive],
        ppp: f32,
        capture: bool,
    ) -> (bool, Option<Result<Vec<u8>, String>>) {
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.device, &self.config);
                return (false, None);
            }
            _ => return (false, None),
        };
        let view = frame
            .texture
            .create_view(&wgpu::TextureViewDescriptor::default());
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [self.config.width, self.config.height],
            pixels_per_point: ppp,
        };
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        let extra =
            self.renderer
                .update_buffers(&self.device, &self.queue, &mut encoder, jobs, &screen);
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("nerf-asset-view"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            self.renderer
                .render(&mut pass.forget_lifetime(), jobs, &screen);
        }
        let readback = capture.then(|| self.copy_out(&mut encoder, &frame.texture));
        self.queue
            .submit(extra.into_iter().chain([encoder.finish()]));
        self.queue.present(frame);
        let captured = readback.map(|r| r.and_then(|(buf, row)| self.read_rgb(&buf, row)));
        (true, captured)
    }

    /// Queues a copy of the frame into a mappable buffer; returns it and its row pitch.
    fn copy_out(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        texture: &wgpu::Texture,
    ) -> Result<(wgpu::Buffer, u32), String> {
        if !self.config.usage.contains(wgpu::TextureUsages::COPY_SRC) {
            return Err("this surface cannot be read back (no COPY_SRC)".into());
        }
        let (w, h) = (self.config.width, self.config.height);
        let row = (w * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("nerf-asset-view window capture"),
            size: row as u64 * h as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        encoder.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buf,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        Ok((buf, row))
    }

    /// The copied frame as RGB bytes (the surface is 8-bit RGBA or BGRA).
    fn read_rgb(&self, buf: &wgpu::Buffer, row: u32) -> Result<Vec<u8>, String> {
        let bgra = match self.config.format {
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb => true,
            wgpu::TextureFormat::Rgba8Unorm | wgpu::TextureFormat::Rgba8UnormSrgb => false,
            f => {
                return Err(format!(
                    "window capture: surface format {f:?} is not 8-bit RGBA"
                ))
            }
        };
        let slice = buf.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| format!("window capture: {e}"))?;
        rx.recv()
            .map_err(|_| "window capture: the readback never completed".to_string())?
            .map_err(|e| format!("window capture: {e}"))?;
        let (w, h) = (self.config.width as usize, self.config.height as usize);
        let mut rgb = Vec::with_capacity(w * h * 3);
        {
            let view = slice
                .get_mapped_range()
                .map_err(|e| format!("window capture: {e}"))?;
            for y in 0..h {
                let line = &view[y * row as usize..][..w * 4];
                for p in line.chunks_exact(4) {
                    if bgra {
                        rgb.extend([p[2], p[1], p[0]]);
                    } else {
                        rgb.extend([p[0], p[1], p[2]]);
                    }
                }
            }
        }
        buf.unmap();
        Ok(rgb)
    }
}
