//! `cargo xtask compare`: the CPU-vs-GPU differential report over the committed fixtures.
//!
//! Thin on purpose: it builds (or finds) the `nerf-asset` binary and runs its `compare`
//! command, so the wgpu code is compiled once, into the CLI, never into the xtask. The CLI
//! prints the table, writes `report.json` and the heatmaps, and exits 1 on any failure.
//! Without an adapter the run is skipped with one loud line, unless `NERF_ASSET_REQUIRE_GPU=1`
//! (CI), where that is a failure.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use anyhow::{bail, Context, Result};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// Folder of fixtures (default: fixtures/valid).
    #[arg(long, value_name = "DIR")]
    pub fixtures: Option<PathBuf>,
    /// Folder for report.json and the heatmap PNGs (default: target/compare).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Reference backend: cpu, wgpu or auto.
    #[arg(long, default_value = "cpu")]
    pub backend_a: String,
    /// Backend checked against it.
    #[arg(long, default_value = "wgpu")]
    pub backend_b: String,
    /// Render size per fixture.
    #[arg(long, default_value_t = 64)]
    pub width: u32,
    #[arg(long, default_value_t = 64)]
    pub height: u32,
    /// Build the CLI with the release profile (default: the test profile `cargo test` uses,
    /// so after the workspace tests nothing is rebuilt).
    #[arg(long)]
    pub release: bool,
}

/// How a comparison ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    Passed,
    /// Some stage failed (the CLI printed which).
    Failed,
    /// Could not run: no adapter where one is required, or the CLI could not run (exit 2).
    Error(String),
    /// No adapter and none required.
    Skipped(String),
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let bin = build_cli(args.release)?;
    Ok(match compare(&bin, args)? {
        Outcome::Passed => ExitCode::SUCCESS,
        Outcome::Skipped(why) => {
            println!("xtask compare: SKIPPED: {why}");
            ExitCode::SUCCESS
        }
        Outcome::Failed => ExitCode::from(1),
        Outcome::Error(why) => {
            eprintln!("xtask compare: error: {why}");
            ExitCode::from(1)
        }
    })
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string())
}

/// Builds the `nerf-asset` binary and returns its path.
pub fn build_cli(release: bool) -> Result<PathBuf> {
    let profile = if release { "release" } else { "test" };
    println!("xtask compare: building nerf-asset ({profile} profile)");
    let mut cmd = Command::new(cargo());
    cmd.current_dir(crate::root()).args([
        "build",
        "--profile",
        profile,
        "-p",
        "nerf-asset-cli",
        "--bin",
        "nerf-asset",
    ]);
    binary_from(cmd)
}

/// The `nerf-asset` binary `cargo test --workspace` built (building it if needed).
pub fn tested_cli() -> Result<PathBuf> {
    let mut cmd = Command::new(cargo());
    cmd.current_dir(crate::root())
        .args(["test", "--workspace", "--no-run"]);
    binary_from(cmd)
}

/// Runs a cargo build command with JSON messages and picks the `nerf-asset` executable.
fn binary_from(mut cmd: Command) -> Result<PathBuf> {
    let mut child = cmd
        .arg("--message-format=json-render-diagnostics")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("could not start cargo")?;
    let mut exe = None;
    if let Some(out) = child.stdout.take() {
        for line in BufReader::new(out).lines() {
            let line = line.context("reading cargo output")?;
            let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) else {
                continue;
            };
            // `cargo test` also builds the binary's unit-test harness under the same target
            // name: take the real binary only.
            if v["reason"] == "compiler-artifact"
                && v["target"]["name"] == "nerf-asset"
                && v["profile"]["test"] == false
            {
                if let Some(p) = v["executable"].as_str() {
                    exe = Some(PathBuf::from(p));
                }
            }
        }
    }
    if !child.wait().context("waiting for cargo")?.success() {
        bail!("building the nerf-asset binary failed");
    }
    exe.context("cargo built no nerf-asset executable")
}

fn required() -> bool {
    std::env::var("NERF_ASSET_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// Number of adapters `nerf-asset adapters --json` lists.
fn adapter_count(bin: &Path) -> Result<usize> {
    let out = Command::new(bin)
        .args(["adapters", "--json"])
        .stderr(Stdio::null())
        .output()
        .with_context(|| format!("running {} adapters", bin.display()))?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .with_context(|| format!("{} adapters --json: not JSON", bin.display()))?;
    Ok(v["adapters"].as_array().map_or(0, |a| a.len()))
}

/// Runs `nerf-asset compare` over the fixtures; stdout and stderr go straight through.
pub fn compare(bin: &Path, args: &Args) -> Result<Outcome> {
    let root = crate::root();
    let fixtures = args
        .fixtures
        .clone()
        .unwrap_or_else(|| root.join("fixtures/valid"));
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| target_dir().join("compare"));
    let wants_gpu = [&args.backend_a, &args.backend_b]
        .iter()
        .any(|b| b.eq_ignore_ascii_case("wgpu"));
    if wants_gpu && adapter_count(bin)? == 0 {
        let why =
            "NO GPU ADAPTER for --backend wgpu (install Mesa's lavapipe: mesa-vulkan-drivers)";
        return Ok(if required() {
            Outcome::Error(format!(
                "{why}; NERF_ASSET_REQUIRE_GPU=1 makes this a failure"
            ))
        } else {
            Outcome::Skipped(why.into())
        });
    }
    println!(
        "xtask compare: {} vs {} over {} at {}x{}, report in {}",
        args.backend_a,
        args.backend_b,
        fixtures.display(),
        args.width,
        args.height,
        out.display()
    );
    let status = Command::new(bin)
        .arg("compare")
        .arg(&fixtures)
        .arg("--out")
        .arg(&out)
        .args([
            "--backend-a",
            &args.backend_a,
            "--backend-b",
            &args.backend_b,
        ])
        .args(["--width", &args.width.to_string()])
        .args(["--height", &args.height.to_string()])
        .status()
        .with_context(|| format!("running {} compare", bin.display()))?;
    Ok(match status.code() {
        Some(0) => Outcome::Passed,
        Some(1) => Outcome::Failed,
        other => Outcome::Error(format!(
            "nerf-asset compare could not run (exit {})",
            other.map_or("by signal".to_string(), |c| c.to_string())
        )),
    })
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| crate::root().join("target"))
}

impl Default for Args {
    fn default() -> Self {
        Args {
            fixtures: None,
            out: None,
            backend_a: "cpu".into(),
            backend_b: "wgpu".into(),
            width: 64,
            height: 64,
            release: false,
        }
    }
}
