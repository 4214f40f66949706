//! `cargo xtask fuzz --seconds N [--target T]`: runs each cargo-fuzz target of `fuzz/` for N
//! seconds (`cargo +nightly fuzz run T -- -max_total_time=N`), its corpus seeded with every
//! committed fixture, and prints one summary line per target (executions, coverage, result)
//! in the form FUZZING.md records. Exit 1 when a target crashed; the input is then in
//! `fuzz/artifacts/T/` and must become a fixture or a regression test.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, ExitCode, Stdio};
use std::time::Instant;

use anyhow::{bail, Context, Result};

#[derive(clap::Args)]
pub struct Args {
    /// Seconds per target.
    #[arg(long, default_value_t = 60)]
    pub seconds: u64,
    /// Run only this target (default: every target in fuzz/Cargo.toml).
    #[arg(long)]
    pub target: Option<String>,
    /// Largest input libFuzzer generates, in bytes.
    #[arg(long, default_value_t = 65536)]
    pub max_len: usize,
}

/// The `[[bin]]` names of fuzz/Cargo.toml, in file order.
fn targets(fuzz: &Path) -> Result<Vec<String>> {
    let manifest = fuzz.join("Cargo.toml");
    let text = std::fs::read_to_string(&manifest)
        .with_context(|| format!("reading {}", manifest.display()))?;
    let mut out = Vec::new();
    let mut in_bin = false;
    for line in text.lines().map(str::trim) {
        if line.starts_with('[') {
            in_bin = line == "[[bin]]";
        } else if in_bin {
            if let Some(v) = line.strip_prefix("name") {
                let name = v
                    .trim_start()
                    .trim_start_matches('=')
                    .trim()
                    .trim_matches('"');
                out.push(name.to_string());
            }
        }
    }
    Ok(out)
}

/// Copies every committed `.gltf`/`.glb` fixture into the target's corpus directory.
fn seed(root: &Path, corpus: &Path) -> Result<usize> {
    std::fs::create_dir_all(corpus).with_context(|| format!("creating {}", corpus.display()))?;
    let mut n = 0;
    for dir in ["fixtures/valid", "fixtures/invalid"] {
        let abs = root.join(dir);
        for e in std::fs::read_dir(&abs).with_context(|| format!("reading {}", abs.display()))? {
            let p = e?.path();
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or_default();
            if ext != "gltf" && ext != "glb" {
                continue;
            }
            let kind = dir.rsplit('/').next().unwrap_or(dir);
            let name = format!(
                "{kind}-{}",
                p.file_name().unwrap_or_default().to_string_lossy()
            );
            let dst = corpus.join(name);
            if !dst.exists() {
                std::fs::copy(&p, &dst).with_context(|| format!("copying {}", p.display()))?;
            }
            n += 1;
        }
    }
    Ok(n)
}

/// What libFuzzer's output says about a run.
#[derive(Debug, Default, PartialEq)]
struct Summary {
    executions: Option<u64>,
    cov: Option<u64>,
    ft: Option<u64>,
    corpus: Option<String>,
    crashed: bool,
}

impl Summary {
    /// Reads one line of libFuzzer output: `#123 DONE cov: 1 ft: 2 corp: 3/4b ...`,
    /// `Done 123 runs in 60 second(s)`, `==1== ERROR: ...` / `SUMMARY: ...` on a crash.
    fn line(&mut self, line: &str) {
        let words: Vec<&str> = line.split_whitespace().collect();
        let after = |key: &str| {
            words
                .iter()
                .position(|w| *w == key)
                .and_then(|i| words.get(i + 1))
                .map(|s| s.to_string())
        };
        if line.starts_with('#') {
            if let Ok(n) = words[0].trim_start_matches('#').parse() {
                self.executions = Some(n);
            }
            if let Some(c) = after("cov:").and_then(|s| s.parse().ok()) {
                self.cov = Some(c);
            }
            if let Some(f) = after("ft:").and_then(|s| s.parse().ok()) {
                self.ft = Some(f);
            }
            if let Some(c) = after("corp:") {
                self.corpus = Some(c);
            }
        } else if let ["Done", n, "runs", ..] = words.as_slice() {
            self.executions = n.parse().ok().or(self.executions);
        } else if line.contains("ERROR: libFuzzer") || line.contains("ERROR: AddressSanitizer") {
            self.crashed = true;
        }
    }
}

fn run_one(fuzz: &Path, target: &str, args: &Args) -> Result<Summary> {
    let corpus = fuzz.join("corpus").join(target);
    let seeds = seed(&crate::root(), &corpus)?;
    println!(
        "xtask fuzz: {target}: {seeds} seeds from fixtures/, {} s",
        args.seconds
    );
    let start = Instant::now();
    let mut child = Command::new("cargo")
        .current_dir(fuzz)
        .args(["+nightly", "fuzz", "run", target])
        .arg(&corpus)
        .arg("--")
        .arg(format!("-max_total_time={}", args.seconds))
        .arg(format!("-max_len={}", args.max_len))
        .arg("-rss_limit_mb=2048")
        .arg("-print_final_stats=1")
        .stdout(Stdio::inherit())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting cargo +nightly fuzz (is cargo-fuzz installed?)")?;
    let mut summary = Summary::default();
    let stderr = child.stderr.take().context("fuzz stderr")?;
    for line in BufReader::new(stderr).lines() {
        let line = line?;
        summary.line(&line);
        // Progress lines are many; show the periodic ones and everything that is not.
        if !line.starts_with('#') || line.contains("pulse") || line.contains("DONE") {
            eprintln!("{line}");
        }
    }
    let status = child.wait()?;
    if !status.success() {
        summary.crashed = true;
    }
    let t = start.elapsed().as_secs();
    let opt = |v: Option<u64>| v.map_or("?".to_string(), |v| v.to_string());
    println!(
        "xtask fuzz: {target}: {} executions in {t} s, cov {} ft {}, corpus {}, {}",
        opt(summary.executions),
        opt(summary.cov),
        opt(summary.ft),
        summary.corpus.as_deref().unwrap_or("?"),
        if summary.crashed {
            format!("CRASH (see fuzz/artifacts/{target}/)")
        } else {
            "no crash".to_string()
        }
    );
    Ok(summary)
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let fuzz = crate::root().join("fuzz");
    let all = targets(&fuzz)?;
    let chosen: Vec<String> = match &args.target {
        Some(t) if all.contains(t) => vec![t.clone()],
        Some(t) => bail!("no fuzz target {t:?} (targets: {})", all.join(", ")),
        None => all,
    };
    let mut crashed = Vec::new();
    for t in &chosen {
        if run_one(&fuzz, t, args)?.crashed {
            crashed.push(t.clone());
        }
    }
    if crashed.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        println!("xtask fuzz: crashed: {}", crashed.join(", "));
        Ok(ExitCode::from(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_libfuzzer_final_lines() {
        let mut s = Summary::default();
        s.line("#2048\tpulse  cov: 100 ft: 200 corp: 10/1000b lim: 4 exec/s: 1024 rss: 40Mb");
        s.line(
            "#84213\tDONE   cov: 5902 ft: 21034 corp: 703/2Mb lim: 65536 exec/s: 700 rss: 350Mb",
        );
        s.line("Done 84213 runs in 121 second(s)");
        assert_eq!(
            s,
            Summary {
                executions: Some(84213),
                cov: Some(5902),
                ft: Some(21034),
                corpus: Some("703/2Mb".into()),
                crashed: false
            }
        );
        s.line("==12==ERROR: AddressSanitizer: heap-buffer-overflow");
        assert!(s.crashed);
    }

    #[test]
    fn lists_the_targets_of_the_fuzz_manifest() {
        let t = targets(&crate::root().join("fuzz")).unwrap();
        for name in ["from_slice", "validate", "query"] {
            assert!(t.iter().any(|x| x == name), "{t:?}");
        }
    }
}
