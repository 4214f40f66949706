//! The one way nerf-asset writes a file the user will see: the library PNGs, the tools'
//! images, the format's `.gltf`/`.glb` writer, every CLI output, Python's saves and the
//! server's thumbnails all go through [`publish`] (or [`Pending`] where another program
//! writes the file by name, such as ffmpeg).
//!
//! What a publish guarantees:
//! - the bytes go to a temporary file with a unique hidden name in the target's directory
//!   (same filesystem, so the final step is a rename or a link, never a copy), ending in the
//!   target's extension so writers that pick a format by name still do;
//! - the temporary file is fsynced, gets the mode `0666 & !umask` (what `File::create` gives;
//!   not tempfile's private 0600), and is removed on every failure;
//! - [`Overwrite::Force`] renames it over the target (a symlink there is replaced, never
//!   followed); [`Overwrite::Never`] publishes it only if the name is free at that instant
//!   (a no-clobber rename or hard link: a file that appeared meanwhile survives, and the error
//!   says so through [`PublishError::is_exists`]);
//! - the directory is fsynced, so the new name survives a crash.
//!
//! The decision to replace comes from the caller's argument only: there is no global state,
//! so a path nobody checked can never be replaced. What the crate is not: it does not decide
//! whether a path is an input of the command (the CLI does), and it does not create
//! directories.

#[cfg(unix)]
use std::fs::Permissions;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Whether publishing may replace a file already at the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overwrite {
    /// Keep an existing file (or symlink) and fail with [`PublishError::is_exists`].
    Never,
    /// Replace whatever is at the target (the `--force` / `force=True` of the front ends).
    Force,
}

impl Overwrite {
    /// `Force` when `force`, else `Never`: the front ends' flag as a value.
    pub fn from_force(force: bool) -> Overwrite {
        if force {
            Overwrite::Force
        } else {
            Overwrite::Never
        }
    }
}

/// Why a file was not published; every message names the target.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    /// The target exists and [`Overwrite::Never`] was asked for; nothing was changed.
    #[error("{}: file exists (not replaced without being asked to)", path.display())]
    Exists { path: PathBuf },
    /// The target has no file name (`""`, `..`, a path ending in `/`).
    #[error("{}: not a file name", path.display())]
    NotAFile { path: PathBuf },
    /// An I/O step failed; `step` says which (`create a temporary file`, `write`, ...).
    #[error("{}: could not {step}: {source}", path.display())]
    Io {
        path: PathBuf,
        step: &'static str,
        source: io::Error,
    },
}

impl PublishError {
    /// True when the target exists and was kept (the front ends then hint at `--force`).
    pub fn is_exists(&self) -> bool {
        matches!(self, PublishError::Exists { .. })
    }

    /// The target the error is about.
    pub fn path(&self) -> &Path {
        match self {
            PublishError::Exists { path }
            | PublishError::NotAFile { path }
            | PublishError::Io { path, .. } => path,
        }
    }
}

/// Writes what `write` produces to `path` (see the crate docs for the guarantees). When
/// `write` fails, its error is returned (step `write`) and nothing at `path` changes.
pub fn publish(
    path: &Path,
    overwrite: Overwrite,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), PublishError> {
    let mut pending = Pending::new(path)?;
    let written = {
        let mut w = BufWriter::new(pending.file());
        write(&mut w).and_then(|()| w.flush())
    };
    written.map_err(|source| pending.io("write", source))?;
    pending.commit(overwrite)
}

/// Writes `bytes` to `path` (see [`publish`]).
pub fn publish_bytes(path: &Path, bytes: &[u8], overwrite: Overwrite) -> Result<(), PublishError> {
    publish(path, overwrite, |w| w.write_all(bytes))
}

/// A temporary file beside its target, not yet published: for writers that need a path
/// (another program writing by name) or that publish several files together. Dropped without
/// [`Pending::commit`], it removes the temporary file.
#[derive(Debug)]
pub struct Pending {
    tmp: tempfile::NamedTempFile,
    target: PathBuf,
}

impl Pending {
    /// Creates the temporary file for `target` (empty, mode `0666 & !umask`).
    pub fn new(target: &Path) -> Result<Pending, PublishError> {
        let name = match target.file_name() {
            Some(n) => n.to_string_lossy().into_owned(),
            None => {
                return Err(PublishError::NotAFile {
                    path: target.to_path_buf(),
                })
            }
        };
        let suffix = match target.extension() {
            Some(ext) => format!(".tmp.{}", ext.to_string_lossy()),
            None => ".tmp".to_string(),
        };
        let prefix = format!(".{name}.");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(&suffix);
        // tempfile asks for 0600; ask for 0666 instead, which the kernel masks with the
        // umask exactly as for `File::create`.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(Permissions::from_mode(0o666));
        }
        let tmp = builder
            .tempfile_in(dir_of(target))
            .map_err(|source| PublishError::Io {
                path: target.to_path_buf(),
                step: "create a temporary file",
                source,
            })?;
        Ok(Pending {
            tmp,
            target: target.to_path_buf(),
        })
    }

    /// The temporary file's path (to hand to a program that writes by name).
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// The target this will be published as.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The open temporary file, to write into.
    pub fn file(&mut self) -> &mut std::fs::File {
        self.tmp.as_file_mut()
    }

    fn io(&self, step: &'static str, source: io::Error) -> PublishError {
        PublishError::Io {
            path: self.target.clone(),
            step,
            source,
        }
    }

    /// fsyncs the temporary file (reopened by name, so a program that replaced it counts),
    /// moves it onto the target as `overwrite` allows, and fsyncs the directory. On any
    /// error the temporary file is removed.
    pub fn commit(self, overwrite: Overwrite) -> Result<(), PublishError> {
        // Reopening by path syncs what is there now, also when another program wrote it
        // through a new file of that name (ffmpeg does).
        std::fs::File::open(self.tmp.path())
            .and_then(|f| f.sync_all())
            .map_err(|source| self.io("sync the temporary file", source))?;
        let target = self.target;
        let persisted = match overwrite {
            Overwrite::Force => self.tmp.persist(&target),
            // A no-clobber rename where the kernel has one, else a hard link then an unlink
            // of the temporary name: either way the target is created only if free.
            Overwrite::Never => self.tmp.persist_noclobber(&target),
        };
        if let Err(e) = persisted {
            // Dropping `e.file` removes the temporary file.
            let kind = e.error.kind();
            if overwrite == Overwrite::Never && kind == io::ErrorKind::AlreadyExists {
                return Err(PublishError::Exists { path: target });
            }
            return Err(PublishError::Io {
                path: target,
                step: "move the temporary file into place",
                source: e.error,
            });
        }
        // Makes the new name durable; some filesystems cannot fsync a directory, and the
        // file itself is already complete, so that is not an error.
        if let Ok(d) = std::fs::File::open(dir_of(&target)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// The directory a target lives in (`.` for a bare name).
fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

#[cfg(test)]
mod tests;
