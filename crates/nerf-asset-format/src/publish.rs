//! Atomic, optionally no-clobber publishing of output files: the one implementation every
//! writer uses (`Document::write_path`, the tools' images and reports, the CLI's outputs).
//!
//! A [`Pending`] output is a hidden temporary file beside its target (same directory, so the
//! final move is a rename on one filesystem; same extension, so writers and ffmpeg that pick
//! the format by it still do), made with `tempfile`. [`Pending::publish`] fsyncs it, moves it
//! onto the target (`persist`, or `persist_noclobber` under [`Mode::NoClobber`], so a file
//! that appeared meanwhile survives) and fsyncs the directory. Dropped unpublished (an error,
//! Ctrl-C unwinding), it removes the temporary file; [`remove_pending`] removes those still
//! alive when the process must exit at once (a second Ctrl-C). Nothing the target held
//! changes until the final move.

use std::fmt;
use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use tempfile::TempPath;

/// Whether publishing may replace an existing target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Replace whatever is at the target (an atomic rename).
    Replace,
    /// Fail with [`PublishError::is_exists`] when the target exists, leaving it untouched.
    NoClobber,
}

/// Why an output could not be published; Display names the target file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct PublishError {
    /// The target.
    pub path: PathBuf,
    #[source]
    pub source: io::Error,
}

impl PublishError {
    fn new(path: &Path, source: io::Error) -> Self {
        PublishError {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Whether [`Mode::NoClobber`] refused an existing target.
    pub fn is_exists(&self) -> bool {
        self.source.kind() == io::ErrorKind::AlreadyExists
    }
}

/// Temporary files alive now (for [`remove_pending`]).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn forget(path: &Path) {
    if let Ok(mut l) = LIVE.lock() {
        l.retain(|p| p != path);
    }
}

/// Removes every temporary file not yet published or dropped: for a process about to exit
/// without unwinding (a second Ctrl-C). Never blocks.
pub fn remove_pending() {
    // try_lock: a signal handler must not wait on the thread it interrupts.
    if let Ok(l) = LIVE.try_lock() {
        for p in l.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// An output being written to a temporary file beside its target; removed on drop unless
/// published.
pub struct Pending {
    temp: Option<TempPath>,
    target: PathBuf,
}

impl fmt::Debug for Pending {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Pending")
            .field("path", &self.path())
            .field("target", &self.target)
            .finish()
    }
}

impl Pending {
    /// An empty temporary file for `target`, for writers that take a path:
    /// `.<name>.nerf-asset-XXXXXX.tmp.<ext>` in the target's directory. It gets the
    /// permissions of the file it will replace, else 0644 (`tempfile` makes 0600 files).
    pub fn new(target: &Path) -> Result<Pending, PublishError> {
        let file = Self::create(target)?;
        Ok(Pending::track(file.into_temp_path(), target))
    }

    /// A temporary file for `target` holding `bytes` (see [`Pending::new`]).
    pub fn with_bytes(target: &Path, bytes: &[u8]) -> Result<Pending, PublishError> {
        let mut file = Self::create(target)?;
        // Tracked before writing, so a failed write removes the file like any other.
        let write = file.write_all(bytes);
        let pending = Pending::track(file.into_temp_path(), target);
        write.map_err(|e| PublishError::new(target, e))?;
        Ok(pending)
    }

    fn create(target: &Path) -> Result<tempfile::NamedTempFile, PublishError> {
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let suffix = match target.extension() {
            Some(ext) => format!(".tmp.{}", ext.to_string_lossy()),
            None => ".tmp".to_string(),
        };
        let prefix = format!(".{name}.nerf-asset-");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(&suffix);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let perms = std::fs::metadata(target)
                .map(|m| m.permissions())
                .unwrap_or_else(|_| std::fs::Permissions::from_mode(0o644));
            builder.permissions(perms);
        }
        builder
            .tempfile_in(dir_of(target))
            .map_err(|e| PublishError::new(target, e))
    }

    fn track(temp: TempPath, target: &Path) -> Pending {
        if let Ok(mut l) = LIVE.lock() {
            l.push(temp.to_path_buf());
        }
        Pending {
            temp: Some(temp),
            target: target.to_path_buf(),
        }
    }

    /// The temporary file's path (write it, or have a writer or a child process write it).
    pub fn path(&self) -> &Path {
        self.temp.as_deref().unwrap_or(&self.target)
    }

    /// Where it will be published.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// fsyncs the temporary file, moves it onto the target under `mode` and fsyncs the
    /// directory. On failure the temporary file is removed and the target is as it was.
    pub fn publish(mut self, mode: Mode) -> Result<(), PublishError> {
        let target = self.target.clone();
        let err = |e| PublishError::new(&target, e);
        let Some(temp) = self.temp.take() else {
            return Ok(());
        };
        let path = temp.to_path_buf();
        // Reopened by path: a writer may have replaced the file the temp path names.
        let synced = File::open(&temp).and_then(|f| f.sync_all());
        let moved = synced.and_then(|()| match mode {
            Mode::Replace => temp.persist(&target).map_err(|e| e.error),
            Mode::NoClobber => match temp.persist_noclobber(&target) {
                Ok(()) => Ok(()),
                Err(e) if e.error.kind() == io::ErrorKind::AlreadyExists => {
                    Err(io::Error::new(io::ErrorKind::AlreadyExists, "file exists"))
                }
                // A filesystem without hard links (or RENAME_NOREPLACE): a rename, unless
                // the target exists now.
                Err(e) if !target.exists() => e.path.persist(&target).map_err(|e| e.error),
                Err(e) => Err(e.error),
            },
        });
        forget(&path);
        moved.map_err(err)?;
        if let Ok(d) = File::open(dir_of(&target)) {
            // Makes the rename durable; not every filesystem (or platform) supports it.
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        if let Some(temp) = self.temp.take() {
            let path = temp.to_path_buf();
            drop(temp);
            forget(&path);
        }
    }
}

/// Writes `bytes` to `target` atomically under `mode` ([`Pending::with_bytes`], then
/// [`Pending::publish`]).
pub fn write(target: &Path, bytes: &[u8], mode: Mode) -> Result<(), PublishError> {
    Pending::with_bytes(target, bytes)?.publish(mode)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`remove_pending`] removes every live temp of the process: the tests take turns.
    static SERIAL: Mutex<()> = Mutex::new(());

    fn serial() -> std::sync::MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn no_clobber_refuses_an_existing_file_and_leaves_it_intact() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("keep.glb");
        std::fs::write(&p, b"theirs").unwrap();
        let e = write(&p, b"ours", Mode::NoClobber).unwrap_err();
        assert!(e.is_exists(), "{e}");
        assert_eq!(e.to_string(), format!("{}: file exists", p.display()));
        assert_eq!(std::fs::read(&p).unwrap(), b"theirs");
        assert_eq!(names(dir.path()), ["keep.glb"]);
        // A new name is written.
        let q = dir.path().join("new.glb");
        write(&q, b"ours", Mode::NoClobber).unwrap();
        assert_eq!(std::fs::read(&q).unwrap(), b"ours");
        assert_eq!(names(dir.path()), ["keep.glb", "new.glb"]);
    }

    #[test]
    fn replace_overwrites_and_keeps_the_permissions() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.png");
        write(&p, b"first", Mode::Replace).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode(&p), 0o644);
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
            write(&p, b"second", Mode::Replace).unwrap();
            assert_eq!(mode(&p), 0o600);
        }
        write(&p, b"third", Mode::Replace).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"third");
        assert_eq!(names(dir.path()), ["out.png"]);
    }

    #[test]
    fn a_failing_writer_leaves_no_temp_file_and_no_destination() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("frame.png");
        let r: Result<(), io::Error> = (|| {
            let pending = Pending::new(&p).map_err(io::Error::other)?;
            // The temporary file is hidden, beside the target, with its extension.
            let name = pending.path().file_name().unwrap().to_string_lossy();
            assert!(name.starts_with(".frame.png.") && name.ends_with(".tmp.png"));
            assert_eq!(pending.path().parent(), Some(dir.path()));
            std::fs::write(pending.path(), b"half")?;
            Err(io::Error::other("the writer failed"))
        })();
        assert!(r.is_err());
        assert!(names(dir.path()).is_empty());
        assert!(LIVE
            .lock()
            .unwrap()
            .iter()
            .all(|l| !l.starts_with(dir.path())));
    }

    #[test]
    fn a_writer_may_replace_the_temp_file_by_path() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.gltf");
        let pending = Pending::new(&p).unwrap();
        // What a nested atomic writer does: its own temp file renamed over this one.
        write(pending.path(), b"nested", Mode::Replace).unwrap();
        pending.publish(Mode::NoClobber).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"nested");
        assert_eq!(names(dir.path()), ["a.gltf"]);
    }

    #[test]
    fn remove_pending_removes_live_temps_and_errors_name_the_file() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.bin");
        let pending = Pending::with_bytes(&p, b"x").unwrap();
        assert!(pending.path().exists());
        remove_pending();
        assert!(!pending.path().exists());
        drop(pending);
        assert!(names(dir.path()).is_empty());
        let gone = dir.path().join("missing").join("x.bin");
        let e = write(&gone, b"x", Mode::Replace).unwrap_err();
        assert!(
            e.to_string().starts_with(&gone.display().to_string()),
            "{e}"
        );
    }
}
