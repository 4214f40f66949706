//! What is served: PATH (a file or a directory), and the one rule for turning a request path
//! into a file under it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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

/// A request path that names nothing servable: 404, with a one-line reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal(pub String);

/// The served tree.
#[derive(Debug)]
pub struct Site {
    /// PATH's directory (PATH itself, or a file's parent), canonical.
    root: PathBuf,
    /// PATH's file name, relative to `root`, when PATH is a file.
    file: Option<String>,
    cache_dir: Option<PathBuf>,
    /// Each asset's references, with the stamp of the file they were read from.
    refs: Mutex<HashMap<String, (Stamp, Vec<String>)>>,
}

/// A file's length and modification time: when either changes, what was read from it is stale.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Stamp {
    len: u64,
    modified: Option<std::time::SystemTime>,
}

/// Asset file extensions served and listed.
const ASSET_EXTENSIONS: [&str; 2] = ["gltf", "glb"];

/// Most entries the index walks (deep or huge trees are cut off, not crawled).
const MAX_LISTED: usize = 500;
const MAX_DEPTH: usize = 4;

/// Whether `name` ends in `.gltf` or `.glb` (any case).
pub fn is_asset_name(name: &str) -> bool {
    Path::new(name)
        .extension()
        .and_then(|x| x.to_str())
        .is_some_and(|x| ASSET_EXTENSIONS.contains(&x.to_ascii_lowercase().as_str()))
}

impl Site {
    /// `cache_dir`: where thumbnails are cached (`None`: they are rendered each time).
    pub fn new(path: &Path, cache_dir: Option<&Path>) -> Result<Site, SiteError> {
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
                .filter(|n| is_asset_name(n) && !n.starts_with('.'))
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
            cache_dir: cache_dir.map(Path::to_path_buf),
            refs: Mutex::new(HashMap::new()),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn cache_dir(&self) -> Option<&Path> {
        self.cache_dir.as_deref()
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

    /// The asset a decoded, `/`-separated relative path names (for `/render` and `/thumb`):
    /// a served `.gltf`/`.glb`, nothing else.
    pub fn resolve_asset(&self, rel: &str) -> Result<PathBuf, Refusal> {
        check_name(rel)?;
        if !is_asset_name(rel) {
            return Err(Refusal(format!("{rel}: not a .gltf or .glb asset")));
        }
        if let Some(f) = &self.file {
            if rel != f {
                return Err(Refusal(format!("{rel}: only {f} is served")));
            }
        }
        self.regular_file(rel)
    }

    /// The file a decoded, `/`-separated relative path names under `/files/`: an asset, or
    /// a resource an asset references by relative URI. Every component must be a plain
    /// name that does not start with a dot; the canonical file must be a regular file
    /// inside the root whose path below it has no dot component either (a symlink cannot
    /// lead into `.git`).
    pub fn resolve(&self, rel: &str) -> Result<PathBuf, Refusal> {
        check_name(rel)?;
        if is_asset_name(rel) {
            return self.resolve_asset(rel);
        }
        if !self.referenced().iter().any(|r| r == rel) {
            return Err(Refusal(format!(
                "{rel}: not an asset, nor a resource a served asset references"
            )));
        }
        self.regular_file(rel)
    }

    fn regular_file(&self, rel: &str) -> Result<PathBuf, Refusal> {
        let canon = self
            .root
            .join(rel)
            .canonicalize()
            .map_err(|_| Refusal(format!("{rel}: no such file")))?;
        let inside = canon
            .strip_prefix(&self.root)
            .ok()
            .and_then(|p| p.to_str())
            .map(|p| p.replace('\\', "/"));
        match inside {
            Some(p) if check_name(&p).is_ok() && canon.is_file() => Ok(canon),
            Some(_) => Err(Refusal(format!("{rel}: not a servable file"))),
            None => Err(Refusal(format!(
                "{rel}: leads outside the served directory"
            ))),
        }
    }

    /// Every resource the served assets reference (relative to the root), from the cache of
    /// each asset's references while the asset is unchanged.
    pub fn referenced(&self) -> Vec<String> {
        let assets = self.assets();
        let mut refs = self.refs.lock().unwrap_or_else(|p| p.into_inner());
        refs.retain(|k, _| assets.contains(k));
        let mut out = Vec::new();
        for a in &assets {
            let path = self.root.join(a);
            let Ok(m) = std::fs::metadata(&path) else {
                continue;
            };
            let s = Stamp {
                len: m.len(),
                modified: m.modified().ok(),
            };
            let fresh = refs.get(a).is_some_and(|(old, _)| *old == s);
            if !fresh {
                refs.insert(a.clone(), (s, crate::refs::referenced(&path, a)));
            }
            out.extend(refs[a].1.iter().cloned());
        }
        out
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
            // Left out, as `resolve` refuses them: links out of the root or into a dot-directory.
            let inside = canon
                .strip_prefix(&self.root)
                .ok()
                .and_then(|p| p.to_str())
                .map(|p| p.replace('\\', "/"));
            if inside.is_none_or(|p| check_name(&p).is_err()) {
                continue;
            }
            if canon.is_dir() {
                if depth + 1 < MAX_DEPTH {
                    self.walk(&child, depth + 1, out);
                }
            } else if canon.is_file() && is_asset_name(&name) {
                out.push(child_str);
            }
        }
    }
}

/// Refuses a relative path unless every component is a plain name: not empty, not
/// starting with a dot (`.`, `..`, `.git`, `.env`), no backslash or control character.
fn check_name(rel: &str) -> Result<(), Refusal> {
    if rel.is_empty() {
        return Err(Refusal("empty path".into()));
    }
    for part in rel.split('/') {
        if part.is_empty() || part.starts_with('.') {
            return Err(Refusal(format!(
                "{rel:?}: empty and dot-prefixed path components are not served"
            )));
        }
        if part.contains('\\') || part.chars().any(char::is_control) {
            return Err(Refusal(format!(
                "{rel:?}: backslashes and control characters are not allowed"
            )));
        }
    }
    Ok(())
}

/// The viewer page showing the asset at `rel`.
pub fn viewer_path(rel: &str) -> String {
    format!(
        "/viewer/index.html?src={}",
        crate::routes::encode(&format!("/files/{rel}"))
    )
}
