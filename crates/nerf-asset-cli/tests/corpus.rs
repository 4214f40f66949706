//! Every CLI command on every file of the hostile-input corpus (`fixtures/invalid/`, made by
//! `cargo xtask gen-fixtures`), on both backends where the command takes `--backend`.
//!
//! Each run must: exit as documented (`validate`: 1 with the manifest's code at its path;
//! every other command: 2, "could not run"; the loadable files: 0, or 1 for check-density,
//! whose 1 means "grid and network disagree"), print one `error:` line naming the file and
//! the field, print no panic text, leave no output file behind when it fails, and stay
//! within 1 GiB: each child runs under `RLIMIT_DATA` = 1 GiB (set between fork and exec)
//! and its peak RSS (`wait4` rusage) is checked against the same bound. `RLIMIT_DATA` counts
//! every private writable mapping, so an untouched 1 GiB `calloc` fails too; `RLIMIT_AS` is
//! not used because hardware GPU drivers reserve address space far beyond 1 GiB that they
//! never touch (lavapipe happens to fit in it).
//!
//! Runs two children at a time (the machine budget is two cores) and prints how long the
//! sweep took.
#![allow(unsafe_code)] // setrlimit between fork and exec, wait4 for the child's rusage.

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde_json::Value;

/// The memory bound of every run.
const LIMIT_BYTES: u64 = 1 << 30;
/// A run that takes longer is killed and reported (a hang is a failure too).
const TIMEOUT: Duration = Duration::from_secs(120);

fn invalid_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/invalid")
}

/// What a corpus file must do.
#[derive(Debug, Clone)]
struct Entry {
    file: String,
    /// Expected problem code and JSON path; `None` for a loadable file without a warning.
    problem: Option<(String, String)>,
    /// Whether the file must load (with at most a warning).
    loads: bool,
}

fn manifest() -> Vec<Entry> {
    let text = std::fs::read(invalid_dir().join("MANIFEST.json")).expect("MANIFEST.json");
    let v: Value = serde_json::from_slice(&text).expect("manifest json");
    let mut out = Vec::new();
    for (list, loads) in [("files", false), ("loadable", true)] {
        for e in v[list].as_array().expect("manifest list") {
            let problem = e["code"].as_str().map(|c| {
                (
                    c.to_string(),
                    e["path"].as_str().unwrap_or_default().to_string(),
                )
            });
            out.push(Entry {
                file: e["file"].as_str().expect("file").to_string(),
                problem,
                loads,
            });
        }
    }
    out
}

/// One command line on one file.
#[derive(Debug)]
struct Job {
    entry: usize,
    command: &'static str,
    backend: Option<&'static str>,
    args: Vec<String>,
    /// The output the command would write (must not exist after a failure).
    output: Option<PathBuf>,
}

/// Every command, with tiny sizes, for one file.
fn jobs_for(entry: usize, file: &Path, out_dir: &Path) -> Vec<Job> {
    let f = file.display().to_string();
    let stem = format!("{}", file.file_stem().expect("file name").to_string_lossy());
    let out = |command: &str, backend: Option<&str>, ext: &str| {
        out_dir.join(format!(
            "{stem}-{command}-{}.{ext}",
            backend.unwrap_or("none")
        ))
    };
    let points = out_dir.join("points.csv").display().to_string();
    let dirs = out_dir.join("dirs.csv").display().to_string();
    let mut jobs = Vec::new();
    let mut add = |command: &'static str,
                   backend: Option<&'static str>,
                   output: Option<PathBuf>,
                   extra: &[&str]| {
        let mut args = vec![command.to_string(), f.clone()];
        if let Some(o) = &output {
            args.push("-o".to_string());
            args.push(o.display().to_string());
        }
        args.extend(extra.iter().map(|s| s.to_string()));
        if let Some(b) = backend {
            args.push("--backend".into());
            args.push(b.into());
        }
        jobs.push(Job {
            entry,
            command,
            backend,
            args,
            output,
        });
    };
    add("inspect", None, None, &[]);
    add("validate", None, None, &["--json"]);
    add("convert", None, Some(out("convert", None, "glb")), &[]);
    add("mesh", None, Some(out("mesh", None, "obj")), &[]);
    for b in ["cpu", "wgpu"] {
        add(
            "render",
            Some(b),
            Some(out("render", Some(b), "png")),
            &["--width", "8", "--height", "8"],
        );
        add(
            "query",
            Some(b),
            Some(out("query", Some(b), "csv")),
            &["--points", &points, "--dirs", &dirs],
        );
        add(
            "bake",
            Some(b),
            Some(out("bake", Some(b), "gltf")),
            &["--density-shape", "4", "--distance-shape", "4"],
        );
        add("calibrate", Some(b), None, &["--sampled-nodes", "64"]);
        add("check-density", Some(b), None, &["--nodes-per-class", "64"]);
        add(
            "reconstruct",
            Some(b),
            Some(out("reconstruct", Some(b), "obj")),
            &["--resolution", "8"],
        );
    }
    jobs
}

struct Outcome {
    code: Option<i32>,
    signal: Option<i32>,
    stdout: String,
    stderr: String,
    max_rss_bytes: u64,
    elapsed: Duration,
    timed_out: bool,
}

/// Runs the binary under the memory rlimit and returns its exit status, output and peak RSS.
fn run_limited(args: &[String], runtime_dir: &Path) -> Outcome {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nerf-asset"));
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // Without it the Vulkan loader prints "error: XDG_RUNTIME_DIR is invalid ...".
        cmd.env("XDG_RUNTIME_DIR", runtime_dir);
    }
    cmd.args(args)
        .env_remove("RUST_BACKTRACE")
        .env("RUST_LOG", "off")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: only async-signal-safe setrlimit runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: LIMIT_BYTES as libc::rlim_t,
                rlim_max: LIMIT_BYTES as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_DATA, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let start = Instant::now();
    // Reaped by wait4 below, which std's Child::wait cannot do (it drops the rusage).
    #[allow(clippy::zombie_processes)]
    let mut child = cmd.spawn().expect("the binary starts");
    let pid = child.id() as libc::pid_t;
    let mut so = child.stdout.take().expect("stdout");
    let mut se = child.stderr.take().expect("stderr");
    let t_out = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = so.read_to_end(&mut b);
        b
    });
    let t_err = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = se.read_to_end(&mut b);
        b
    });
    let mut status: libc::c_int = 0;
    // SAFETY: a zeroed rusage is a valid out-parameter.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let mut timed_out = false;
    loop {
        // SAFETY: `pid` is our child, not yet reaped (std's Child is never waited on).
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        assert!(r == 0, "wait4: {}", std::io::Error::last_os_error());
        if start.elapsed() > TIMEOUT && !timed_out {
            timed_out = true;
            // SAFETY: signalling our own unreaped child.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let elapsed = start.elapsed();
    let stdout = String::from_utf8_lossy(&t_out.join().expect("reader")).into_owned();
    let stderr = String::from_utf8_lossy(&t_err.join().expect("reader")).into_owned();
    let exited = libc::WIFEXITED(status);
    Outcome {
        code: exited.then(|| libc::WEXITSTATUS(status)),
        signal: libc::WIFSIGNALED(status).then(|| libc::WTERMSIG(status)),
        stdout,
        stderr,
        // Linux reports ru_maxrss in KiB.
        max_rss_bytes: usage.ru_maxrss as u64 * 1024,
        elapsed,
        timed_out,
    }
}

/// The failures of one run against what its file must do (empty = fine).
fn check(entry: &Entry, job: &Job, o: &Outcome) -> Vec<String> {
    let mut bad = Vec::new();
    if o.timed_out {
        bad.push(format!("ran over {TIMEOUT:?} and was killed"));
    }
    if let Some(sig) = o.signal {
        bad.push(format!("killed by signal {sig}"));
    }
    if o.max_rss_bytes > LIMIT_BYTES {
        bad.push(format!("peak rss {} MiB", o.max_rss_bytes >> 20));
    }
    for needle in [
        "panicked",
        "RUST_BACKTRACE",
        "internal error",
        "stack backtrace",
    ] {
        if o.stderr.contains(needle) {
            bad.push(format!("panic text {needle:?} on stderr"));
        }
    }
    let errors: Vec<&str> = o
        .stderr
        .lines()
        .filter(|l| !l.starts_with("warning: ") && !l.starts_with("note: "))
        .collect();
    let code = o.code.unwrap_or(-1);
    if entry.loads {
        let ok = match job.command {
            "check-density" => code == 0 || code == 1,
            _ => code == 0,
        };
        if !ok {
            bad.push(format!("exit {code}, expected 0"));
        }
        // (Drivers may print their own notices; only our error lines count.)
        if code == 0 && errors.iter().any(|l| l.starts_with("error")) {
            bad.push(format!("exit 0 with an error line: {errors:?}"));
        }
        if let Some((c, p)) = &entry.problem {
            let warned = job.command == "validate"
                || o.stderr.lines().any(|l| {
                    l.starts_with("warning: ") && l.contains(c.as_str()) && l.contains(&entry.file)
                });
            if !warned {
                bad.push(format!("no warning line naming {c} and the file"));
            }
            if job.command == "validate" && !o.stdout.contains(p.as_str()) {
                bad.push(format!("validate does not report {c} at {p}"));
            }
        }
        if let Some(out) = &job.output {
            if code == 0 && !out.exists() {
                bad.push(format!("exit 0 but no {}", out.display()));
            }
        }
        return bad;
    }
    let (want_code, want_path) = entry.problem.clone().expect("an invalid file has a code");
    if job.command == "validate" {
        if code != 1 {
            bad.push(format!("exit {code}, expected 1; stderr {:?}", o.stderr));
            return bad;
        }
        match serde_json::from_str::<Value>(&o.stdout) {
            Ok(v) => {
                let found = v["issues"]["messages"].as_array().is_some_and(|m| {
                    m.iter()
                        .any(|m| m["code"] == want_code.as_str() && m["path"] == want_path.as_str())
                });
                if !found {
                    bad.push(format!("no {want_code} at {want_path:?} in {}", o.stdout));
                }
            }
            Err(e) => bad.push(format!("stdout is not json ({e})")),
        }
        return bad;
    }
    if code != 2 {
        bad.push(format!("exit {code}, expected 2"));
    }
    if errors.len() != 1 || !errors[0].starts_with("error: ") {
        bad.push(format!("expected one error line, got {:?}", o.stderr));
    } else {
        let line = errors[0];
        if !line.contains(&entry.file) {
            bad.push(format!("error line does not name the file: {line:?}"));
        }
        // The field: the key the manifest names (the whole path for file-level problems
        // is empty; then the code says what is wrong).
        let field = want_path.rsplit('.').next().unwrap_or_default();
        if !want_path.is_empty() && !line.contains(field) {
            bad.push(format!("error line does not name {field}: {line:?}"));
        }
    }
    if let Some(out) = &job.output {
        if out.exists() {
            bad.push(format!("left {} behind", out.display()));
        }
    }
    bad
}

#[test]
fn every_command_on_every_corpus_file_fails_cleanly_within_1_gib() {
    let entries = manifest();
    assert!(entries.len() >= 150, "only {} corpus files", entries.len());
    let tmp = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        tmp.path().join("points.csv"),
        "x,y,z\n0,0,0\n0.25,-0.5,0.1\n",
    )
    .expect("points");
    std::fs::write(tmp.path().join("dirs.csv"), "x,y,z\n0,0,1\n1,0,0\n").expect("dirs");
    let jobs: Vec<Job> = entries
        .iter()
        .enumerate()
        .flat_map(|(i, e)| jobs_for(i, &invalid_dir().join(&e.file), tmp.path()))
        .collect();

    let start = Instant::now();
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    let slowest = Mutex::new((Duration::ZERO, String::new()));
    let peak = Mutex::new((0u64, String::new()));
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                let entry = &entries[job.entry];
                let o = run_limited(&job.args, tmp.path());
                let what = format!(
                    "{} {}{}",
                    job.command,
                    entry.file,
                    job.backend
                        .map(|b| format!(" --backend {b}"))
                        .unwrap_or_default()
                );
                for b in check(entry, job, &o) {
                    failures.lock().unwrap().push(format!("{what}: {b}"));
                }
                {
                    let mut sl = slowest.lock().unwrap();
                    if o.elapsed > sl.0 {
                        *sl = (o.elapsed, what.clone());
                    }
                }
                let mut p = peak.lock().unwrap();
                if o.max_rss_bytes > p.0 {
                    *p = (o.max_rss_bytes, what);
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    let (slow_t, slow_what) = slowest.into_inner().unwrap();
    let (peak_b, peak_what) = peak.into_inner().unwrap();
    println!(
        "corpus sweep: {} files, {} runs in {:.1} s (2 at a time); slowest {:.2} s ({slow_what}); \
         peak rss {:.1} MiB ({peak_what})",
        entries.len(),
        jobs.len(),
        start.elapsed().as_secs_f64(),
        slow_t.as_secs_f64(),
        peak_b as f64 / (1u64 << 20) as f64,
    );
    assert!(
        failures.is_empty(),
        "{} of {} runs misbehaved:\n{}",
        failures.len(),
        jobs.len(),
        failures.join("\n")
    );
}
