//! Frames that stay on a caller's wgpu device: an [`Engine`] on a device the caller opened
//! (a viewer's window device), [`FrameBuffer`]s on it that a wgpu [`Scene`] renders into
//! ([`Scene::render_to_buffer`]), and reading one back once (a screenshot). A viewer draws
//! the buffer with its own pipeline; it never allocates what the backend writes.

use std::sync::Arc;

use nerf_asset_wgpu::wgpu;
use nerf_asset_wgpu::Wgpu;

use crate::any::{AnyBackend, AnyModel};
use crate::{Engine, Error, Scene};

impl Engine {
    /// The wgpu engine on a device the caller opened (e.g. the one its window presents
    /// with), so a scene's frames can be drawn without leaving the GPU. `fallback` makes a
    /// device fault move work to the CPU, as `auto` does.
    pub fn wgpu_on_device(
        info: &wgpu::AdapterInfo,
        device: wgpu::Device,
        queue: wgpu::Queue,
        fallback: bool,
    ) -> Result<Engine, Error> {
        let backend = Wgpu::with_device(info, device, queue)?;
        Ok(Engine::from_backend(AnyBackend::Wgpu(backend), fallback))
    }
}

/// A rendered frame's buffer on a wgpu device: row-major RGBA f32, `width x height`, usable
/// as storage (to draw it), copy destination (the render) and copy source (a read-back).
/// Cheap to clone: clones share the buffer.
#[derive(Clone)]
pub struct FrameBuffer {
    buffer: Arc<wgpu::Buffer>,
    device: wgpu::Device,
    queue: wgpu::Queue,
    width: u32,
    height: u32,
}

impl std::fmt::Debug for FrameBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "FrameBuffer({} x {})", self.width, self.height)
    }
}

impl FrameBuffer {
    pub fn buffer(&self) -> &wgpu::Buffer {
        &self.buffer
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// The frame's RGBA values, read back (for a screenshot).
    pub fn read_pixels(&self) -> Result<Vec<f32>, String> {
        let size = self.width as u64 * self.height as u64 * 16;
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("nerf-asset frame read-back"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("nerf-asset frame read-back"),
            });
        enc.copy_buffer_to_buffer(&self.buffer, 0, &staging, 0, Some(size));
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| format!("reading the frame back: waiting for the GPU: {e}"))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(format!("reading the frame back: mapping failed: {e}")),
            Err(_) => return Err("reading the frame back: it never completed".into()),
        }
        let pixels = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| format!("reading the frame back: the mapped range: {e}"))?;
            view.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        };
        staging.unmap();
        Ok(pixels)
    }
}

impl Scene {
    /// A buffer for a `width x height` frame on the device this scene runs on, or `None`
    /// when it runs on the CPU (also after a fallback) or when the frame is larger than one
    /// storage binding of the device (a viewer binds the whole frame; such a frame is
    /// rendered with [`Scene::render`] instead).
    pub fn frame_buffer(&self, width: u32, height: u32) -> Option<FrameBuffer> {
        let (AnyBackend::Wgpu(b), AnyModel::Wgpu(_)) = (self.engine().backend(), self.prepared())
        else {
            return None;
        };
        let device = b.device();
        let l = device.limits();
        let size = width as u64 * height as u64 * 16;
        if size > l.max_storage_buffer_binding_size.min(l.max_buffer_size) {
            return None;
        }
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("nerf-asset frame"),
            size: size.max(16),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        Some(FrameBuffer {
            buffer: Arc::new(buffer),
            device: device.clone(),
            queue: b.queue().clone(),
            width,
            height,
        })
    }
}
