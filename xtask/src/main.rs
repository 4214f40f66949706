//! `cargo xtask`: project automation, thin, one module per task.
//!
//! - `gen-fixtures [--check] [--full]`: the committed fixtures under `fixtures/` (deterministic);
//! - `compare [--fixtures DIR] [--out DIR] [--backend-a cpu --backend-b wgpu]`: the stage-by-stage
//!   backend comparison, run through the CLI's `compare` command;
//! - `test`: the README test command (prerequisites, fixture check, workspace tests, compare,
//!   the viewer under Xvfb);
//! - `fuzz --seconds N [--target T]`: each cargo-fuzz target for N seconds, seeded from fixtures/;
//! - `python`: the Python stage of `test` alone (venv under target/py, wheel, pytest, Ray);
//! - `web [--check]`: `web/gen/`, the browser page's WGSL, layouts and codes from the Rust crates;
//! - `view-test`: the viewer stage of `test` alone;
//! - `tidy`: the crate layering of ARCHITECTURE.md, read from every Cargo.toml, and no
//!   backend path named in a front end's sources (both also tests);
//!
//! Heavy lifting lives in `nerf-asset-tools` (synthetic assets) and the CLI; the xtask only
//! drives them.

mod browser;
mod compare;
mod fuzz;
mod gen_fixtures;
mod python;
mod test;
mod test_log;
mod tidy;
mod tidy_sources;
mod view_test;
mod web;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "cargo xtask", about = "nerf-asset project automation")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Regenerate the committed fixtures under fixtures/ (deterministic).
    GenFixtures(gen_fixtures::Args),
    /// Every fixture through two backends, stage by stage (exit 1 on any failure).
    Compare(compare::Args),
    /// Everything CI runs: prerequisites, fixture check, workspace tests, backend comparison.
    Test(test::Args),
    /// The Python bindings' stage of `test` alone: venv, wheel, pytest suite, Ray example.
    Python,
    /// Each cargo-fuzz target for N seconds (nightly), corpus seeded from fixtures/.
    Fuzz(fuzz::Args),
    /// The crate layering of ARCHITECTURE.md, checked on every workspace Cargo.toml.
    Tidy(tidy::Args),
    /// web/gen/: the WGSL, uniform layouts and enum codes the browser page imports.
    Web(web::Args),
    /// Only the viewer stage of `test`: `nerf-asset view --script` under Xvfb.
    ViewTest,
    /// Only the browser stage of `test`: the page in headless Chromium (Playwright).
    BrowserTest,
}

/// The workspace root (the xtask lives one level below it).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask has a parent directory")
        .to_path_buf()
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.task {
        Task::GenFixtures(a) => gen_fixtures::run(&a),
        Task::Compare(a) => compare::run(&a),
        Task::Test(a) => test::run(&a),
        Task::Fuzz(a) => fuzz::run(&a),
        Task::Tidy(a) => tidy::run(&a),
        Task::Python => {
            let (ok, note) = python::stage(&root(), compare::tested_cli());
            println!("xtask python: {} {note}", if ok { "ok" } else { "FAILED" });
            Ok(if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Task::Web(a) => web::run(&a),
        Task::ViewTest => view_test::task(),
        Task::BrowserTest => {
            match compare::tested_cli().and_then(|cli| browser::run(&root(), &cli)) {
                Ok(note) => {
                    println!("xtask browser-test: ok {note}");
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => Err(e),
            }
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("xtask: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
