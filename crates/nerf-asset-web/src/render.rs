//! Frames rendered by the engine (CPU backend): `/render` for browsers without WebGPU, and
//! the index thumbnails, cached on disk outside the served tree.

use std::collections::hash_map::DefaultHasher;
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use nerf_asset::{
    encode_png, Asset, BitDepth, CameraRequest, Control, Engine, FloatImage, FrameRequest, Scene,
};

/// Prepared scenes kept (a directory of many assets reuses the few being looked at).
const MAX_SCENES: usize = 4;

/// One prepared asset.
struct Prepared {
    asset: Asset,
    scene: Scene,
    stamp: Stamp,
}

/// A file's identity for caching: its path, length and modification time.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Stamp {
    path: PathBuf,
    len: u64,
    modified: Option<std::time::SystemTime>,
}

fn stamp(path: &Path) -> Result<Stamp, String> {
    let m = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(Stamp {
        path: path.to_path_buf(),
        len: m.len(),
        modified: m.modified().ok(),
    })
}

/// The engine's scenes, one render at a time (the CPU backend uses every core already).
#[derive(Default)]
pub struct Renderer {
    scenes: Mutex<HashMap<PathBuf, Prepared>>,
}

impl Renderer {
    /// Renders `request` of the asset at `path` to PNG bytes (8-bit RGB).
    /// `Err` is a message for the client: the file (name relative to PATH) and the field.
    pub fn frame(
        &self,
        path: &Path,
        shown: &str,
        request: &FrameRequest,
    ) -> Result<Vec<u8>, String> {
        let mut scenes = self.scenes.lock().unwrap_or_else(|p| p.into_inner());
        let s = stamp(path)?;
        let stale = scenes.get(path).is_none_or(|p| p.stamp != s);
        if stale {
            if scenes.len() >= MAX_SCENES {
                scenes.clear();
            }
            let file = nerf_asset::open(path).map_err(|e| relative(&e.to_string(), path, shown))?;
            let asset = file.asset().clone();
            let scene = Engine::cpu()
                .prepare(&asset, &Default::default())
                .map_err(|e| format!("{shown}: {e}"))?;
            scenes.insert(
                path.to_path_buf(),
                Prepared {
                    asset,
                    scene,
                    stamp: s,
                },
            );
        }
        let p = scenes.get_mut(path).expect("inserted above");
        let frame = request.resolve(&p.asset).map_err(|e| e.to_string())?;
        let image = p
            .scene
            .render(&frame.camera, &frame.options, &Control::NONE)
            .map_err(|e| format!("{shown}: {e}"))?;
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
        .map_err(|e| e.to_string())
    }

    /// The thumbnail of the asset at `path` (default camera), from the cache when the file
    /// has not changed since it was rendered.
    pub fn thumbnail(&self, path: &Path, shown: &str, cache_dir: &Path) -> Result<Vec<u8>, String> {
        let s = stamp(path)?;
        let mut h = DefaultHasher::new();
        (s, crate::THUMB_SIDE, env!("CARGO_PKG_VERSION")).hash(&mut h);
        let cached = cache_dir.join(format!("{:016x}.png", h.finish()));
        if let Ok(bytes) = std::fs::read(&cached) {
            return Ok(bytes);
        }
        let request = FrameRequest {
            camera: CameraRequest {
                width: crate::THUMB_SIDE,
                height: crate::THUMB_SIDE,
                ..Default::default()
            },
            ..Default::default()
        };
        let png = self.frame(path, shown, &request)?;
        // The cache is an optimisation: failing to write it is not an error for the client.
        if std::fs::create_dir_all(cache_dir).is_ok() {
            let tmp = cached.with_extension(format!("tmp{}", std::process::id()));
            if std::fs::write(&tmp, &png).is_ok() && std::fs::rename(&tmp, &cached).is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
        }
        Ok(png)
    }
}

/// An engine message with the absolute path replaced by the name the client asked for (the
/// client need not learn where PATH is on this machine).
fn relative(message: &str, path: &Path, shown: &str) -> String {
    message.replace(&path.display().to_string(), shown)
}
