//! Writing files from Python (`Asset.save`, `save_png`): each written beside the target and
//! renamed into place, keeping an existing file unless asked to replace it.

use std::path::{Path, PathBuf};

use nerf_asset::format::Document;
use nerf_asset::Error;

/// Writes the document, `.gltf` or `.glb` by the extension of `path`.
pub fn save(doc: &Document, path: &Path, overwrite: bool) -> Result<(), Error> {
    publish(path, overwrite, |tmp| Ok(doc.write_path(tmp)?))
}

/// Writes `bytes` to `path`.
pub fn write_file(path: &Path, bytes: &[u8], overwrite: bool) -> Result<(), Error> {
    publish(path, overwrite, |tmp| {
        std::fs::write(tmp, bytes).map_err(|source| Error::Io {
            path: tmp.to_path_buf(),
            source,
        })
    })
}

fn publish(
    path: &Path,
    overwrite: bool,
    write: impl FnOnce(&Path) -> Result<(), Error>,
) -> Result<(), Error> {
    let file_err = |message: &str| Error::File {
        path: path.to_path_buf(),
        message: message.into(),
    };
    if path.exists() && !overwrite {
        return Err(file_err("exists; pass overwrite=True to replace it"));
    }
    let tmp = temp_path(path).ok_or_else(|| file_err("is not a file name"))?;
    let result = write(&tmp).and_then(|()| {
        std::fs::rename(&tmp, path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// `.NAME.PID-N.tmp.EXT` beside `path`: hidden, unique per process and call, and ending in the target's
/// extension so the document writer still picks .gltf or .glb.
fn temp_path(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?.to_string_lossy();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    Some(path.with_file_name(format!(".{name}.{}-{n}.tmp{ext}", std::process::id())))
}
