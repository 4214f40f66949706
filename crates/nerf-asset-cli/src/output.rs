//! Writing outputs without surprising the user. The policy, for every file any command writes:
//! - never overwrite an input (even with `--force`);
//! - never replace an existing file unless `--force` (like `cp -n`/`gltf-transform`'s refusal:
//!   a re-run that would clobber last night's bake is more often a typo than intent);
//! - always write atomically through the one publish API (`nerf-asset-publish`): a temporary
//!   file in the same directory, fsync, then a rename (or, without `--force`, a no-clobber
//!   link, so a file that appeared meanwhile survives), then an fsync of the directory. A
//!   failure or Ctrl-C removes the temporary file and leaves any existing output
//!   byte-identical.
//!
//! Whether a file may be replaced is an [`Overwrite`] value each write carries (from the
//! command's `--force`), never a registration elsewhere: a path no command checked is still
//! never replaced without `--force`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};
use nerf_asset_publish::{Pending, PublishError};

pub use nerf_asset_publish::Overwrite;

/// Temporary files that exist now (removed on a second Ctrl-C, which exits at once).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Checks up front that `out` may be written, so a clash is found before the work: it is not
/// one of `inputs` (compared after resolving symlinks and `..`), its directory exists, and it
/// does not exist unless `overwrite` is [`Overwrite::Force`]. The final publish decides again
/// from the same value (a file may appear meanwhile).
pub fn check_writable(out: &Path, inputs: &[&Path], overwrite: Overwrite) -> Result<()> {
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
    if overwrite == Overwrite::Never && std::fs::symlink_metadata(out).is_ok() {
        bail!(
            "{}: file exists (use --force to overwrite it)",
            out.display()
        );
    }
    Ok(())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// The CLI's wording of a publish failure (the `--force` hint where the target exists).
fn published(r: Result<(), PublishError>) -> Result<()> {
    match r {
        Ok(()) => Ok(()),
        Err(e) if e.is_exists() => bail!(
            "{}: file exists (created while this command ran, or never checked; use --force \
             to overwrite it)",
            e.path().display()
        ),
        Err(e) => Err(e.into()),
    }
}

/// Writes `bytes` to `path` atomically; an existing file is replaced only under `Force`.
pub fn write_atomic(path: &Path, bytes: &[u8], overwrite: Overwrite) -> Result<()> {
    let mut tmp = Temp::new(path, overwrite)?;
    tmp.write_all(bytes)?;
    crate::cancel::check()?;
    tmp.publish()
}

fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A temporary file being written for one output, with the [`Overwrite`] its publish will
/// use; removed on drop unless published. The path ends in the target's extension (writers
/// and ffmpeg pick the format by it).
pub struct Temp {
    /// `None` once published (so that drop only forgets what is left).
    pending: Option<Pending>,
    /// The path registered in `LIVE`.
    path: PathBuf,
    overwrite: Overwrite,
}

impl Temp {
    /// Creates the temporary file beside `target` (empty).
    pub fn new(target: &Path, overwrite: Overwrite) -> Result<Temp> {
        let pending = Pending::new(target)?;
        let path = pending.path().to_path_buf();
        if let Ok(mut l) = LIVE.lock() {
            l.push(path.clone());
        }
        Ok(Temp {
            pending: Some(pending),
            path,
            overwrite,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `bytes` into the temporary file (through the publish API's open handle).
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        if let Some(p) = self.pending.as_mut() {
            let target = p.target().display().to_string();
            p.file()
                .write_all(bytes)
                .with_context(|| format!("could not write {target}"))?;
        }
        Ok(())
    }

    /// Publishes the temporary file over the target (see `nerf_asset_publish::Pending`).
    pub fn publish(mut self) -> Result<()> {
        match self.pending.take() {
            Some(p) => published(p.commit(self.overwrite)),
            None => Ok(()),
        }
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        // A pending file removes itself when dropped; this only forgets the name.
        drop(self.pending.take());
        forget_live(&self.path);
    }
}

fn forget_live(path: &Path) {
    if let Ok(mut l) = LIVE.lock() {
        l.retain(|p| p != path);
    }
}

/// Removes every temporary file still open (the second Ctrl-C, just before exiting).
pub fn remove_live_temps() {
    // try_lock: the handler must not wait on a thread it interrupts.
    if let Ok(l) = LIVE.try_lock() {
        for p in l.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Runs `write` on a temporary path beside `path` (same extension), then publishes it over
/// `path` as `overwrite` allows; the temporary file is removed when `write` fails, when
/// Ctrl-C was pressed meanwhile, or when publishing fails.
pub fn atomically<T>(
    path: &Path,
    overwrite: Overwrite,
    write: impl FnOnce(&Path) -> Result<T>,
) -> Result<T> {
    let tmp = Temp::new(path, overwrite)?;
    let v = write(tmp.path())?;
    crate::cancel::check()?;
    tmp.publish()?;
    Ok(v)
}

/// Outputs written to temporary files and published together at the end (turntable frames:
/// an interrupted or failed turntable leaves no frames at all). Dropped unpublished, it
/// removes its temporary files.
pub struct Staged {
    files: Vec<Temp>,
    overwrite: Overwrite,
}

impl Staged {
    /// Nothing staged yet; every file will be published as `overwrite` allows.
    pub fn new(overwrite: Overwrite) -> Staged {
        Staged {
            files: Vec::new(),
            overwrite,
        }
    }

    /// Writes `bytes` to a temporary file for `path`.
    pub fn write(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        let mut tmp = Temp::new(path, self.overwrite)?;
        tmp.write_all(bytes)?;
        self.files.push(tmp);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_inputs_and_existing_files() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.gltf");
        std::fs::write(&a, b"x").unwrap();
        assert!(check_writable(&a, &[&a], Overwrite::Force).is_err());
        assert!(check_writable(&a, &[], Overwrite::Never).is_err());
        assert!(check_writable(&a, &[], Overwrite::Force).is_ok());
        assert!(check_writable(&dir.path().join("b.glb"), &[&a], Overwrite::Never).is_ok());
    }

    #[test]
    fn failed_writes_leave_the_old_file_and_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("keep.png");
        std::fs::write(&a, b"old").unwrap();
        let r: Result<()> = atomically(&a, Overwrite::Force, |tmp| {
            std::fs::write(tmp, b"half")?;
            bail!("late failure")
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&a, b"new", Overwrite::Force).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn without_force_a_file_that_appeared_meanwhile_survives() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("race.gltf");
        check_writable(&a, &[], Overwrite::Never).unwrap();
        let r = atomically(&a, Overwrite::Never, |tmp| {
            std::fs::write(tmp, b"ours")?;
            // Another process creates the output while we write.
            std::fs::write(&a, b"theirs")?;
            Ok(())
        });
        assert!(format!("{:#}", r.unwrap_err()).contains("file exists"));
        assert_eq!(std::fs::read(&a).unwrap(), b"theirs");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    // The bug of the global registration: a path no command checked was replaced.
    #[test]
    fn an_unchecked_path_is_never_replaced_without_force() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("never-checked.png");
        std::fs::write(&a, b"old").unwrap();
        let e = write_atomic(&a, b"new", Overwrite::Never).unwrap_err();
        assert!(format!("{e:#}").contains("file exists"), "{e:#}");
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        let mut s = Staged::new(Overwrite::Never);
        s.write(&a, b"new").unwrap();
        assert!(s.publish().is_err());
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&a, b"new", Overwrite::Force).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
    }

    #[test]
    fn staged_files_appear_together_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = Staged::new(Overwrite::Never);
        s.write(&dir.path().join("f0.png"), b"0").unwrap();
        s.write(&dir.path().join("f1.png"), b"1").unwrap();
        drop(s);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let mut s = Staged::new(Overwrite::Never);
        s.write(&dir.path().join("f0.png"), b"0").unwrap();
        s.write(&dir.path().join("f1.png"), b"1").unwrap();
        s.publish().unwrap();
        assert_eq!(std::fs::read(dir.path().join("f1.png")).unwrap(), b"1");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }
}
