//! `cargo xtask test`: the README test command. Checks and (as root) installs what cargo cannot,
//! checks the committed fixtures, runs `cargo test --workspace`, the lint stage (rustfmt and
//! clippy `-D warnings`), then the backend comparison
//! and the viewer under Xvfb, and ends with one summary line.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, ExitCode, Stdio};
use std::time::Instant;

use anyhow::{Context, Result};

use crate::compare::Outcome;

#[derive(clap::Args)]
pub struct Args {
    /// Extra arguments passed to `cargo test` after `--workspace` (e.g. a test name filter).
    #[arg(trailing_var_arg = true)]
    pub cargo_args: Vec<String>,
}

/// Totals parsed from libtest's `test result:` lines.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
struct Totals {
    passed: u64,
    failed: u64,
    ignored: u64,
    binaries: u64,
}

impl Totals {
    /// Adds one `test result: ok. 6 passed; 0 failed; 0 ignored; ...` line.
    fn add_line(&mut self, line: &str) {
        let Some(rest) = line.trim().strip_prefix("test result: ") else {
            return;
        };
        self.binaries += 1;
        for part in rest.split(';') {
            let words: Vec<&str> = part.split_whitespace().collect();
            let (n, what) = match words.as_slice() {
                [_, n, what, ..] if n.parse::<u64>().is_ok() => (n, what),
                [n, what, ..] => (n, what),
                _ => continue,
            };
            let Ok(n) = n.parse::<u64>() else { continue };
            match *what {
                "passed" => self.passed += n,
                "failed" => self.failed += n,
                "ignored" => self.ignored += n,
                _ => {}
            }
        }
    }
}

struct Step {
    name: &'static str,
    ok: bool,
    note: String,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let start = Instant::now();
    let root = crate::root();
    let mut steps = Vec::new();

    println!("xtask test: disk: {}", build_disk_note(&root));
    let gpu_note = ensure_lavapipe();
    println!("xtask test: gpu: {gpu_note}");
    let validator = ensure_gltf_validator(&root);
    println!(
        "xtask test: glTF-Validator: {}",
        match &validator {
            Ok(p) => format!("{}", p.display()),
            Err(why) if std::env::var("NERF_ASSET_REQUIRE_VALIDATOR").is_ok_and(|v| v == "1") =>
                format!("not available ({why}); NERF_ASSET_REQUIRE_VALIDATOR=1, so its tests fail"),
            Err(why) => format!("not available ({why}); its tests will skip (counted below)"),
        }
    );

    println!("xtask test: checking committed fixtures");
    let fixtures_ok = crate::gen_fixtures::check(&root)?;
    steps.push(Step {
        name: "fixtures",
        ok: fixtures_ok,
        note: if fixtures_ok {
            "up to date".into()
        } else {
            "stale: run `cargo xtask gen-fixtures` and commit".into()
        },
    });

    println!("xtask test: checking web/gen");
    let web_ok = crate::web::check(&root)?;
    steps.push(Step {
        name: "web/gen",
        ok: web_ok,
        note: if web_ok {
            "up to date".into()
        } else {
            "stale: run `cargo xtask web` and commit".into()
        },
    });

    println!("xtask test: cargo test --workspace");
    let log = crate::test_log::TestLog::create(&root)?;
    let mut cmd = Command::new(cargo());
    cmd.current_dir(&root)
        .args(["test", "--workspace", "--no-fail-fast"])
        .args(&args.cargo_args)
        .env("NERF_ASSET_TEST_LOG", log.path());
    if let Ok(v) = &validator {
        cmd.env("NERF_ASSET_GLTF_VALIDATOR", v);
    }
    // The CLI tests' numpy check of `query -o .npz` runs against the Python stage's venv;
    // with NERF_ASSET_PYTHON set, a numpy failure fails the test instead of skipping. The
    // venv failing to build is the Python stage's failure, reported there.
    match crate::python::venv_python(&root) {
        Ok(python) => {
            cmd.env("NERF_ASSET_PYTHON", python);
        }
        Err(e) => println!("xtask test: no venv for the numpy check ({e:#}); it will skip"),
    }
    let t = Instant::now();
    let (tests_ok, totals) = run_tests(cmd)?;
    let seen = log.read()?;
    for line in &seen.skipped {
        println!("xtask test: {line}");
    }
    let skips_fail = seen.failing_skips();
    steps.push(Step {
        name: "cargo test",
        ok: tests_ok && skips_fail.is_none(),
        note: format!(
            "{} passed, {} failed, {} ignored, {} skipped in {} test binaries in {:.0} s{}",
            totals.passed,
            totals.failed,
            totals.ignored,
            seen.skipped.len(),
            totals.binaries,
            t.elapsed().as_secs_f64(),
            skips_fail.map_or(String::new(), |why| format!("; {why}"))
        ),
    });
    steps.push(Step {
        name: "cases",
        ok: true,
        note: seen.cases_summary(),
    });

    println!("xtask test: lint (cargo fmt --check, cargo clippy -D warnings)");
    steps.push(lint(&root));

    // The differential report over the committed fixtures, on the binary the tests used.
    println!("xtask test: cargo xtask compare");
    let t = Instant::now();
    let step = match crate::compare::tested_cli()
        .and_then(|bin| crate::compare::compare(&bin, &crate::compare::Args::default()))
    {
        Ok(Outcome::Passed) => Step {
            name: "compare",
            ok: true,
            note: "cpu vs wgpu agree on every fixture and stage (target/compare)".into(),
        },
        Ok(Outcome::Skipped(why)) => Step {
            name: "compare",
            ok: true,
            note: format!("SKIPPED: {why}"),
        },
        Ok(Outcome::Failed) => Step {
            name: "compare",
            ok: false,
            note: "stages outside SEMANTICS.md 14: see the table above and target/compare".into(),
        },
        Ok(Outcome::Error(why)) => Step {
            name: "compare",
            ok: false,
            note: why,
        },
        Err(e) => Step {
            name: "compare",
            ok: false,
            note: format!("{e:#}"),
        },
    };
    steps.push(Step {
        note: format!("{} ({:.0} s)", step.note, t.elapsed().as_secs_f64()),
        ..step
    });

    println!("xtask test: python bindings (crates/nerf-asset-py)");
    let (ok, note) = crate::python::stage(&root, crate::compare::tested_cli());
    steps.push(Step {
        name: "python",
        ok,
        note,
    });

    // The viewer page in headless Chromium (WebGPU on SwiftShader) against the CPU engine.
    println!("xtask test: browser tests");
    let step = match crate::compare::tested_cli().and_then(|bin| crate::browser::run(&root, &bin)) {
        Ok(note) => Step {
            name: "browser",
            ok: true,
            note,
        },
        Err(e) => Step {
            name: "browser",
            ok: false,
            note: format!("{e:#}"),
        },
    };
    steps.push(step);

    println!("xtask test: nerf-asset view under Xvfb");
    steps.push(match crate::compare::tested_cli() {
        Ok(bin) => {
            let o = crate::view_test::run(&root, &bin);
            Step {
                name: "view",
                ok: o.ok,
                note: o.note,
            }
        }
        Err(e) => Step {
            name: "view",
            ok: false,
            note: format!("{e:#}"),
        },
    });

    let failed = steps.iter().filter(|s| !s.ok).count();
    println!();
    for s in &steps {
        println!(
            "xtask test: {:<12} {}  {}",
            s.name,
            if s.ok { "ok    " } else { "FAILED" },
            s.note
        );
    }
    println!(
        "xtask test: {} passed, {} failed ({} tests passed, {} failed) in {:.0} s",
        steps.len() - failed,
        failed,
        totals.passed,
        totals.failed,
        start.elapsed().as_secs_f64()
    );
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The lint stage: `cargo fmt --all -- --check`, then `cargo clippy --workspace --all-targets
/// -- -D warnings`. After `cargo test` the dependencies' metadata is mostly built, and clippy
/// keeps its own results in target/, so a re-run checks only what changed.
fn lint(root: &Path) -> Step {
    let t = Instant::now();
    let run = |args: &[&str]| -> Result<bool> {
        Ok(Command::new(cargo())
            .current_dir(root)
            .args(args)
            .status()
            .with_context(|| format!("could not run cargo {}", args.join(" ")))?
            .success())
    };
    let fmt = run(&["fmt", "--all", "--", "--check"]);
    let clippy = run(&[
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ]);
    let mut problems = Vec::new();
    for (name, r, fix) in [
        ("rustfmt", fmt, "run `cargo fmt --all`"),
        ("clippy", clippy, "see the warnings above"),
    ] {
        match r {
            Ok(true) => {}
            Ok(false) => problems.push(format!("{name} failed ({fix})")),
            Err(e) => problems.push(format!("{e:#}")),
        }
    }
    let secs = t.elapsed().as_secs_f64();
    Step {
        name: "lint",
        ok: problems.is_empty(),
        note: if problems.is_empty() {
            format!("rustfmt and clippy -D warnings clean ({secs:.0} s)")
        } else {
            format!("{} ({secs:.0} s)", problems.join("; "))
        },
    }
}

/// Turns incremental compilation off for every cargo this run starts (a one-shot build gains
/// nothing from it, and its session directories were a third of target/), and says how much
/// disk is left, warning when a cold run may not fit: a cold full run left 3.7 GB of target/
/// (2026-12-22; 22 GB before debug info was cut to line tables).
fn build_disk_note(root: &Path) -> String {
    if std::env::var_os("CARGO_INCREMENTAL").is_none() {
        std::env::set_var("CARGO_INCREMENTAL", "0");
    }
    let out = Command::new("df")
        .args(["-Pk"])
        .arg(root)
        .output()
        .ok()
        .filter(|o| o.status.success());
    let free_kib = out.and_then(|o| {
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let line = text.lines().nth(1)?.to_string();
        line.split_whitespace().nth(3)?.parse::<u64>().ok()
    });
    match free_kib {
        Some(k) => {
            let gib = k as f64 / (1024.0 * 1024.0);
            if gib < 6.0 {
                format!("WARNING: only {gib:.1} GiB free; a cold run builds about 4 GB of target/")
            } else {
                format!("{gib:.1} GiB free")
            }
        }
        None => "free space unknown (df failed)".into(),
    }
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string())
}

/// Runs `cargo test`, streaming its stdout and parsing the `test result:` lines.
fn run_tests(mut cmd: Command) -> Result<(bool, Totals)> {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("could not start cargo test")?;
    let mut totals = Totals::default();
    if let Some(out) = child.stdout.take() {
        for line in BufReader::new(out).lines() {
            let line = line.context("reading cargo test output")?;
            println!("{line}");
            totals.add_line(&line);
        }
    }
    let status = child.wait().context("waiting for cargo test")?;
    Ok((status.success() && totals.failed == 0, totals))
}

pub(crate) fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

pub(crate) fn have(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program} >/dev/null 2>&1")])
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

fn lavapipe_present() -> bool {
    std::fs::read_dir("/usr/share/vulkan/icd.d")
        .map(|d| {
            d.flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with("lvp_icd"))
        })
        .unwrap_or(false)
}

/// Makes sure a Vulkan driver exists for wgpu: Mesa's lavapipe is installed through apt when
/// missing and running as root; otherwise says what is missing.
fn ensure_lavapipe() -> String {
    if lavapipe_present() {
        return "Mesa lavapipe installed (plus any hardware adapter)".into();
    }
    if is_root() && have("apt-get") {
        println!("xtask test: installing mesa-vulkan-drivers (lavapipe) with apt-get");
        let ok = Command::new("sh")
            .args([
                "-c",
                "apt-get update && apt-get install -y --no-install-recommends mesa-vulkan-drivers",
            ])
            .env("DEBIAN_FRONTEND", "noninteractive")
            .stdin(Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if ok && lavapipe_present() {
            return "Mesa lavapipe installed just now".into();
        }
        return "installing mesa-vulkan-drivers failed: wgpu tests skip (fail under NERF_ASSET_REQUIRE_GPU=1)".into();
    }
    "missing: Mesa lavapipe (install mesa-vulkan-drivers as root); wgpu tests skip unless a hardware adapter exists (they fail under NERF_ASSET_REQUIRE_GPU=1)".into()
}

/// The glTF-Validator runner script, installing the npm package under target/tools when npm exists.
fn ensure_gltf_validator(root: &Path) -> std::result::Result<std::path::PathBuf, String> {
    if let Some(v) = std::env::var_os("NERF_ASSET_GLTF_VALIDATOR") {
        return Ok(v.into());
    }
    let script = root.join("tools/gltf-validate.mjs");
    if !script.exists() {
        return Err("tools/gltf-validate.mjs is missing".into());
    }
    if !(have("node") && have("npm")) && is_root() && have("apt-get") {
        println!("xtask test: installing nodejs and npm with apt-get (for glTF-Validator)");
        let _ = Command::new("sh")
            .args([
                "-c",
                "apt-get update && apt-get install -y --no-install-recommends nodejs npm",
            ])
            .env("DEBIAN_FRONTEND", "noninteractive")
            .stdin(Stdio::null())
            .status();
    }
    if !have("node") {
        return Err("node is missing (apt-get install nodejs npm, as root)".into());
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let prefix = target.join("tools");
    let module = prefix.join("node_modules/gltf-validator");
    if !module.join("package.json").exists() {
        if !have("npm") {
            return Err("npm is missing (apt-get install npm)".into());
        }
        println!(
            "xtask test: npm install --prefix {} gltf-validator",
            prefix.display()
        );
        let ok = Command::new("npm")
            .arg("install")
            .arg("--prefix")
            .arg(&prefix)
            .args(["--no-audit", "--no-fund", "--silent", "gltf-validator"])
            .stdin(Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok || !module.join("package.json").exists() {
            return Err("npm install gltf-validator failed (no network?)".into());
        }
    }
    Ok(script)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn totals_parse_libtest_summaries() {
        let mut t = Totals::default();
        t.add_line("test result: ok. 6 passed; 0 failed; 1 ignored; 0 measured; 0 filtered out; finished in 0.02s");
        t.add_line(
            "test result: FAILED. 3 passed; 2 failed; 0 ignored; 0 measured; 0 filtered out",
        );
        t.add_line("running 6 tests");
        assert_eq!(
            t,
            Totals {
                passed: 9,
                failed: 2,
                ignored: 1,
                binaries: 2
            }
        );
    }
}
