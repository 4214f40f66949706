//! The source half of `cargo xtask tidy`: rules a front end (CLI, viewer, Python, web
//! server) must keep in its Rust sources, which the manifests (tidy.rs) cannot show.
//! - No backend path: naming a backend crate directly (`nerf_asset_cpu::Cpu`) or through the
//!   facade (`nerf_asset::wgpu::Wgpu`, `use nerf_asset::{cpu, ...}`) walks around the engine.
//! - No backend type: the facade's runtime enums (`AnyBackend`, `AnyModel`) are for generic
//!   code below the front ends (tools, tests); a front end holds an `Engine` or a `Scene`.
//! - No direct write: every output goes through the one publish API (`nerf_asset_publish`,
//!   atomic and no-clobber), never `std::fs::write`, `File::create` or `OpenOptions` in a
//!   front end's library or binary code (its `#[cfg(test)]` module and `tests/` may set up
//!   files as they like).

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

/// The facade's backend enums a front end may not name.
const BACKEND_TYPES: &[&str] = &["AnyBackend", "AnyModel"];

/// Ways of writing a file around the publish API.
const DIRECT_WRITES: &[&str] = &["fs::write", "File::create", "OpenOptions"];

/// Which rule a source line breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Rule {
    BackendPath,
    BackendType,
    DirectWrite,
}

/// One rule broken in a front end's source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceViolation {
    pub file: PathBuf,
    pub line: usize,
    pub rule: Rule,
    /// What the line names (`nerf_asset::cpu`, `AnyBackend`, `fs::write`).
    pub path: String,
}

impl fmt::Display for SourceViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (file, line, path) = (self.file.display(), self.line, &self.path);
        match self.rule {
            Rule::BackendPath => write!(
                f,
                "{file}:{line}: names the backend path `{path}`: front ends use the engine in \
                 the facade (nerf-asset: Engine, Scene, FrameBuffer) and never a backend \
                 (ARCHITECTURE.md, front ends on one engine)"
            ),
            Rule::BackendType => write!(
                f,
                "{file}:{line}: names the backend type `{path}`: front ends hold an Engine, a \
                 Scene or a SharedScene and leave backend dispatch to the facade and the tools"
            ),
            Rule::DirectWrite => write!(
                f,
                "{file}:{line}: writes a file with `{path}`: outputs go through the one publish \
                 API (nerf_asset_publish::{{publish, publish_bytes, Pending}}), atomic and \
                 no-clobber unless forced"
            ),
        }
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

/// `text` with line comments (docs included: they may mention anything) blanked, lines kept.
fn code_of(text: &str) -> String {
    text.lines()
        .map(|l| l.find("//").map_or(l, |i| &l[..i]))
        .collect::<Vec<_>>()
        .join("\n")
}

fn line_of(code: &str, at: usize) -> usize {
    code[..at].matches('\n').count() + 1
}

/// The backend paths and types `text` (one Rust source file) names, as (1-based line, rule,
/// name).
pub fn check_source(text: &str) -> Vec<(usize, Rule, String)> {
    let code = code_of(text);
    let mut found = Vec::new();
    for (at, _) in code.match_indices("nerf_asset") {
        if code[..at].ends_with(is_ident) {
            continue;
        }
        let line = line_of(&code, at);
        let rest = &code[at + "nerf_asset".len()..];
        // A backend crate by name: nerf_asset_cpu, nerf_asset_wgpu.
        if let Some(tail) = rest.strip_prefix('_') {
            if let Some(b) = BACKENDS.iter().find(|b| starts_with_word(tail, b)) {
                found.push((line, Rule::BackendPath, format!("nerf_asset_{b}")));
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
                found.push((line, Rule::BackendPath, format!("nerf_asset::{b}")));
            }
        }
    }
    for ty in BACKEND_TYPES {
        for (at, _) in code.match_indices(ty) {
            if !code[..at].ends_with(is_ident) && starts_with_word(&code[at..], ty) {
                found.push((line_of(&code, at), Rule::BackendType, ty.to_string()));
            }
        }
    }
    found.sort();
    found
}

/// The direct file writes in `text` before its `#[cfg(test)]` module, as (1-based line,
/// what).
pub fn check_writes(text: &str) -> Vec<(usize, String)> {
    let code = code_of(text);
    let end = code.find("#[cfg(test)]").unwrap_or(code.len());
    let code = &code[..end];
    let mut found = Vec::new();
    for w in DIRECT_WRITES {
        for (at, _) in code.match_indices(w) {
            if !code[..at].ends_with(is_ident) && starts_with_word(&code[at..], w) {
                found.push((line_of(code, at), w.to_string()));
            }
        }
    }
    found.sort();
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

/// Whether `file` (under a front end's directory `dir`) is test code, where files may be
/// written freely: its integration tests and benches.
fn is_test_file(dir: &Path, file: &Path) -> bool {
    let rel = file.strip_prefix(dir).unwrap_or(file);
    rel.starts_with("tests") || rel.starts_with("benches")
}

/// The rules broken in the front ends' sources under `root`.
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
            let rel = file.strip_prefix(root).unwrap_or(&file).to_path_buf();
            let writes = if is_test_file(&dir, &file) {
                Vec::new()
            } else {
                check_writes(&text)
            };
            let writes = writes.into_iter().map(|(l, w)| (l, Rule::DirectWrite, w));
            for (line, rule, path) in check_source(&text).into_iter().chain(writes) {
                violations.push(SourceViolation {
                    file: rel.clone(),
                    line,
                    rule,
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

    fn names(found: Vec<(usize, Rule, String)>) -> Vec<(usize, String)> {
        found.into_iter().map(|(l, _, p)| (l, p)).collect()
    }

    #[test]
    fn backend_paths_through_the_facade_are_found() {
        let src = "use nerf_asset::cpu::Cpu;\n\
                   use nerf_asset::{Engine, wgpu::Wgpu};\n\
                   fn f() -> nerf_asset :: wgpu::Wgpu { todo!() }\n\
                   use nerf_asset_cpu::CpuModel;\n\
                   use nerf_asset::{\n    Scene,\n    cpu,\n};\n";
        assert_eq!(
            names(check_source(src)),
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
    fn backend_types_are_found() {
        let src = "use nerf_asset::{AnyBackend, Engine};\n\
                   fn f(b: &nerf_asset::AnyModel) {}\n\
                   struct MyAnyBackend; // AnyBackend in prose\n\
                   let x = AnyBackendLike;\n";
        assert_eq!(
            check_source(src),
            vec![
                (1, Rule::BackendType, "AnyBackend".to_string()),
                (2, Rule::BackendType, "AnyModel".to_string()),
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
        assert_eq!(check_source(src), Vec::new());
    }

    #[test]
    fn direct_writes_outside_tests_are_found() {
        let src = "fn save(p: &Path) {\n\
                   std::fs::write(p, b\"x\").unwrap();\n\
                   let f = File::create(p);\n\
                   // fs::write in prose\n\
                   let o = std::fs::OpenOptions::new();\n\
                   nerf_asset_publish::publish_bytes(p, b\"x\", Overwrite::Never);\n\
                   my_fs::write_all(p);\n\
                   }\n\
                   #[cfg(test)]\n\
                   mod tests { fn setup() { std::fs::write(\"a\", \"b\").unwrap(); } }\n";
        assert_eq!(
            check_writes(src),
            vec![
                (2, "fs::write".to_string()),
                (3, "File::create".to_string()),
                (5, "OpenOptions".to_string()),
            ]
        );
    }

    /// Violations planted in a front end's file tree are reported with their file and line;
    /// its integration tests may write files.
    #[test]
    fn a_planted_violation_is_caught() {
        let root = std::env::temp_dir().join(format!("xtask-tidy-{}", std::process::id()));
        let src = root.join("crates/nerf-asset-py/src/engines");
        let tests = root.join("crates/nerf-asset-view/tests");
        std::fs::create_dir_all(&src).unwrap();
        std::fs::create_dir_all(&tests).unwrap();
        std::fs::write(src.join("ok.rs"), "use nerf_asset::Engine;\n").unwrap();
        std::fs::write(
            src.join("bad.rs"),
            "use nerf_asset::Engine;\nuse nerf_asset::{BackendKind, cpu::Cpu};\n\
             fn f(b: &nerf_asset::AnyBackend) {}\nfn g() { std::fs::write(\"o.png\", []); }\n",
        )
        .unwrap();
        std::fs::write(
            tests.join("setup.rs"),
            "fn s() { std::fs::write(\"a\", []); }\n",
        )
        .unwrap();
        let found = check_tree(&root).unwrap();
        std::fs::remove_dir_all(&root).unwrap();
        let bad = PathBuf::from("crates/nerf-asset-py/src/engines/bad.rs");
        let at = |line, rule, path: &str| SourceViolation {
            file: bad.clone(),
            line,
            rule,
            path: path.into(),
        };
        assert_eq!(
            found,
            vec![
                at(2, Rule::BackendPath, "nerf_asset::cpu"),
                at(3, Rule::BackendType, "AnyBackend"),
                at(4, Rule::DirectWrite, "fs::write"),
            ]
        );
        assert!(found[0].to_string().contains("bad.rs:2"), "{}", found[0]);
        assert!(found[2].to_string().contains("publish API"), "{}", found[2]);
    }

    /// The real front ends keep every rule.
    #[test]
    fn workspace_front_ends_keep_the_source_rules() {
        let found = check_tree(&crate::root()).unwrap();
        let lines: Vec<String> = found.iter().map(|v| v.to_string()).collect();
        assert!(found.is_empty(), "{}", lines.join("\n"));
    }
}
