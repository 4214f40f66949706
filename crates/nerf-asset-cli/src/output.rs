//! Writing outputs without surprising the user. The policy, for every file any command writes:
//! - never overwrite an input (even with `--force`);
//! - never replace an existing file unless `--force` (like `cp -n`/`gltf-transform`'s refusal:
//!   a re-run that would clobber last night's bake is more often a typo than intent);
//! - always write atomically: a temporary file in the same directory, fsync, then a rename
//!   (or, without `--force`, a no-clobber link, so a file that appeared meanwhile survives),
//!   then an fsync of the directory. A failure or Ctrl-C removes the temporary file and leaves
//!   any existing output byte-identical.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};

/// Outputs checked by [`check_writable`] and whether `--force` allows replacing them.
static CHECKED: Mutex<Vec<(PathBuf, bool)>> = Mutex::new(Vec::new());
/// Temporary files that exist now (removed on a second Ctrl-C, which exits at once).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static COUNTER: AtomicU64 = AtomicU64::new(0);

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

/// Whether publishing `path` may replace an existing file: only when it was checked with
/// `--force` (unchecked paths are replaced, as before this policy existed).
fn may_replace(path: &Path) -> bool {
    CHECKED
        .lock()
        .ok()
        .and_then(|c| c.iter().rev().find(|(p, _)| p == path).map(|(_, f)| *f))
        .unwrap_or(true)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    atomically(path, |tmp| {
        std::fs::write(tmp, bytes).with_context(|| format!("could not write {}", path.display()))
    })
}

fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A temporary path beside `path`, hidden, with `path`'s extension (writers and ffmpeg pick
/// the format by it): `.frame.png.nerf-asset-1234-0.tmp.png`.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir_of(path).join(format!(".{name}.nerf-asset-{}-{n}.tmp", std::process::id()));
    match path.extension() {
        Some(ext) => tmp.with_extension(format!("tmp.{}", ext.to_string_lossy())),
        None => tmp,
    }
}

/// A temporary file being written; removed on drop unless published.
pub struct Temp {
    path: PathBuf,
    target: PathBuf,
    published: bool,
}

impl Temp {
    /// Reserves a temporary path beside `target` (nothing is created yet).
    pub fn new(target: &Path) -> Temp {
        let path = temp_path(target);
        if let Ok(mut l) = LIVE.lock() {
            l.push(path.clone());
        }
        Temp {
            path,
            target: target.to_path_buf(),
            published: false,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// fsyncs the temporary file, moves it onto the target (no-clobber unless `--force`
    /// allowed replacing it) and fsyncs the directory.
    pub fn publish(mut self) -> Result<()> {
        let target = self.target.clone();
        let file = std::fs::File::open(&self.path).with_context(|| {
            format!(
                "could not write {}: the temporary file is gone",
                target.display()
            )
        })?;
        file.sync_all()
            .with_context(|| format!("could not write {}", target.display()))?;
        drop(file);
        if may_replace(&target) {
            std::fs::rename(&self.path, &target)
                .with_context(|| format!("could not write {}", target.display()))?;
        } else {
            match std::fs::hard_link(&self.path, &target) {
                Ok(()) => {
                    let _ = std::fs::remove_file(&self.path);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => bail!(
                    "{}: file exists (created while this command ran; use --force to overwrite it)",
                    target.display()
                ),
                // Filesystems without hard links: the up-front check is all we have.
                Err(_) => std::fs::rename(&self.path, &target)
                    .with_context(|| format!("could not write {}", target.display()))?,
            }
        }
        self.published = true;
        forget_live(&self.path);
        if let Ok(d) = std::fs::File::open(dir_of(&target)) {
            // Makes the rename durable; not every filesystem supports it.
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        if !self.published {
            let _ = std::fs::remove_file(&self.path);
            forget_live(&self.path);
        }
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
/// `path` (see [`Temp::publish`]); the temporary file is removed when `write` fails, when
/// Ctrl-C was pressed meanwhile, or when publishing fails.
pub fn atomically<T>(path: &Path, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    let tmp = Temp::new(path);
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
        let tmp = Temp::new(path);
        std::fs::write(tmp.path(), bytes)
            .with_context(|| format!("could not write {}", path.display()))?;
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
