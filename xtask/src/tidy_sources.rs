//! The source half of `cargo xtask tidy`: a front end (CLI, viewer, Python, web server) that
//! names a backend crate's path in its Rust sources, directly (`nerf_asset_cpu::Cpu`) or
//! through the facade (`nerf_asset::wgpu::Wgpu`, `use nerf_asset::{cpu, ...}`), walks around
//! the engine. The manifests (tidy.rs) catch a dependency; this catches a path, which a
//! facade re-export would otherwise let through.

use std::fmt;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// The front ends' crate directories, relative to the workspace root.
pub const FRONT_ENDS: &[&str] = &[
    "crates/nerf-asset-cli",
    "crates/nerf-asset-view",
    "crates/nerf-asset-py",
    "crates/nerf-asset-web",
];

/// The backend modules a front end may not reach through the facade.
const BACKENDS: &[&str] = &["cpu", "wgpu"];

/// One backend path named in a front end's source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceViolation {
    pub file: PathBuf,
    pub line: usize,
    pub path: String,
}

impl fmt::Display for SourceViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}: names the backend path `{}`: front ends use the engine in the facade \
             (nerf-asset: Engine, Scene, FrameBuffer) and never a backend (ARCHITECTURE.md, \
             front ends on one engine)",
            self.file.display(),
            self.line,
            self.path
        )
    }
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Whether `text` starts with identifier `word` (not a longer identifier).
fn starts_with_word(text: &str, word: &str) -> bool {
    text.strip_prefix(word)
        .is_some_and(|rest| !rest.starts_with(is_ident))
}

/// The backend paths `text` (one Rust source file) names, as (1-based line, path).
pub fn check_source(text: &str) -> Vec<(usize, String)> {
    // Line comments (docs included) may mention anything; strip them, keep the lines.
    let code: String = text
        .lines()
        .map(|l| l.find("//").map_or(l, |i| &l[..i]))
        .collect::<Vec<_>>()
        .join("\n");
    let line_of = |at: usize| code[..at].matches('\n').count() + 1;
    let mut found = Vec::new();
    for (at, _) in code.match_indices("nerf_asset") {
        if code[..at].ends_with(is_ident) {
            continue;
        }
        let rest = &code[at + "nerf_asset".len()..];
        // A backend crate by name: nerf_asset_cpu, nerf_asset_wgpu.
        if let Some(tail) = rest.strip_prefix('_') {
            if let Some(b) = BACKENDS.iter().find(|b| starts_with_word(tail, b)) {
                found.push((line_of(at), format!("nerf_asset_{b}")));
            }
            continue;
        }
        let Some(after) = rest.trim_start().strip_prefix("::") else {
            continue;
        };
        let after = after.trim_start();
        // nerf_asset::cpu..., or a group: nerf_asset::{Engine, wgpu::Wgpu}.
        let items: Vec<&str> = match after.strip_prefix('{') {
            Some(group) => {
                let end = group.find('}').unwrap_or(group.len());
                group[..end].split(',').map(str::trim_start).collect()
            }
            None => vec![after],
        };
        for item in items {
            if let Some(b) = BACKENDS.iter().find(|b| starts_with_word(item, b)) {
                found.push((line_of(at), format!("nerf_asset::{b}")));
            }
        }
    }
    found
}

/// Every `.rs` file under `dir`, sorted (skipping build output).
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .collect::<Result<_, _>>()
        .with_context(|| format!("reading {}", dir.display()))?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let path = e.path();
        let name = e.file_name();
        if path.is_dir() {
            if name != "target" && !name.to_string_lossy().starts_with('.') {
                rust_files(&path, out)?;
            }
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
    Ok(())
}

/// The backend paths named in the front ends' sources under `root`.
pub fn check_tree(root: &Path) -> Result<Vec<SourceViolation>> {
    let mut violations = Vec::new();
    for fe in FRONT_ENDS {
        let dir = root.join(fe);
        if !dir.is_dir() {
            continue;
        }
        let mut files = Vec::new();
        rust_files(&dir, &mut files)?;
        for file in files {
            let text = std::fs::read_to_string(&file)
                .with_context(|| format!("reading {}", file.display()))?;
            for (line, path) in check_source(&text) {
                violations.push(SourceViolation {
                    file: file.strip_prefix(root).unwrap_or(&file).to_path_buf(),
                    line,
                    path,
                });
            }
        }
    }
    Ok(violations)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backend_paths_through_the_facade_are_found() {
        let src = "use nerf_asset::cpu::Cpu;\n\
                   use nerf_asset::{Engine, wgpu::Wgpu};\n\
                   fn f() -> nerf_asset :: wgpu::Wgpu { todo!() }\n\
                   use nerf_asset_cpu::CpuModel;\n\
                   use nerf_asset::{\n    Scene,\n    cpu,\n};\n";
        assert_eq!(
            check_source(src),
            vec![
                (1, "nerf_asset::cpu".to_string()),
                (2, "nerf_asset::wgpu".to_string()),
                (3, "nerf_asset::wgpu".to_string()),
                (4, "nerf_asset_cpu".to_string()),
                (5, "nerf_asset::cpu".to_string()),
            ]
        );
    }

    #[test]
    fn the_facade_itself_and_comments_pass() {
        let src = "//! Uses nerf_asset::wgpu only in prose.\n\
                   use nerf_asset::{Engine, FrameBuffer, cpus, wgpu_like};\n\
                   use nerf_asset_tools::bake; // not nerf_asset_cpu\n\
                   let e = nerf_asset::Engine::cpu_threads(2);\n\
                   let w = my_nerf_asset::cpu::X;\n";
        assert_eq!(check_source(src), Vec::<(usize, String)>::new());
    }

    /// A violation planted in a front end's file tree is reported with its file and line.
    #[test]
    fn a_planted_violation_is_caught() {
        let root = std::env::temp_dir().join(format!("xtask-tidy-{}", std::process::id()));
        let src = root.join("crates/nerf-asset-py/src/engines");
        std::fs::create_dir_all(&src).unwrap();
        std::fs::write(src.join("ok.rs"), "use nerf_asset::Engine;\n").unwrap();
        std::fs::write(
            src.join("bad.rs"),
            "use nerf_asset::Engine;\nuse nerf_asset::{BackendKind, cpu::Cpu};\n",
        )
        .unwrap();
        let found = check_tree(&root).unwrap();
        std::fs::remove_dir_all(&root).unwrap();
        assert_eq!(
            found,
            vec![SourceViolation {
                file: "crates/nerf-asset-py/src/engines/bad.rs".into(),
                line: 2,
                path: "nerf_asset::cpu".into(),
            }]
        );
        assert!(found[0].to_string().contains("bad.rs:2"), "{}", found[0]);
    }

    /// The real front ends name no backend path.
    #[test]
    fn workspace_front_ends_name_no_backend_path() {
        let found = check_tree(&crate::root()).unwrap();
        let lines: Vec<String> = found.iter().map(|v| v.to_string()).collect();
        assert!(found.is_empty(), "{}", lines.join("\n"));
    }
}
