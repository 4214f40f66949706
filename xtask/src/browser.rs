//! The browser stage of `cargo xtask test`: the viewer page in headless Chromium with WebGPU
//! on SwiftShader, driven by Playwright (web/test/browser.mjs) against `nerf-asset serve
//! fixtures`. Installs what it needs when it can (Debian's chromium as root, playwright-core
//! from web/test/package-lock.json with `npm ci`), and fails (never skips) when it cannot,
//! saying what is missing.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context, Result};

/// Debian's Chromium.
const CHROMIUM: &str = "/usr/bin/chromium";

/// The asset `serve FILE --open` is tried with (the README's).
const OPENED_FIXTURE: &str = "fixtures/valid/two-spheres.gltf";

/// Kills the server when the stage ends, however it ends.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs the stage with the CLI binary `cli`; `Ok(note)` when every check passed.
pub fn run(root: &Path, cli: &Path) -> Result<String> {
    let start = Instant::now();
    ensure_chromium()?;
    let test_dir = root.join("web/test");
    ensure_playwright(&test_dir)?;
    let out = target(root).join("web-test");
    std::fs::create_dir_all(&out)?;
    let fixtures = fixture_list(root)?;

    let mut server = Command::new(cli)
        .current_dir(root)
        .args(["serve", "fixtures", "--port", "0", "--cache-dir"])
        .arg(out.join("thumbs"))
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| format!("starting {} serve", cli.display()))?;
    let stdout = server.stdout.take().context("server stdout")?;
    let server = Killed(server);
    let mut first = String::new();
    let mut reader = BufReader::new(stdout);
    reader.read_line(&mut first)?;
    // Keep draining: a closed pipe would end the server at its next line of output.
    std::thread::spawn(move || {
        for line in reader.lines().map_while(Result::ok) {
            println!("  [serve] {line}");
        }
    });
    let Some(url) = first
        .split_whitespace()
        .last()
        .filter(|u| u.starts_with("http://"))
    else {
        bail!("nerf-asset serve did not print its address (got {first:?})");
    };
    // `serve FILE --open` with $BROWSER a script that records the URL it is handed: the page
    // test then opens that URL as the user's browser would.
    let opened = out.join("opened-url.txt");
    let _ = std::fs::remove_file(&opened);
    let recorder = out.join("record-url.sh");
    std::fs::write(
        &recorder,
        format!(
            "#!/bin/sh\nprintf '%s\\n' \"$1\" > '{}'\n",
            opened.display()
        ),
    )?;
    make_executable(&recorder)?;
    let single = Killed(
        Command::new(cli)
            .current_dir(root)
            .args([
                "serve",
                OPENED_FIXTURE,
                "--port",
                "0",
                "--open",
                "--cache-dir",
            ])
            .arg(out.join("thumbs-open"))
            .env("BROWSER", &recorder)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {} serve --open", cli.display()))?,
    );
    println!(
        "xtask test: browser: {} fixtures against {url}",
        fixtures.len()
    );
    let status = Command::new("node")
        .current_dir(root)
        .arg(test_dir.join("browser.mjs"))
        .args([
            "--url",
            url,
            "--chromium",
            CHROMIUM,
            "--fixtures",
            &fixtures.join(","),
        ])
        .arg("--out")
        .arg(&out)
        .arg("--opened-url-file")
        .arg(&opened)
        .stdin(Stdio::null())
        .status()
        .context("starting node")?;
    drop(server);
    drop(single);
    let secs = start.elapsed().as_secs_f64();
    println!("xtask test: browser stage took {secs:.0} s");
    if !status.success() {
        bail!(
            "browser checks failed (see above; screenshots in {})",
            out.display()
        );
    }
    Ok(format!(
        "{} fixtures match the CPU in Chromium/SwiftShader; drag, pan, reset, picker, drop, slider, serve --open, fallback, hostile and invalid files ok ({secs:.0} s; {})",
        fixtures.len(),
        out.join("page.png").display()
    ))
}

#[cfg(unix)]
fn make_executable(path: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))?;
    Ok(())
}

#[cfg(not(unix))]
fn make_executable(_path: &Path) -> Result<()> {
    Ok(())
}

fn target(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"))
}

/// Every committed valid and demo asset, relative to fixtures/.
fn fixture_list(root: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    for dir in ["valid", "demo"] {
        let mut names: Vec<String> = std::fs::read_dir(root.join("fixtures").join(dir))
            .with_context(|| format!("reading fixtures/{dir}"))?
            .flatten()
            .filter_map(|e| e.file_name().to_str().map(str::to_string))
            .filter(|n| n.ends_with(".gltf") || n.ends_with(".glb"))
            .collect();
        names.sort();
        out.extend(names.into_iter().map(|n| format!("{dir}/{n}")));
    }
    Ok(out)
}

fn have(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program} >/dev/null 2>&1")])
        .status()
        .is_ok_and(|s| s.success())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

fn ensure_chromium() -> Result<()> {
    if Path::new(CHROMIUM).exists() {
        return Ok(());
    }
    if !(is_root() && have("apt-get")) {
        bail!(
            "{CHROMIUM} is missing: install Debian's chromium (apt-get install chromium) as root"
        );
    }
    println!("xtask test: installing chromium with apt-get");
    let ok = Command::new("sh")
        .args([
            "-c",
            "apt-get update && apt-get install -y --no-install-recommends chromium",
        ])
        .env("DEBIAN_FRONTEND", "noninteractive")
        .stdin(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok || !Path::new(CHROMIUM).exists() {
        bail!("apt-get install chromium failed");
    }
    Ok(())
}

/// playwright-core as pinned by web/test/package-lock.json (`npm ci`, into web/test/node_modules).
fn ensure_playwright(dir: &Path) -> Result<()> {
    if !have("node") || !have("npm") {
        bail!("node and npm are needed for the browser tests (apt-get install nodejs npm)");
    }
    let installed = dir.join("node_modules/playwright-core/package.json");
    let lock = dir.join("package-lock.json");
    // Written after a successful `npm ci`: newer than the lock file means up to date.
    let marker = dir.join("node_modules/.installed-from-lock");
    let fresh = installed.exists()
        && match (std::fs::metadata(&marker), std::fs::metadata(&lock)) {
            (Ok(m), Ok(l)) => m.modified()? >= l.modified()?,
            _ => false,
        };
    if fresh {
        return Ok(());
    }
    println!("xtask test: npm ci in {}", dir.display());
    let ok = Command::new("npm")
        .current_dir(dir)
        .args(["ci", "--no-audit", "--no-fund", "--silent"])
        .stdin(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok || !installed.exists() {
        bail!("npm ci in {} failed (no network?)", dir.display());
    }
    std::fs::write(&marker, "npm ci from package-lock.json\n")?;
    Ok(())
}
