//! Writing outputs without surprising the user: never overwrite an input, never overwrite an
//! existing file unless `--force`, always write atomically (temporary file + rename).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// Checks that `out` may be written: it is not one of `inputs` (compared after resolving
/// symlinks and `..`), and it does not exist unless `force`.
pub fn check_writable(out: &Path, inputs: &[&Path], force: bool) -> Result<()> {
    for input in inputs {
        if same_file(out, input) {
            bail!(
                "{}: refusing to overwrite the input file (write to another path)",
                out.display()
            );
        }
    }
    if out.exists() && !force {
        bail!(
            "{}: file exists (use --force to overwrite it)",
            out.display()
        );
    }
    if out.is_dir() {
        bail!("{}: is a directory", out.display());
    }
    Ok(())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    nerf_asset_tools::images::write_atomic(path, bytes)
        .with_context(|| format!("could not write {}", path.display()))
}

/// Runs `write` on a temporary path beside `path` (same extension), then renames it over
/// `path`; the temporary file is removed when `write` fails.
pub fn atomically<T>(path: &Path, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(
        ".{}.{}.tmp-{name}",
        "nerf-asset",
        std::process::id()
    ));
    let tmp = match path.extension() {
        Some(ext) => tmp.with_extension(ext),
        None => tmp,
    };
    match write(&tmp) {
        Ok(v) => {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("could not write {}", path.display()))?;
            Ok(v)
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The lower-case extension of `path` (`"png"`), or an error naming the file.
pub fn extension(path: &Path) -> Result<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .with_context(|| format!("{}: output has no file extension", path.display()))
}

/// `frames_%04d.png`-style pattern expanded for frame `i`.
pub fn numbered(pattern: &Path, i: usize) -> Option<PathBuf> {
    let s = pattern.to_str()?;
    let start = s.find('%')?;
    let rest = &s[start + 1..];
    let end = rest.find('d')?;
    let width: usize = if end == 0 {
        0
    } else {
        rest[..end].parse().ok()?
    };
    Some(PathBuf::from(format!(
        "{}{:0width$}{}",
        &s[..start],
        i,
        &rest[end + 1..],
        width = width
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_expands_printf_patterns() {
        assert_eq!(
            numbered(Path::new("out/frames_%04d.png"), 7).unwrap(),
            PathBuf::from("out/frames_0007.png")
        );
        assert_eq!(
            numbered(Path::new("f%d.png"), 12).unwrap(),
            PathBuf::from("f12.png")
        );
        assert!(numbered(Path::new("plain.png"), 1).is_none());
    }

    #[test]
    fn refuses_inputs_and_existing_files() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.gltf");
        std::fs::write(&a, b"x").unwrap();
        assert!(check_writable(&a, &[&a], true).is_err());
        assert!(check_writable(&a, &[], false).is_err());
        assert!(check_writable(&a, &[], true).is_ok());
        assert!(check_writable(&dir.path().join("b.glb"), &[&a], false).is_ok());
    }
}
