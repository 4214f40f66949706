//! What is served: PATH (a file or a directory), and the one rule for turning a request path
//! into a file under it.

use std::path::{Path, PathBuf};

/// Why PATH cannot be served.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SiteError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not a file or directory", path.display())]
    NotServable { path: PathBuf },
}

/// A request path that names nothing servable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// Malformed or escaping (`..`, an encoded separator, a symlink out of PATH): 400/403.
    Forbidden(String),
    /// Inside PATH but absent or not a regular file: 404.
    NotFound(String),
}

/// The served tree.
#[derive(Debug)]
pub struct Site {
    /// PATH's directory (PATH itself, or a file's parent), canonical.
    root: PathBuf,
    /// PATH's file name, relative to `root`, when PATH is a file.
    file: Option<String>,
    cache_dir: PathBuf,
}

/// Asset file extensions the index lists.
const ASSET_EXTENSIONS: [&str; 2] = ["gltf", "glb"];

/// Most entries the index walks (deep or huge trees are cut off, not crawled).
const MAX_LISTED: usize = 500;
const MAX_DEPTH: usize = 4;

impl Site {
    pub fn new(path: &Path, cache_dir: &Path) -> Result<Site, SiteError> {
        let canon = path.canonicalize().map_err(|source| SiteError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let (root, file) = if canon.is_dir() {
            (canon, None)
        } else if canon.is_file() {
            let name = canon
                .file_name()
                .and_then(|n| n.to_str())
                .map(str::to_string)
                .ok_or_else(|| SiteError::NotServable {
                    path: path.to_path_buf(),
                })?;
            let parent = canon.parent().unwrap_or(Path::new("/")).to_path_buf();
            (parent, Some(name))
        } else {
            return Err(SiteError::NotServable {
                path: path.to_path_buf(),
            });
        };
        Ok(Site {
            root,
            file,
            cache_dir: cache_dir.to_path_buf(),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn cache_dir(&self) -> &Path {
        &self.cache_dir
    }

    /// The single file served, when PATH is a file.
    pub fn single_file(&self) -> Option<&str> {
        self.file.as_deref()
    }

    /// Where `/` sends a browser.
    pub fn start_path(&self) -> String {
        match &self.file {
            Some(f) => viewer_path(f),
            None => "/".into(),
        }
    }

    /// The file a decoded, `/`-separated relative path names: every component a plain name
    /// (no `..`, `.`, empty, backslash or NUL), the canonical result a regular file inside
    /// the root. In single-file mode only that file is served.
    pub fn resolve(&self, rel: &str) -> Result<PathBuf, Refusal> {
        if rel.is_empty() {
            return Err(Refusal::NotFound("empty path".into()));
        }
        for part in rel.split('/') {
            if part.is_empty() || part == "." || part == ".." {
                return Err(Refusal::Forbidden(format!(
                    "{rel:?}: path components must be plain names"
                )));
            }
            if part.contains(['\\', '\0']) || part.chars().any(char::is_control) {
                return Err(Refusal::Forbidden(format!(
                    "{rel:?}: backslashes and control characters are not allowed"
                )));
            }
        }
        if let Some(f) = &self.file {
            if rel != f {
                return Err(Refusal::NotFound(format!("{rel}: only {f} is served")));
            }
        }
        let joined = self.root.join(rel);
        let canon = joined
            .canonicalize()
            .map_err(|_| Refusal::NotFound(format!("{rel}: no such file")))?;
        if !canon.starts_with(&self.root) {
            return Err(Refusal::Forbidden(format!(
                "{rel}: leads outside the served directory"
            )));
        }
        if !canon.is_file() {
            return Err(Refusal::NotFound(format!("{rel}: not a file")));
        }
        Ok(canon)
    }

    /// The assets served (relative paths, sorted): the one file, or the .gltf/.glb files of
    /// the directory tree (symlinks that leave it are left out).
    pub fn assets(&self) -> Vec<String> {
        if let Some(f) = &self.file {
            return vec![f.clone()];
        }
        let mut out = Vec::new();
        self.walk(Path::new(""), 0, &mut out);
        out.sort();
        out
    }

    fn walk(&self, rel: &Path, depth: usize, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(self.root.join(rel)) else {
            return;
        };
        let mut entries: Vec<_> = entries.flatten().collect();
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            if out.len() >= MAX_LISTED {
                return;
            }
            let Some(name) = e.file_name().to_str().map(str::to_string) else {
                continue;
            };
            if name.starts_with('.') {
                continue;
            }
            let child = rel.join(&name);
            let Some(child_str) = child.to_str().map(|s| s.replace('\\', "/")) else {
                continue;
            };
            let Ok(canon) = self.root.join(&child).canonicalize() else {
                continue;
            };
            if !canon.starts_with(&self.root) {
                continue;
            }
            if canon.is_dir() {
                if depth + 1 < MAX_DEPTH {
                    self.walk(&child, depth + 1, out);
                }
            } else if canon.is_file()
                && Path::new(&name)
                    .extension()
                    .and_then(|x| x.to_str())
                    .is_some_and(|x| ASSET_EXTENSIONS.contains(&x.to_ascii_lowercase().as_str()))
            {
                out.push(child_str);
            }
        }
    }
}

/// The viewer page showing the asset at `rel`.
pub fn viewer_path(rel: &str) -> String {
    format!(
        "/viewer/index.html?src={}",
        crate::routes::encode(&format!("/files/{rel}"))
    )
}
