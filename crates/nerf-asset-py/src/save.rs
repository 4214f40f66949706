//! Writing files from Python (`Asset.save`, `save_png`) through the one publish API: atomic,
//! and an existing file is kept unless `overwrite=True` (decided at the publish itself, so a
//! file that appears meanwhile is kept too).

use std::path::Path;

use nerf_asset::format::Document;
use nerf_asset::Error;
use nerf_asset_publish::{publish_bytes, Overwrite, PublishError};

/// Writes the document, `.gltf` or `.glb` by the extension of `path`.
pub fn save(doc: &Document, path: &Path, overwrite: bool) -> Result<(), Error> {
    let bytes = doc.to_bytes_for(path)?;
    write_file(path, &bytes, overwrite)
}

/// Writes `bytes` to `path`.
pub fn write_file(path: &Path, bytes: &[u8], overwrite: bool) -> Result<(), Error> {
    publish_bytes(path, bytes, Overwrite::from_force(overwrite)).map_err(|e| {
        let message = match &e {
            PublishError::Exists { .. } => "exists; pass overwrite=True to replace it".to_string(),
            PublishError::NotAFile { .. } => "is not a file name".to_string(),
            PublishError::Io { step, source, .. } => format!("could not {step}: {source}"),
        };
        Error::File {
            path: path.to_path_buf(),
            message,
        }
    })
}
