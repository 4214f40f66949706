//! `cargo xtask gen-fixtures [--check] [--full]`: the committed fixtures, generated
//! deterministically (same bytes on every run and machine).
//!
//! `fixtures/valid/`: small valid assets (made by `nerf_asset_tools::synth`, the trainer
//! `nerf_asset_fit` and the format writer); `fixtures/invalid/`: one file per failure class;
//! `fixtures/demo/`: the asset README's first command renders. Each directory has a
//! MANIFEST.json saying how every file was made (and, for invalid files, the expected code and
//! JSON path).
//! `--check` regenerates in memory and lists what differs; `--full` also writes a full-size
//! asset under `target/fixtures-full/` (never committed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct Args {
    /// Exit 1 listing stale, missing or extra files instead of writing.
    #[arg(long)]
    pub check: bool,
    /// Also write a full-size asset under target/fixtures-full/.
    #[arg(long)]
    pub full: bool,
}

/// The directories this task owns completely (extra files in them are stale).
const OWNED_DIRS: [&str; 3] = ["fixtures/valid", "fixtures/invalid", "fixtures/demo"];

/// Every generated file: path relative to the workspace root -> bytes.
pub type Files = BTreeMap<PathBuf, Vec<u8>>;

/// Generates every committed fixture in memory.
pub fn generate() -> Result<Files> {
    let mut files = Files::new();
    crate::gen_fixtures::valid::add(&mut files)?;
    crate::gen_fixtures::valid::add_demo(&mut files)?;
    crate::gen_fixtures::invalid::add(&mut files)?;
    Ok(files)
}

mod fitted;
mod invalid;
mod valid;

/// The differences between `files` and what is on disk under `root`, one line each.
pub fn stale(root: &Path, files: &Files) -> Result<Vec<String>> {
    let mut out = Vec::new();
    for (rel, bytes) in files {
        match std::fs::read(root.join(rel)) {
            Ok(disk) if &disk == bytes => {}
            Ok(_) => out.push(format!("{} differs", rel.display())),
            Err(_) => out.push(format!("{} is missing", rel.display())),
        }
    }
    for dir in OWNED_DIRS {
        for rel in list(root, Path::new(dir))? {
            if !files.contains_key(&rel) {
                out.push(format!("{} is not generated (remove it)", rel.display()));
            }
        }
    }
    Ok(out)
}

/// Files under `root/dir`, relative to `root`, recursively.
fn list(root: &Path, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let abs = root.join(dir);
    let Ok(entries) = std::fs::read_dir(&abs) else {
        return Ok(out);
    };
    for e in entries {
        let e = e.with_context(|| format!("reading {}", abs.display()))?;
        let rel = dir.join(e.file_name());
        if e.file_type()?.is_dir() {
            out.extend(list(root, &rel)?);
        } else {
            out.push(rel);
        }
    }
    Ok(out)
}

/// `--check` as a function: prints the stale files and returns whether everything is fresh.
pub fn check(root: &Path) -> Result<bool> {
    let problems = stale(root, &generate()?)?;
    for p in &problems {
        println!("stale fixture: {p}");
    }
    if !problems.is_empty() {
        println!("run `cargo xtask gen-fixtures` and commit");
    }
    Ok(problems.is_empty())
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let root = crate::root();
    if args.full {
        valid::write_full(&root)?;
    }
    if args.check {
        return Ok(if check(&root)? {
            println!("fixtures are up to date");
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        });
    }
    let files = generate()?;
    for dir in OWNED_DIRS {
        for rel in list(&root, Path::new(dir))? {
            if !files.contains_key(&rel) {
                std::fs::remove_file(root.join(&rel))
                    .with_context(|| format!("removing {}", rel.display()))?;
                println!("removed {}", rel.display());
            }
        }
    }
    let mut written = 0;
    for (rel, bytes) in &files {
        let abs = root.join(rel);
        if std::fs::read(&abs).ok().as_ref() == Some(bytes) {
            continue;
        }
        if let Some(parent) = abs.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        std::fs::write(&abs, bytes).with_context(|| format!("writing {}", abs.display()))?;
        println!("wrote {} ({} bytes)", rel.display(), bytes.len());
        written += 1;
    }
    println!(
        "{} fixtures, {written} written, {} unchanged",
        files.len(),
        files.len() - written
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    /// The committed fixtures are exactly what the generator produces today.
    #[test]
    fn committed_fixtures_are_fresh() {
        let root = crate::root();
        let files = super::generate().expect("fixtures generate");
        let stale = super::stale(&root, &files).expect("fixtures compare");
        assert!(
            stale.is_empty(),
            "stale fixtures:\n  {}\nrun `cargo xtask gen-fixtures` and commit",
            stale.join("\n  ")
        );
    }

    #[test]
    fn generation_is_deterministic() {
        assert_eq!(super::generate().unwrap(), super::generate().unwrap());
    }
}
