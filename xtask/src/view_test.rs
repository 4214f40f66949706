//! The `view` stage of `cargo xtask test`: `nerf-asset view --script` under a real X server
//! (Xvfb, installed through apt when root and missing), presenting through Mesa lavapipe.
//! Checks: scripted captures equal `nerf-asset render` at the same cameras within
//! SEMANTICS.md section 14 on both backends; a 300-frame scripted orbit keeps resident memory
//! flat; a bad file dropped, or the open file turning bad on disk, keeps the window alive,
//! keeps the old view and shows the error.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Context, Result};
use nerf_asset_core::PixelAgreement;
use serde_json::Value;

/// The window every check uses: small, so each run costs seconds, and wide enough that the
/// settings panel (about 370 px with its shadow) leaves a third of the view uncovered.
const SIZE: (u32, u32) = (640, 320);
/// The longest one viewer run may take.
const RUN_TIMEOUT: Duration = Duration::from_secs(240);
/// Resident memory growth allowed over the orbit: the bound of the CLI's turntable soak
/// (crates/nerf-asset-cli/tests/reliability.rs).
const GROWTH_BOUND: u64 = 16 * 1024 * 1024;

pub struct Outcome {
    pub ok: bool,
    pub note: String,
}

/// Runs every check with the CLI binary `bin`; fails (never skips) when
/// `NERF_ASSET_REQUIRE_GPU=1` and the X server or the adapter is missing.
pub fn run(root: &Path, bin: &Path) -> Outcome {
    let start = Instant::now();
    let require = std::env::var("NERF_ASSET_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let outcome = match ensure_xvfb() {
        Err(why) if !require => Outcome {
            ok: true,
            note: format!("SKIPPED: {why}"),
        },
        Err(why) => Outcome {
            ok: false,
            note: format!("{why} (NERF_ASSET_REQUIRE_GPU=1)"),
        },
        Ok(()) => match checks(root, bin) {
            Ok(done) => Outcome {
                ok: true,
                note: done.join("; "),
            },
            Err(e) => Outcome {
                ok: false,
                note: format!("{e:#}"),
            },
        },
    };
    Outcome {
        note: format!("{} ({:.0} s)", outcome.note, start.elapsed().as_secs_f64()),
        ..outcome
    }
}

/// `cargo xtask view-test`: this stage alone, on the binary `cargo test` builds.
pub fn task() -> Result<std::process::ExitCode> {
    let bin = crate::compare::tested_cli()?;
    let o = run(&crate::root(), &bin);
    println!(
        "xtask view-test: {}  {}",
        if o.ok { "ok" } else { "FAILED" },
        o.note
    );
    Ok(if o.ok {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}

fn ensure_xvfb() -> std::result::Result<(), String> {
    if crate::test::have("Xvfb") {
        return Ok(());
    }
    if !crate::test::is_root() || !crate::test::have("apt-get") {
        return Err("Xvfb is missing (apt-get install xvfb as root)".into());
    }
    println!("xtask test: installing xvfb with apt-get");
    let ok = Command::new("sh")
        .args([
            "-c",
            "apt-get update && apt-get install -y --no-install-recommends xvfb",
        ])
        .env("DEBIAN_FRONTEND", "noninteractive")
        .stdin(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok && crate::test::have("Xvfb") {
        Ok(())
    } else {
        Err("installing xvfb with apt-get failed".into())
    }
}

/// An X server for this stage only, stopped on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Result<Xvfb> {
        // -displayfd: Xvfb picks a free display and writes its number once it accepts clients.
        let mut child = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "640x480x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .context("could not start Xvfb")?;
        let mut line = String::new();
        let out = child.stdout.take().context("Xvfb stdout")?;
        BufReader::new(out)
            .read_line(&mut line)
            .context("reading Xvfb's display number")?;
        let n: u32 = match line.trim().parse() {
            Ok(n) => n,
            Err(_) => {
                let _ = child.kill();
                bail!("Xvfb did not report a display (got {line:?})");
            }
        };
        Ok(Xvfb {
            child,
            display: format!(":{n}"),
        })
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn checks(root: &Path, bin: &Path) -> Result<Vec<String>> {
    let x = Xvfb::start()?;
    let dir = root.join("target/view-test");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
    let asset = root.join("fixtures/valid/two-spheres.gltf");
    let mut done = Vec::new();
    for backend in ["cpu", "wgpu"] {
        done.push(captures_match_render(&x, bin, &dir, &asset, backend)?);
    }
    done.push(backend_switch_keeps_showing_frames(&x, bin, &dir, &asset)?);
    for backend in ["cpu", "wgpu"] {
        done.push(orbit_keeps_memory_flat(&x, bin, &dir, &asset, backend)?);
    }
    done.push(bad_drop_keeps_the_view(&x, bin, &dir, &asset)?);
    done.push(bad_reload_keeps_the_view(&x, bin, &dir, &asset)?);
    Ok(done)
}

/// Starts `view` on `file` with `script`, writing stats to `<name>-stats.json`.
fn spawn_view(
    x: &Xvfb,
    bin: &Path,
    dir: &Path,
    name: &str,
    file: &Path,
    backend: &str,
    script: &Value,
) -> Result<(Child, PathBuf)> {
    let script_path = dir.join(format!("{name}-script.json"));
    std::fs::write(&script_path, serde_json::to_string_pretty(script)?)?;
    let stats = dir.join(format!("{name}-stats.json"));
    let log = std::fs::File::create(dir.join(format!("{name}.log")))?;
    let child = Command::new(bin)
        .arg("view")
        .arg(file)
        .args(["--backend", backend])
        .args([
            "--width",
            &SIZE.0.to_string(),
            "--height",
            &SIZE.1.to_string(),
        ])
        .arg("--script")
        .arg(&script_path)
        .arg("--stats")
        .arg(&stats)
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        // The window surface presents through Vulkan (lavapipe on a software X server).
        .env("WGPU_BACKEND", "vulkan")
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .context("could not start nerf-asset view")?;
    Ok((child, stats))
}

/// Waits for the viewer; it must exit 0 within [`RUN_TIMEOUT`]. Returns its stats.
fn finish(mut child: Child, stats: &Path, dir: &Path, name: &str) -> Result<Value> {
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break s;
        }
        if start.elapsed() > RUN_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            bail!(
                "{name}: the viewer did not finish within {RUN_TIMEOUT:?} (log: {})",
                dir.join(format!("{name}.log")).display()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let log = dir.join(format!("{name}.log"));
    ensure!(
        status.success(),
        "{name}: the viewer exited with {status}: {}",
        std::fs::read_to_string(&log).unwrap_or_default().trim()
    );
    let text = std::fs::read_to_string(stats).with_context(|| stats.display().to_string())?;
    Ok(serde_json::from_str(&text)?)
}

fn run_view(
    x: &Xvfb,
    bin: &Path,
    dir: &Path,
    name: &str,
    file: &Path,
    backend: &str,
    script: &Value,
) -> Result<Value> {
    let (child, stats) = spawn_view(x, bin, dir, name, file, backend, script)?;
    finish(child, &stats, dir, name)
}

/// Captures at three cameras and option sets, each against `render` at the capture's values.
fn captures_match_render(
    x: &Xvfb,
    bin: &Path,
    dir: &Path,
    asset: &Path,
    backend: &str,
) -> Result<String> {
    let name = format!("captures-{backend}");
    let script = serde_json::json!([
        {"wait": "converged"}, {"capture": format!("{name}-0.png")},
        {"capture_window": format!("{name}-window.png")},
        {"drag": [60, 25]}, {"scroll": 1.5}, {"pan": [6, -4]},
        {"wait": "converged"}, {"capture": format!("{name}-1.png")},
        {"set": {"exposure": 0.7, "spp": 4, "fov": 40}}, {"drag": [-200, -10]},
        {"capture": format!("{name}-2.png")},
    ]);
    let stats = run_view(x, bin, dir, &name, asset, backend, &script)?;
    let captures = stats["captures"].as_array().context("stats: captures")?;
    ensure!(
        captures.len() == 3,
        "{name}: {} captures, expected 3",
        captures.len()
    );
    let mut worst = 0.0f64;
    for (i, c) in captures.iter().enumerate() {
        ensure!(
            c["backend"] == backend,
            "{name}: capture {i} on {}",
            c["backend"]
        );
        let actual = PathBuf::from(c["path"].as_str().context("capture path")?);
        let expected = dir.join(format!("{name}-{i}-expected.png"));
        render_like(bin, asset, c, backend, &expected)?;
        let d = compare_png(&actual, &expected)
            .with_context(|| format!("{name}: capture {i} ({})", actual.display()))?;
        worst = worst.max(d);
    }
    let shown = window_shows_capture(&stats, &name)?;
    let presented = stats["presented"].as_u64().unwrap_or(0);
    ensure!(presented > 0, "{name}: the window presented no frame");
    // wgpu frames are drawn from the window's device (never read back to be shown); CPU
    // frames are uploaded images. The captures above read a device frame back once each.
    let frames = stats["frames"].as_array().context("stats: frames")?;
    let on_device = frames.iter().filter(|f| f["on_device"] == true).count();
    let want = if backend == "wgpu" { frames.len() } else { 0 };
    ensure!(
        !frames.is_empty() && on_device == want,
        "{name}: {on_device} of {} frames drawn from the device, expected {want}",
        frames.len()
    );
    Ok(format!(
        "{backend}: 3 captures = render (mean diff <= {:.3}/255), {presented} frames presented, {on_device}/{} drawn from the device, {shown}",
        worst,
        frames.len()
    ))
}

/// The window as presented (read back from the surface) shows the first capture's pixels
/// everywhere the settings panel is not: the texture upload (CPU) and the device-buffer
/// paint callback (wgpu) both put the frame on screen unchanged. egui dithers what it
/// paints, so a channel may be 1/255 off; nothing more.
fn window_shows_capture(stats: &Value, name: &str) -> Result<String> {
    window_shows(stats, name, 0, 0)
}

/// Window capture `w` shows capture `c` outside the panel (see [`window_shows_capture`]).
fn window_shows(stats: &Value, name: &str, w: usize, c: usize) -> Result<String> {
    let wc = stats["window_captures"]
        .as_array()
        .and_then(|a| a.get(w))
        .with_context(|| format!("stats: no window capture {w}"))?;
    let window = PathBuf::from(wc["path"].as_str().context("window capture path")?);
    let view = PathBuf::from(
        stats["captures"][c]["path"]
            .as_str()
            .with_context(|| format!("capture {c} path"))?,
    );
    let panel: Vec<u32> = wc["panel"]
        .as_array()
        .context("window capture panel")?
        .iter()
        .filter_map(|v| v.as_u64().map(|v| v as u32))
        .collect();
    ensure!(panel.len() == 4, "{name}: panel rect {panel:?}");
    let (ww, wh, win) = read_rgb8(&window)?;
    let (vw, vh, img) = read_rgb8(&view)?;
    ensure!(
        (ww, wh) == (vw, vh),
        "{name}: window {ww}x{wh}, view {vw}x{vh}"
    );
    let (mut compared, mut worst) = (0usize, 0u8);
    for y in 0..wh {
        for x in 0..ww {
            if x >= panel[0] && x < panel[2] && y >= panel[1] && y < panel[3] {
                continue;
            }
            let i = ((y * ww + x) * 3) as usize;
            for c in 0..3 {
                worst = worst.max(win[i + c].abs_diff(img[i + c]));
            }
            compared += 1;
        }
    }
    ensure!(
        compared * 4 >= (ww * wh) as usize,
        "{name}: the panel {panel:?} hides most of the {ww}x{wh} window"
    );
    ensure!(
        worst <= 1,
        "{name}: the window shows the frame up to {worst}/255 off ({} vs {})",
        window.display(),
        view.display()
    );
    Ok(format!(
        "the window shows the frame ({compared} pixels outside the panel, within {worst}/255)"
    ))
}

/// Switching the backend at run time, wgpu -> cpu -> wgpu: each backend's frames are drawn its
/// way (device buffer, uploaded texture), and after each switch the window shows the new
/// backend's frame.
fn backend_switch_keeps_showing_frames(
    x: &Xvfb,
    bin: &Path,
    dir: &Path,
    asset: &Path,
) -> Result<String> {
    let name = "switch";
    let script = serde_json::json!([
        {"wait": "converged"},
        {"set": {"backend": "cpu"}}, {"wait": "converged"},
        {"capture": "switch-cpu.png"}, {"capture_window": "switch-cpu-window.png"},
        {"set": {"backend": "wgpu"}}, {"wait": "converged"},
        {"capture": "switch-wgpu.png"}, {"capture_window": "switch-wgpu-window.png"},
    ]);
    let stats = run_view(x, bin, dir, name, asset, "wgpu", &script)?;
    let frames = stats["frames"].as_array().context("stats: frames")?;
    for (backend, device) in [("cpu", false), ("wgpu", true)] {
        let mine: Vec<&Value> = frames.iter().filter(|f| f["backend"] == backend).collect();
        ensure!(
            !mine.is_empty() && mine.iter().all(|f| f["on_device"] == device),
            "{name}: {backend} frames: {} of {} drawn from the device, expected {}",
            mine.iter().filter(|f| f["on_device"] == true).count(),
            mine.len(),
            if device { "all" } else { "none" }
        );
    }
    let captures = stats["captures"].as_array().context("stats: captures")?;
    ensure!(
        captures.len() == 2 && captures[0]["backend"] == "cpu" && captures[1]["backend"] == "wgpu",
        "{name}: captures {captures:?}"
    );
    let cpu = window_shows(&stats, name, 0, 0)?;
    window_shows(&stats, name, 1, 1)?;
    Ok(format!(
        "switch wgpu -> cpu -> wgpu: {} frames, each backend drawn its way; {cpu}",
        frames.len()
    ))
}

/// `nerf-asset render` with a capture's camera and options.
fn render_like(bin: &Path, asset: &Path, c: &Value, backend: &str, out: &Path) -> Result<()> {
    let num = |k: &str| -> Result<String> {
        Ok(c[k]
            .as_f64()
            .with_context(|| format!("capture {k}"))?
            .to_string())
    };
    let vec3 = |k: &str| -> Result<String> {
        let v = c[k].as_array().with_context(|| format!("capture {k}"))?;
        Ok(v.iter()
            .map(|x| x.as_f64().unwrap_or(f64::NAN).to_string())
            .collect::<Vec<_>>()
            .join(","))
    };
    let mut cmd = Command::new(bin);
    cmd.arg("render")
        .arg(asset)
        .arg("-o")
        .arg(out)
        .arg("--force")
        .args(["--backend", backend])
        .args(["--width", &num("width")?, "--height", &num("height")?])
        .args(["--spp", &num("spp")?])
        .args(["--dist", &num("dist")?, "--elev", &num("elev")?])
        .args(["--azim", &num("azim")?, "--fov", &num("fov")?])
        .args([
            "--lookat",
            &vec3("lookat")?,
            "--background",
            &vec3("background")?,
        ])
        .args(["--exposure", &num("exposure")?, "--gamma", &num("gamma")?])
        .args(["--color-temperature", &num("color_temperature")?])
        .args(["--node", &num("node")?])
        .env("WGPU_BACKEND", "vulkan");
    if c["skips"] == false {
        cmd.arg("--no-skip");
    }
    let o = cmd.output().context("running nerf-asset render")?;
    ensure!(
        o.status.success(),
        "render failed: {}",
        String::from_utf8_lossy(&o.stderr).trim()
    );
    Ok(())
}

fn read_rgb8(path: &Path) -> Result<(u32, u32, Vec<u8>)> {
    let file = std::fs::File::open(path).with_context(|| path.display().to_string())?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .with_context(|| path.display().to_string())?;
    let mut buf = vec![0; reader.output_buffer_size().context("png size")?];
    let info = reader.next_frame(&mut buf)?;
    ensure!(
        info.color_type == png::ColorType::Rgb && info.bit_depth == png::BitDepth::Eight,
        "{}: expected 8-bit RGB, got {:?} {:?}",
        path.display(),
        info.color_type,
        info.bit_depth
    );
    buf.truncate(info.buffer_size());
    Ok((info.width, info.height, buf))
}

/// SEMANTICS.md section 14 on two 8-bit PNGs: |diff| <= 2/255 on at least 99.9% of pixels,
/// mean |diff| <= 0.25/255. Returns the mean difference in 1/255 units.
fn compare_png(actual: &Path, expected: &Path) -> Result<f64> {
    let (wa, ha, a) = read_rgb8(actual)?;
    let (wb, hb, b) = read_rgb8(expected)?;
    ensure!(
        (wa, ha) == (wb, hb),
        "size {wa}x{ha}, render gives {wb}x{hb}"
    );
    // The one section 14 check (nerf-asset-core), on 8-bit RGB in whole 1/255 steps.
    let r = PixelAgreement::of_u8(&a, &b, 3, 3);
    let mean = r.mean * 255.0;
    ensure!(
        r.passes(),
        "{} of {} pixels differ by more than 2/255 from {}, mean {mean:.3}/255 (SEMANTICS.md 14: 0.1%, 0.25/255)",
        r.pixels - r.within,
        r.pixels,
        expected.display()
    );
    Ok(mean)
}

/// 300 scripted drags, one frame each; resident memory must not grow.
fn orbit_keeps_memory_flat(
    x: &Xvfb,
    bin: &Path,
    dir: &Path,
    asset: &Path,
    backend: &str,
) -> Result<String> {
    let mut events: Vec<Value> = vec![serde_json::json!({"wait": "converged"})];
    events.extend(
        // Round and round, bobbing up and down so elevation stays inside its range.
        (0..300).map(|i| {
            let dy = if i % 50 < 25 { 1 } else { -1 };
            serde_json::json!({"drag": [4, dy]})
        }),
    );
    events.push(serde_json::json!({"wait": "converged"}));
    let name = format!("orbit-{backend}");
    let stats = run_view(x, bin, dir, &name, asset, backend, &Value::Array(events))?;
    let frames = stats["frames"].as_array().context("stats: frames")?;
    let moving = frames.iter().filter(|f| f["stage"] == "moving").count();
    ensure!(
        moving >= 300,
        "orbit: {moving} moving frames, expected at least 300"
    );
    let rss: Vec<u64> = frames
        .iter()
        .filter_map(|f| f["rss_bytes"].as_u64())
        .collect();
    ensure!(
        rss.len() == frames.len() && rss.iter().all(|&r| r > 0),
        "orbit: no resident memory figures"
    );
    // Floors (minimum) over two windows, as the CLI soak does: frames 20..60 and the last 40.
    let warm = *rss[20..60].iter().min().unwrap_or(&0);
    let end = *rss[rss.len() - 40..].iter().min().unwrap_or(&0);
    let growth = end.saturating_sub(warm);
    ensure!(
        growth < GROWTH_BOUND,
        "orbit: resident memory grew by {} KiB over {} frames (bound {} KiB)",
        growth / 1024,
        frames.len(),
        GROWTH_BOUND / 1024
    );
    Ok(format!(
        "{backend} orbit: {} frames, median moving frame {:.1} ms, rss growth {} KiB",
        frames.len(),
        stats["median_moving_ms"].as_f64().unwrap_or(f64::NAN),
        growth / 1024
    ))
}

fn same_pixels(a: &Path, b: &Path) -> Result<()> {
    let (pa, pb) = (read_rgb8(a)?, read_rgb8(b)?);
    ensure!(
        pa == pb,
        "{} and {} differ: the old view was not kept",
        a.display(),
        b.display()
    );
    Ok(())
}

/// The error the window showed for `file` (its name must be in it).
fn shown_error(stats: &Value, file: &Path) -> Result<String> {
    let name = file.file_name().unwrap_or_default().to_string_lossy();
    let errors = stats["errors"].as_array().context("stats: errors")?;
    errors
        .iter()
        .filter_map(Value::as_str)
        .find(|e| e.contains(&*name))
        .map(str::to_string)
        .with_context(|| format!("no error naming {name} was shown (errors: {errors:?})"))
}

fn bad_drop_keeps_the_view(x: &Xvfb, bin: &Path, dir: &Path, asset: &Path) -> Result<String> {
    let bad = dir.join("dropped-bad.gltf");
    std::fs::write(&bad, "{ this is not glTF")?;
    let script = serde_json::json!([
        {"wait": "converged"}, {"capture": "drop-before.png"},
        {"drop": "dropped-bad.gltf"},
        {"wait": "converged"}, {"capture": "drop-after.png"},
    ]);
    let stats = run_view(x, bin, dir, "drop", asset, "cpu", &script)?;
    let error = shown_error(&stats, &bad)?;
    same_pixels(&dir.join("drop-before.png"), &dir.join("drop-after.png"))?;
    Ok(format!("bad drop kept the view and showed {error:?}"))
}

fn bad_reload_keeps_the_view(x: &Xvfb, bin: &Path, dir: &Path, asset: &Path) -> Result<String> {
    let file = dir.join("reloaded.gltf");
    std::fs::copy(asset, &file)?;
    let script = serde_json::json!([
        {"wait": "converged"}, {"capture": "reload-before.png"},
        {"wait": "reload"},
        {"wait": "converged"}, {"capture": "reload-after.png"},
    ]);
    let (child, stats) = spawn_view(x, bin, dir, "reload", &file, "cpu", &script)?;
    // Break the file once the first capture shows the viewer has it open.
    let before = dir.join("reload-before.png");
    let start = Instant::now();
    while !before.exists() && start.elapsed() < RUN_TIMEOUT {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::fs::write(&file, "{ \"asset\": truncated")?;
    let stats = finish(child, &stats, dir, "reload")?;
    let error = shown_error(&stats, &file)?;
    same_pixels(&before, &dir.join("reload-after.png"))?;
    Ok(format!("bad reload kept the view and showed {error:?}"))
}
