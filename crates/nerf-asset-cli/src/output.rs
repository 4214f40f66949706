//! Writing outputs without surprising the user. The policy, for every file any command writes:
//! - never overwrite an input (even with `--force`);
//! - never replace an existing file unless `--force` (like `cp -n`/`gltf-transform`'s refusal:
//!   a re-run that would clobber last night's bake is more often a typo than intent);
//! - always write atomically through [`nerf_asset::format::publish`]: a temporary file in the
//!   same directory, fsync, then a rename (or, without `--force`, a no-clobber move, so a file
//!   that appeared meanwhile survives), then an fsync of the directory. A failure or Ctrl-C
//!   removes the temporary file and leaves any existing output byte-identical.
//!
//! This module holds the policy (which paths, and whether `--force` allows replacing them);
//! the mechanics are the format crate's.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};
use nerf_asset::format::publish::{Mode, Pending, PublishError};

/// Outputs checked by [`check_writable`] and whether `--force` allows replacing them.
static CHECKED: Mutex<Vec<(PathBuf, bool)>> = Mutex::new(Vec::new());

/// Checks that `out` may be written: it is not one of `inputs` (compared after resolving
/// symlinks and `..`), and it does not exist unless `force`. Remembers `force` for the
/// final publish of `out` (see [`atomically`]).
pub fn check_writable(out: &Path, inputs: &[&Path], force: bool) -> Result<()> {
    for input in inputs {
        if same_file(out, input) {
            bail!(
                "{}: refusing to overwrite the input file (write to another path)",
                out.display()
            );
        }
    }
    if out.is_dir() {
        bail!("{}: is a directory", out.display());
    }
    let dir = dir_of(out);
    if !dir.is_dir() {
        bail!(
            "{}: the output directory {} does not exist",
            out.display(),
            dir.display()
        );
    }
    if out.exists() && !force {
        bail!(
            "{}: file exists (use --force to overwrite it)",
            out.display()
        );
    }
    if let Ok(mut c) = CHECKED.lock() {
        c.push((out.to_path_buf(), force));
    }
    Ok(())
}

/// How publishing `path` treats an existing file: replaced only when it was checked with
/// `--force` (unchecked paths are replaced, as before this policy existed).
fn mode(path: &Path) -> Mode {
    let force = CHECKED
        .lock()
        .ok()
        .and_then(|c| c.iter().rev().find(|(p, _)| p == path).map(|(_, f)| *f))
        .unwrap_or(true);
    if force {
        Mode::Replace
    } else {
        Mode::NoClobber
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = Temp(Pending::with_bytes(path, bytes)?);
    crate::cancel::check()?;
    tmp.publish()
}

fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A temporary file being written beside its target, with the target's extension (writers
/// and ffmpeg pick the format by it); removed on drop unless published.
pub struct Temp(Pending);

impl Temp {
    /// Creates an empty temporary file beside `target`.
    pub fn new(target: &Path) -> Result<Temp> {
        Ok(Temp(Pending::new(target)?))
    }

    pub fn path(&self) -> &Path {
        self.0.path()
    }

    /// Publishes onto the target ([`Pending::publish`]), no-clobber unless `--force`
    /// allowed replacing it.
    pub fn publish(self) -> Result<()> {
        let mode = mode(self.0.target());
        self.0.publish(mode).map_err(|e: PublishError| {
            if e.is_exists() {
                anyhow::anyhow!(
                    "{}: file exists (created while this command ran; use --force to overwrite it)",
                    e.path.display()
                )
            } else {
                e.into()
            }
        })
    }
}

/// Runs `write` on a temporary path beside `path` (same extension), then publishes it over
/// `path` (see [`Temp::publish`]); the temporary file is removed when `write` fails, when
/// Ctrl-C was pressed meanwhile, or when publishing fails.
pub fn atomically<T>(path: &Path, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    let tmp = Temp::new(path)?;
    let v = write(tmp.path())?;
    crate::cancel::check()?;
    tmp.publish()?;
    Ok(v)
}

/// Outputs written to temporary files and published together at the end (turntable frames:
/// an interrupted or failed turntable leaves no frames at all). Dropped unpublished, it
/// removes its temporary files.
#[derive(Default)]
pub struct Staged {
    files: Vec<Temp>,
}

impl Staged {
    /// Writes `bytes` to a temporary file for `path`.
    pub fn write(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        self.files.push(Temp(Pending::with_bytes(path, bytes)?));
        Ok(())
    }

    /// Publishes every staged file (each atomically, in order).
    pub fn publish(self) -> Result<()> {
        crate::cancel::check()?;
        for f in self.files {
            f.publish()?;
        }
        Ok(())
    }
}

/// The lower-case extension of `path` (`"png"`), or an error naming the file.
pub fn extension(path: &Path) -> Result<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .with_context(|| format!("{}: output has no file extension", path.display()))
}

/// Error unless `path` ends in `.gltf` or `.glb` (the outputs that hold an asset).
pub fn require_gltf(path: &Path) -> Result<()> {
    let ext = extension(path)?;
    if ext != "gltf" && ext != "glb" {
        anyhow::bail!(
            "{}: unsupported output extension .{ext}, expected .gltf or .glb",
            path.display()
        );
    }
    Ok(())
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

    #[test]
    fn failed_writes_leave_the_old_file_and_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("keep.png");
        std::fs::write(&a, b"old").unwrap();
        check_writable(&a, &[], true).unwrap();
        let r: Result<()> = atomically(&a, |tmp| {
            std::fs::write(tmp, b"half")?;
            bail!("late failure")
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&a, b"new").unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn without_force_a_file_that_appeared_meanwhile_survives() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("race.gltf");
        check_writable(&a, &[], false).unwrap();
        let r = atomically(&a, |tmp| {
            std::fs::write(tmp, b"ours")?;
            // Another process creates the output while we write.
            std::fs::write(&a, b"theirs")?;
            Ok(())
        });
        assert!(format!("{:#}", r.unwrap_err()).contains("file exists"));
        assert_eq!(std::fs::read(&a).unwrap(), b"theirs");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn staged_files_appear_together_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = Staged::default();
        s.write(&dir.path().join("f0.png"), b"0").unwrap();
        s.write(&dir.path().join("f1.png"), b"1").unwrap();
        drop(s);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let mut s = Staged::default();
        s.write(&dir.path().join("f0.png"), b"0").unwrap();
        s.write(&dir.path().join("f1.png"), b"1").unwrap();
        s.publish().unwrap();
        assert_eq!(std::fs::read(dir.path().join("f1.png")).unwrap(), b"1");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }
}
