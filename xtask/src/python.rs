//! `cargo xtask test`'s Python stage (also `cargo xtask python`): a venv under target/py with
//! pinned maturin, pytest, numpy and ray from PyPI, the `nerf_asset` wheel built by maturin
//! (dev profile: it shares target/debug with the workspace build) and installed into it, then
//! the pytest suite in crates/nerf-asset-py/tests, which compares the bindings with the CLI
//! and runs the Ray example. Missing Python is a failure, never a skip.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context, Result};

/// Pinned so CI runs what was tested (numpy 2.4 is the newest with wheels for Python 3.11,
/// Debian 12's python3).
const REQUIREMENTS: &[&str] = &[
    "maturin==1.16.0",
    "pytest==9.2.0",
    "numpy==2.4.6",
    "ray==2.60.0",
];

/// Runs the stage with `cli` as the CLI the tests compare against; returns (ok, note).
pub fn stage(root: &Path, cli: Result<PathBuf>) -> (bool, String) {
    let start = Instant::now();
    let result = cli.and_then(|cli| run(root, &cli));
    let secs = start.elapsed().as_secs_f64();
    println!("xtask test: python stage took {secs:.0} s");
    match result {
        Ok(summary) => (true, format!("{summary} in {secs:.0} s")),
        Err(e) => (false, format!("{e:#}")),
    }
}

/// The stage's venv with its requirements (numpy included), made before `cargo test` so the
/// CLI tests' numpy check of `query -o .npz` runs against it (`NERF_ASSET_PYTHON`).
pub fn venv_python(root: &Path) -> Result<PathBuf> {
    let dir = target_dir(root).join("py");
    let python = ensure_venv(&dir)?;
    ensure_requirements(&dir, &python)?;
    Ok(python)
}

fn run(root: &Path, cli: &Path) -> Result<String> {
    let dir = target_dir(root).join("py");
    let python = ensure_venv(&dir)?;
    ensure_requirements(&dir, &python)?;
    build_and_install(root, &dir, &python)?;
    pytest(root, &python, cli)
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"))
}

fn status(cmd: &mut Command, what: &str) -> Result<()> {
    let s = cmd
        .stdin(Stdio::null())
        .status()
        .with_context(|| format!("could not start {what}"))?;
    if !s.success() {
        bail!("{what} failed ({s})");
    }
    Ok(())
}

/// target/py/venv, created with `python3 -m venv` (as root, installing python3-venv with apt
/// when the module is missing).
fn ensure_venv(dir: &Path) -> Result<PathBuf> {
    let venv = dir.join("venv");
    let python = venv.join("bin/python");
    if python.exists() {
        return Ok(python);
    }
    std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    let make = || {
        Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .stdin(Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false)
    };
    if make() {
        return Ok(python);
    }
    if crate::test::is_root() && crate::test::have("apt-get") {
        println!("xtask test: installing python3 python3-venv python3-dev with apt-get");
        status(
            Command::new("sh")
                .args(["-c", "apt-get update && apt-get install -y --no-install-recommends python3 python3-venv python3-dev"])
                .env("DEBIAN_FRONTEND", "noninteractive"),
            "apt-get install python3-venv",
        )?;
        if make() {
            return Ok(python);
        }
    }
    bail!("python3 -m venv failed: the Python stage needs Python >= 3.11 with venv (apt-get install python3 python3-venv python3-dev as root)")
}

/// pip installs REQUIREMENTS once; a stamp file remembers which set the venv holds.
fn ensure_requirements(dir: &Path, python: &Path) -> Result<()> {
    let stamp = dir.join("requirements.installed");
    let want = REQUIREMENTS.join("\n");
    if std::fs::read_to_string(&stamp).is_ok_and(|s| s == want) {
        return Ok(());
    }
    println!("xtask test: pip install {}", REQUIREMENTS.join(" "));
    status(
        pip_install(python).args(REQUIREMENTS),
        "pip install (needs PyPI)",
    )?;
    std::fs::write(&stamp, want).with_context(|| format!("{}", stamp.display()))?;
    Ok(())
}

/// `maturin build` of crates/nerf-asset-py into target/py/wheels, then pip installs the wheel.
fn build_and_install(root: &Path, dir: &Path, python: &Path) -> Result<()> {
    let wheels = dir.join("wheels");
    let _ = std::fs::remove_dir_all(&wheels);
    println!("xtask test: maturin build (dev profile) crates/nerf-asset-py");
    let bin = python.parent().context("venv without bin/")?;
    status(
        Command::new(bin.join("maturin"))
            .current_dir(root)
            .args(["build", "--profile", "dev", "--quiet", "-m"])
            .arg(root.join("crates/nerf-asset-py/Cargo.toml"))
            .arg("--interpreter")
            .arg(python)
            .arg("--out")
            .arg(&wheels),
        "maturin build",
    )?;
    let wheel = std::fs::read_dir(&wheels)
        .with_context(|| format!("{}", wheels.display()))?
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "whl"))
        .context("maturin built no wheel")?;
    status(
        pip_install(python)
            .args(["--force-reinstall", "--no-deps"])
            .arg(&wheel),
        "pip install of the wheel",
    )
}

/// `python -m pip install --quiet`, without pip's version nag.
fn pip_install(python: &Path) -> Command {
    let mut c = Command::new(python);
    c.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
    ]);
    c
}

/// pytest over crates/nerf-asset-py/tests; any skip is a failure (`-rs` lists them).
fn pytest(root: &Path, python: &Path, cli: &Path) -> Result<String> {
    let tests = root.join("crates/nerf-asset-py/tests");
    let junit = target_dir(root).join("py/pytest.xml");
    println!("xtask test: pytest {}", tests.display());
    status(
        Command::new(python)
            .args(["-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider"])
            .arg(format!("--junitxml={}", junit.display()))
            .arg(&tests)
            .env("NERF_ASSET_CLI", cli)
            .env("RAY_USAGE_STATS_ENABLED", "0"),
        "pytest",
    )?;
    let xml = std::fs::read_to_string(&junit).with_context(|| format!("{}", junit.display()))?;
    let count = |attr: &str| -> u64 {
        xml.split_once(&format!(" {attr}=\""))
            .and_then(|(_, rest)| rest.split('"').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0)
    };
    let (tests, skipped) = (count("tests"), count("skipped"));
    if skipped > 0 {
        bail!("pytest skipped {skipped} of {tests} tests (CI allows none)");
    }
    Ok(format!("{tests} pytest tests passed, 0 skipped"))
}
