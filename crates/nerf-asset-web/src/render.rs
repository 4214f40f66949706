//! Frames rendered by the engine (CPU backend) on the render worker: `/render` for browsers
//! without WebGPU, and the index thumbnails (stored in the cache).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nerf_asset::{
    encode_png, Asset, BitDepth, CameraRequest, CancelToken, Control, Engine, FloatImage,
    FrameRequest, Scene,
};

use crate::queue::{RenderError, Work};

/// Prepared scenes kept (a directory of many assets reuses the few being looked at).
const MAX_SCENES: usize = 4;

/// One prepared asset.
struct Prepared {
    asset: Asset,
    scene: Scene,
    stamp: Stamp,
}

/// A file's identity for caching: its length and modification time.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Stamp {
    len: u64,
    modified: Option<std::time::SystemTime>,
}

fn stamp(path: &Path, shown: &str) -> Result<Stamp, RenderError> {
    let m = std::fs::metadata(path).map_err(|e| RenderError::BadAsset(format!("{shown}: {e}")))?;
    Ok(Stamp {
        len: m.len(),
        modified: m.modified().ok(),
    })
}

/// The engine's scenes; owned by the render worker, which renders one job at a time.
#[derive(Default)]
pub struct Renderer {
    scenes: HashMap<PathBuf, Prepared>,
}

impl Renderer {
    /// Runs one job's work, stopping when `token` is cancelled.
    pub fn run(&mut self, work: &Work, token: &CancelToken) -> Result<Vec<u8>, RenderError> {
        match work {
            Work::Frame {
                path,
                shown,
                request,
            } => self.frame(path, shown, request, token),
            Work::Thumbnail { path, shown, cache } => {
                let request = FrameRequest {
                    camera: CameraRequest {
                        width: crate::THUMB_SIDE,
                        height: crate::THUMB_SIDE,
                        ..Default::default()
                    },
                    ..Default::default()
                };
                let png = self.frame(path, shown, &request, token)?;
                if let Some(c) = cache {
                    // The cache is an optimisation: failing to write it is not the client's error.
                    let _ = crate::cache::store(c, &png);
                }
                Ok(png)
            }
        }
    }

    /// Renders `request` of the asset at `path` to PNG bytes (8-bit RGB). Messages name the
    /// file as the client did (`shown`), never where PATH is on this machine.
    fn frame(
        &mut self,
        path: &Path,
        shown: &str,
        request: &FrameRequest,
        token: &CancelToken,
    ) -> Result<Vec<u8>, RenderError> {
        let s = stamp(path, shown)?;
        let stale = self.scenes.get(path).is_none_or(|p| p.stamp != s);
        if stale {
            if self.scenes.len() >= MAX_SCENES {
                self.scenes.clear();
            }
            let file = nerf_asset::open(path)
                .map_err(|e| RenderError::BadAsset(relative(&e.to_string(), path, shown)))?;
            let asset = file.asset().clone();
            let scene = Engine::cpu()
                .prepare(&asset, &Default::default())
                .map_err(|e| RenderError::BadAsset(format!("{shown}: {e}")))?;
            self.scenes.insert(
                path.to_path_buf(),
                Prepared {
                    asset,
                    scene,
                    stamp: s,
                },
            );
        }
        let p = self.scenes.get_mut(path).expect("inserted above");
        let frame = request
            .resolve(&p.asset)
            .map_err(|e| RenderError::BadRequest(e.to_string()))?;
        let image = p
            .scene
            .render(&frame.camera, &frame.options, &Control::new().cancel(token))
            .map_err(|e| {
                if e.is_cancelled() {
                    RenderError::Stopped
                } else {
                    RenderError::Internal(format!("{shown}: {e}"))
                }
            })?;
        let rgb: Vec<f32> = image
            .rgba
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        encode_png(
            FloatImage {
                width: image.width,
                height: image.height,
                channels: 3,
                data: &rgb,
            },
            BitDepth::Eight,
        )
        .map_err(|e| RenderError::Internal(e.to_string()))
    }
}

/// An engine message with the absolute path replaced by the name the client asked for (the
/// client need not learn where PATH is on this machine).
fn relative(message: &str, path: &Path, shown: &str) -> String {
    message.replace(&path.display().to_string(), shown)
}
