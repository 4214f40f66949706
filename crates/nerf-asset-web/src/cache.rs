//! The thumbnail cache: a per-user directory (the platform cache dir, e.g.
//! `$XDG_CACHE_HOME/nerf-asset/thumbs`, created 0700), names that hash the asset's canonical
//! path, size and modification time (a changed asset gets a new thumbnail), reads that take
//! regular files only, and writes through the workspace's publish API (a unique temporary
//! file renamed into place), so a planted symlink is replaced, never followed.

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

/// `<platform cache dir>/nerf-asset/thumbs`, or `None` when the platform has none (no
/// `$HOME`): thumbnails are then rendered every time.
pub fn default_dir() -> Option<PathBuf> {
    dirs::cache_dir().map(|d| d.join("nerf-asset").join("thumbs"))
}

/// The cache file for the thumbnail of the asset at `path` (canonical), or `None` when the
/// asset cannot be inspected.
pub fn key_path(dir: &Path, path: &Path) -> Option<PathBuf> {
    let m = std::fs::metadata(path).ok()?;
    let mut h = DefaultHasher::new();
    (
        path,
        m.len(),
        m.modified().ok(),
        crate::THUMB_SIDE,
        env!("CARGO_PKG_VERSION"),
    )
        .hash(&mut h);
    Some(dir.join(format!("{:016x}.png", h.finish())))
}

/// The cached bytes, when `file` is a regular file (a symlink or anything else is ignored).
pub fn read(file: &Path) -> Option<Vec<u8>> {
    let m = std::fs::symlink_metadata(file).ok()?;
    if !m.file_type().is_file() {
        return None;
    }
    std::fs::read(file).ok()
}

/// Stores `bytes` at `file` (in the cache directory, created 0700 on Unix). The cache is an
/// optimisation, so the caller ignores a failure.
pub fn store(file: &Path, bytes: &[u8]) -> Result<(), String> {
    let dir = file.parent().ok_or("cache file without a directory")?;
    create_private_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    // Force: the name is this cache's own; a rename replaces whatever is there (a planted
    // symlink included) without following it.
    nerf_asset_publish::publish_bytes(file, bytes, nerf_asset_publish::Overwrite::Force)
        .map_err(|e| e.to_string())
}

/// Creates `dir` (and missing parents) readable by this user only, and refuses one that
/// exists as anything but a directory or that others can write to.
fn create_private_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)?;
        let m = std::fs::symlink_metadata(dir)?;
        if !m.is_dir() {
            return Err(std::io::Error::other("not a directory"));
        }
        if m.permissions().mode() & 0o077 != 0 {
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
        }
        Ok(())
    }
    #[cfg(not(unix))]
    {
        std::fs::create_dir_all(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_change_with_the_asset_and_the_directory_is_private() {
        let t = tempfile::tempdir().unwrap();
        let asset = t.path().join("a.gltf");
        std::fs::write(&asset, "{}").unwrap();
        let dir = t.path().join("cache/thumbs");
        let k1 = key_path(&dir, &asset).unwrap();
        assert_eq!(key_path(&dir, &asset), Some(k1.clone()));
        std::fs::write(&asset, "{ }").unwrap();
        let k2 = key_path(&dir, &asset).unwrap();
        assert_ne!(k1, k2, "a different size must give a different key");
        store(&k2, b"png").unwrap();
        assert_eq!(read(&k2).as_deref(), Some(&b"png"[..]));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&dir).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o700, "{mode:o}");
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_planted_at_the_cache_path_is_not_followed() {
        let t = tempfile::tempdir().unwrap();
        let asset = t.path().join("a.gltf");
        std::fs::write(&asset, "{}").unwrap();
        let victim = t.path().join("victim.txt");
        std::fs::write(&victim, "keep me").unwrap();
        let dir = t.path().join("thumbs");
        create_private_dir(&dir).unwrap();
        let key = key_path(&dir, &asset).unwrap();
        std::os::unix::fs::symlink(&victim, &key).unwrap();
        assert_eq!(
            read(&key),
            None,
            "a symlink is not read as a cached thumbnail"
        );
        store(&key, b"thumbnail").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
        assert!(std::fs::symlink_metadata(&key)
            .unwrap()
            .file_type()
            .is_file());
        assert_eq!(read(&key).as_deref(), Some(&b"thumbnail"[..]));
    }
}
