//! Reliability of the `nerf-asset` binary (issue 7, items 4 and 5): device faults give typed
//! errors or, under `--backend auto`, a CPU fallback; outputs are atomic and never clobbered;
//! Ctrl-C leaves nothing behind; a 200-frame turntable keeps resident memory flat.
//!
//! Device loss is injected with `NERF_ASSET_TEST_LOSE_DEVICE=after-N-ops`, which calls
//! `wgpu::Device::destroy` (wgpu's real device-loss path, see nerf-asset-wgpu's context.rs).
//! Tests that need a wgpu adapter skip with one loud line when none exists, unless
//! `NERF_ASSET_REQUIRE_GPU=1` (the rule of tests/gpu.rs).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use nerf_asset_testkit::test_log::record;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

fn command(args: &[OsString], env: &[(&str, &str)]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_nerf-asset"));
    c.args(args)
        .env_remove("RUST_BACKTRACE")
        .env_remove("NERF_ASSET_ADAPTER")
        .env_remove("NERF_ASSET_TEST_LOSE_DEVICE");
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // Mesa's Vulkan WSI prints a line on stderr without it; the tests count stderr lines.
        c.env("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

fn run(args: &[OsString], env: &[(&str, &str)]) -> Out {
    let out = command(args, env).output().expect("the binary runs");
    Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// `render FIXTURE -o OUT --width W --height W --backend B` plus `extra`.
fn render_args(out: &Path, size: u32, backend: &str, extra: &[&str]) -> Vec<OsString> {
    let mut v: Vec<OsString> = vec![
        "render".into(),
        fixture("valid/random-small.gltf").into(),
        "-o".into(),
        out.into(),
        "--width".into(),
        size.to_string().into(),
        "--height".into(),
        size.to_string().into(),
        "--backend".into(),
        backend.into(),
    ];
    v.extend(extra.iter().map(OsString::from));
    v
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn assert_one_error_line(out: &Out, needle: &str) {
    assert_eq!(out.code, 2, "stderr: {}", out.stderr);
    let lines: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one stderr line expected: {:?}", out.stderr);
    assert!(lines[0].starts_with("error: "), "{:?}", lines[0]);
    assert!(lines[0].contains(needle), "{:?} lacks {needle:?}", lines[0]);
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
}

/// How many adapters `nerf-asset adapters --json` lists (the test's own judgement of "no GPU").
fn adapter_count() -> usize {
    let out = run(&["adapters".into(), "--json".into()], &[]);
    assert_eq!(out.code, 0, "adapters --json failed: {}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("adapters --json is not JSON ({e}): {}", out.stdout));
    v["adapters"]
        .as_array()
        .unwrap_or_else(|| panic!("adapters --json has no adapters array: {}", out.stdout))
        .len()
}

/// The first word of the wgpu adapter's name (for `NERF_ASSET_ADAPTER`), or `None` after a
/// loud skip line when no adapter exists. A failed wgpu render is a failure unless
/// `adapters --json` lists no adapter (then a skip, itself a failure under
/// `NERF_ASSET_REQUIRE_GPU=1`).
fn wgpu_adapter(test: &str) -> Option<String> {
    let dir = tempfile::tempdir().unwrap();
    let out = run(
        &render_args(&dir.path().join("probe.png"), 4, "wgpu", &[]),
        &[],
    );
    if out.code != 0 {
        let adapters = adapter_count();
        if adapters > 0 {
            panic!(
                "{test}: `render --backend wgpu` failed although `adapters --json` lists {adapters} adapter(s): {}",
                out.stderr
            );
        }
        if std::env::var("NERF_ASSET_REQUIRE_GPU").is_ok_and(|v| v == "1") {
            panic!(
                "NERF_ASSET_REQUIRE_GPU=1 but wgpu has no adapter: {}",
                out.stderr
            );
        }
        let line = format!(
            "SKIPPED gpu {test}: NO GPU ADAPTER ({}); set NERF_ASSET_REQUIRE_GPU=1 to make this a failure",
            out.stderr.trim()
        );
        eprintln!("{line}");
        record(&line);
        return None;
    }
    let name = out
        .stdout
        .rsplit("wgpu: ")
        .next()
        .and_then(|s| s.split_whitespace().next())
        .expect("the summary names the adapter")
        .to_string();
    Some(name)
}

#[test]
fn missing_adapter_is_typed_and_auto_falls_back() {
    let dir = tempfile::tempdir().unwrap();
    let no_gpu = [("NERF_ASSET_ADAPTER", "no-such-adapter-anywhere")];
    let out_wgpu = dir.path().join("wgpu.png");
    let out = run(&render_args(&out_wgpu, 16, "wgpu", &[]), &no_gpu);
    assert_one_error_line(&out, "no GPU adapter found: no adapter name contains");
    assert!(!out_wgpu.exists());

    let cpu = dir.path().join("cpu.png");
    let out = run(&render_args(&cpu, 16, "cpu", &[]), &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let auto = dir.path().join("auto.png");
    let out = run(&render_args(&auto, 16, "auto", &[]), &no_gpu);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let notes: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(notes.len(), 1, "{:?}", out.stderr);
    assert!(
        notes[0].starts_with("note: auto: using the cpu backend: no GPU adapter found"),
        "{:?}",
        notes[0]
    );
    assert_eq!(std::fs::read(&cpu).unwrap(), std::fs::read(&auto).unwrap());
    assert_eq!(listing(dir.path()), ["auto.png", "cpu.png"]);
}

#[test]
fn device_lost_mid_render_is_typed_and_auto_falls_back() {
    let Some(adapter) = wgpu_adapter("device_lost_mid_render_is_typed_and_auto_falls_back") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let lose = [
        ("NERF_ASSET_ADAPTER", adapter.as_str()),
        // Preparing takes 2 operations: the device goes inside the first render.
        ("NERF_ASSET_TEST_LOSE_DEVICE", "after-2-ops"),
    ];
    // --backend wgpu: typed error, exit 2, no output; a pre-existing output (with --force)
    // stays byte-identical.
    let target = dir.path().join("frame.png");
    let out = run(&render_args(&target, 16, "wgpu", &[]), &lose);
    assert_one_error_line(&out, "GPU device lost");
    assert!(out.stderr.contains(&adapter), "{}", out.stderr);
    assert!(!target.exists());
    std::fs::write(&target, b"precious").unwrap();
    let out = run(&render_args(&target, 16, "wgpu", &["--force"]), &lose);
    assert_one_error_line(&out, "GPU device lost");
    assert_eq!(std::fs::read(&target).unwrap(), b"precious");
    assert_eq!(listing(dir.path()), ["frame.png"]);

    // A turntable losing its device after its first frames leaves no frames at all.
    let frames = dir.path().join("t_%02d.png");
    let after2 = [
        ("NERF_ASSET_ADAPTER", adapter.as_str()),
        ("NERF_ASSET_TEST_LOSE_DEVICE", "after-12-ops"),
    ];
    let out = run(
        &render_args(&frames, 8, "wgpu", &["--turntable", "4"]),
        &after2,
    );
    assert_one_error_line(&out, "GPU device lost");
    assert_eq!(listing(dir.path()), ["frame.png"]);

    // --backend auto on that adapter: one note naming the adapter and the reason, exit 0,
    // the image of --backend cpu.
    let cpu = dir.path().join("cpu.png");
    let out = run(&render_args(&cpu, 16, "cpu", &[]), &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let auto = dir.path().join("auto.png");
    let out = run(&render_args(&auto, 16, "auto", &[]), &lose);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let notes: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.contains("failed"))
        .collect();
    assert_eq!(notes.len(), 1, "{:?}", out.stderr);
    assert!(
        notes[0].starts_with(&format!("note: auto: wgpu on {adapter}"))
            && notes[0].contains("GPU device lost")
            && notes[0].contains("continuing on the cpu backend"),
        "{:?}",
        notes[0]
    );
    assert!(out.stdout.contains("; cpu ("), "{}", out.stdout);
    assert_eq!(std::fs::read(&cpu).unwrap(), std::fs::read(&auto).unwrap());
}

#[test]
fn late_failures_leave_existing_outputs_alone() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("keep.png");
    std::fs::write(&png, b"old render").unwrap();
    // Without --force: refused before any work.
    let out = run(&render_args(&png, 8, "cpu", &[]), &[]);
    assert_one_error_line(&out, "file exists (use --force");
    // With --force, but an option found wrong only after loading (a node that is no
    // extension node) and a conventions file that does not parse.
    let out = run(
        &render_args(&png, 8, "cpu", &["--force", "--node", "99"]),
        &[],
    );
    assert_one_error_line(&out, "--node 99");
    let bad = dir.path().join("bad-conventions.json");
    std::fs::write(&bad, b"{ not json").unwrap();
    let out = run(
        &render_args(
            &png,
            8,
            "cpu",
            &["--force", "--conventions", bad.to_str().unwrap()],
        ),
        &[],
    );
    assert_one_error_line(&out, "invalid conventions");
    assert_eq!(std::fs::read(&png).unwrap(), b"old render");

    // convert and mesh: an output that exists is refused, a failing input leaves it alone.
    let glb = dir.path().join("out.glb");
    std::fs::write(&glb, b"old glb").unwrap();
    let broken = dir.path().join("broken.gltf");
    std::fs::write(
        &broken,
        b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [{",
    )
    .unwrap();
    let out = run(
        &[
            "convert".into(),
            broken.clone().into(),
            glb.clone().into(),
            "--force".into(),
        ],
        &[],
    );
    assert_eq!(out.code, 2, "{}", out.stderr);
    let out = run(
        &[
            "convert".into(),
            fixture("valid/random-small.gltf").into(),
            glb.clone().into(),
        ],
        &[],
    );
    assert_one_error_line(&out, "file exists");
    assert_eq!(std::fs::read(&glb).unwrap(), b"old glb");
    // ... and --force replaces it with a complete file.
    let out = run(
        &[
            "convert".into(),
            fixture("valid/random-small.gltf").into(),
            glb.clone().into(),
            "--force".into(),
        ],
        &[],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(&std::fs::read(&glb).unwrap()[..4], b"glTF");

    // An output directory that does not exist: one line, nothing created.
    let gone = dir.path().join("gone").join("x.png");
    let out = run(&render_args(&gone, 8, "cpu", &[]), &[]);
    assert_one_error_line(&out, "gone");
    assert_eq!(
        listing(dir.path()),
        ["bad-conventions.json", "broken.gltf", "keep.png", "out.glb"]
    );
}

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Starts `args`, sends SIGINT after 0.5 s and checks the interrupted exit: code 130, one
/// line `error: interrupted`, within 5 s of the signal, and nothing left in `dir`.
fn assert_interrupted_cleanly(what: &str, args: &[OsString], dir: &Path) {
    let mut child = command(args, &[])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let started = Instant::now();
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "{what} finished in 0.5 s: make it bigger"
    );
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let took = sent.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{what}: stderr: {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: {stderr:?}");
    assert!(
        lines[0].starts_with("error: interrupted"),
        "{what}: {stderr:?}"
    );
    assert!(
        took < Duration::from_secs(5),
        "{what}: exit took {took:?} after SIGINT"
    );
    assert!(listing(dir).is_empty(), "{what}: {:?}", listing(dir));
    eprintln!(
        "ctrl-c during {what}: exit 130 {:.0} ms after SIGINT ({:.0} ms after start)",
        took.as_secs_f64() * 1e3,
        started.elapsed().as_secs_f64() * 1e3
    );
}

#[test]
fn ctrl_c_stops_a_long_render_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("big.png");
    // A tall narrow image: many bands of 16 rows, each a fraction of a second, so the
    // renderer notices the flag soon; uninterrupted it takes well over 2 s in a test build.
    let mut args = render_args(&target, 16, "cpu", &[]);
    let h = args.iter().position(|a| a == "--height").unwrap() + 1;
    args[h] = "4096".into();
    assert_interrupted_cleanly("render", &args, dir.path());
}

#[test]
fn ctrl_c_stops_a_long_bake_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // 192^3 density nodes: many chunks of 2^18, each polled; seconds uninterrupted.
    let args: Vec<OsString> = vec![
        "bake".into(),
        fixture("valid/random-small.gltf").into(),
        "-o".into(),
        dir.path().join("baked.gltf").into(),
        "--density-shape".into(),
        "192".into(),
        "--backend".into(),
        "cpu".into(),
    ];
    assert_interrupted_cleanly("bake", &args, dir.path());
}

/// What a soak measured: the floor (minimum) of resident memory over two windows of frames and
/// the peak. A leak raises the floor of every later sample; a transient spike of the driver's
/// allocator (lavapipe, seen once at +37 MiB near the end and once failing a median window)
/// does not.
struct Soak {
    warm_kib: u64,
    end_kib: u64,
    peak_kib: u64,
    samples: usize,
}

fn floor(v: Vec<u64>) -> Option<u64> {
    v.into_iter().min()
}

/// Renders a 200-frame 8 x 8 turntable in one process and samples its resident memory
/// (VmRSS) every few milliseconds, attributing each sample to the frames done so far by
/// counting the frames' temporary files: the warm window is frames 20..40, the end window
/// frames 180..200.
fn soak(backend: &str, env: &[(&str, &str)]) -> Soak {
    const FRAMES: usize = 200;
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_%04d.png");
    let turntable = FRAMES.to_string();
    // 8 x 8: per-frame costs (allocations, launches, encoding) are what could leak, and a
    // test build stays under a minute for 200 frames on either backend.
    let args = render_args(&pattern, 8, backend, &["--turntable", &turntable]);
    let mut child = command(&args, env)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let (mut warm, mut end, mut peak, mut samples) = (Vec::new(), Vec::new(), 0, 0);
    let deadline = Instant::now() + Duration::from_secs(300);
    while child.try_wait().unwrap().is_none() && Instant::now() < deadline {
        let done = std::fs::read_dir(dir.path()).map_or(0, |d| d.count());
        if let Some(rss) = rss_kib(pid) {
            samples += 1;
            peak = peak.max(rss);
            match done {
                20..40 => warm.push(rss),
                180.. => end.push(rss),
                _ => {}
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(listing(dir.path()).len(), FRAMES);
    Soak {
        warm_kib: floor(warm).expect("sampled frames 20..40"),
        end_kib: floor(end).expect("sampled frames 180..200 (the run was too fast to sample)"),
        peak_kib: peak,
        samples,
    }
}

/// The resident floor of frames 180..200 may exceed that of frames 20..40 by less.
const SOAK_BOUND_KIB: u64 = 16 * 1024;

fn check_soak(what: &str, s: Soak) {
    let growth = s.end_kib.saturating_sub(s.warm_kib);
    eprintln!(
        "soak {what}: RSS floor frames 20..40 {} KiB, frames 180..200 {} KiB, growth {growth} KiB (bound {SOAK_BOUND_KIB} KiB); peak {} KiB; {} samples",
        s.warm_kib, s.end_kib, s.peak_kib, s.samples
    );
    assert!(
        growth < SOAK_BOUND_KIB,
        "{what}: resident memory grew by {growth} KiB over 160 frames"
    );
}

#[test]
fn soak_turntable_keeps_memory_flat_on_cpu() {
    // No retry: the first growing run fails. From the engine move (2026-12-17) until a later
    // change (not bisected), about one cpu run in four kept 40-50 MiB of freed main-arena
    // blocks and this test ran twice. On 2026-12-22 heaptrack showed ~60 allocations per
    // frame and a 394 KB peak heap over the whole 200-frame run, 26 CLI runs peaked at 10.9-11.4 MiB and
    // 10 runs of this test in a row grew 116-120 KiB (BENCHMARKS.md "Soak").
    check_soak("cpu", soak("cpu", &[]));
}

#[test]
fn soak_turntable_keeps_memory_flat_on_wgpu() {
    let Some(adapter) = wgpu_adapter("soak_turntable_keeps_memory_flat_on_wgpu") else {
        return;
    };
    check_soak(&format!("wgpu ({adapter})"), soak("wgpu", &[]));
}
