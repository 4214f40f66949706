//! The test log of `cargo xtask test`: tests append `SKIPPED <kind> ...` and
//! `CASES <test> <n>` lines to `$NERF_ASSET_TEST_LOG` (libtest captures their stderr, so a
//! skipped test would otherwise read as a pass); the summary counts them.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

pub struct TestLog {
    path: PathBuf,
}

/// What the tests recorded.
#[derive(Debug, Default, PartialEq)]
pub struct Seen {
    /// Every `SKIPPED ...` line, in order.
    pub skipped: Vec<String>,
    /// `(test, cases)` of every proptest run.
    pub cases: Vec<(String, u64)>,
}

impl TestLog {
    /// An empty log under target/ (a stale one from an earlier run is removed).
    pub fn create(root: &Path) -> Result<TestLog> {
        let dir = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join("target"));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("test-log.txt");
        std::fs::write(&path, b"").with_context(|| format!("creating {}", path.display()))?;
        Ok(TestLog { path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn read(&self) -> Result<Seen> {
        let text = std::fs::read_to_string(&self.path)
            .with_context(|| format!("reading {}", self.path.display()))?;
        Ok(Seen::parse(&text))
    }
}

fn env_is_1(name: &str) -> bool {
    std::env::var(name).is_ok_and(|v| v == "1")
}

impl Seen {
    pub fn parse(text: &str) -> Seen {
        let mut s = Seen::default();
        for line in text.lines() {
            if line.starts_with("SKIPPED") {
                s.skipped.push(line.to_string());
            } else if let Some(rest) = line.strip_prefix("CASES ") {
                let mut w = rest.split_whitespace();
                if let (Some(t), Some(Ok(n))) = (w.next(), w.next().map(str::parse)) {
                    s.cases.push((t.to_string(), n));
                }
            }
        }
        s
    }

    /// Why the skips fail the run: a GPU skip under `NERF_ASSET_REQUIRE_GPU=1`, a validator
    /// skip under `NERF_ASSET_REQUIRE_VALIDATOR=1`.
    pub fn failing_skips(&self) -> Option<String> {
        self.failing_skips_with(
            env_is_1("NERF_ASSET_REQUIRE_GPU"),
            env_is_1("NERF_ASSET_REQUIRE_VALIDATOR"),
        )
    }

    fn failing_skips_with(&self, gpu: bool, validator: bool) -> Option<String> {
        let count = |kind: &str| {
            self.skipped
                .iter()
                .filter(|l| l.starts_with(&format!("SKIPPED {kind} ")))
                .count()
        };
        let (g, v) = (count("gpu"), count("validator"));
        let mut why = Vec::new();
        if gpu && g > 0 {
            why.push(format!("{g} GPU skips under NERF_ASSET_REQUIRE_GPU=1"));
        }
        if validator && v > 0 {
            why.push(format!(
                "{v} glTF-Validator skips under NERF_ASSET_REQUIRE_VALIDATOR=1"
            ));
        }
        (!why.is_empty()).then(|| why.join(", "))
    }

    /// `test=n, ...` (the largest count per test name).
    pub fn cases_summary(&self) -> String {
        let mut by: std::collections::BTreeMap<&str, u64> = Default::default();
        for (t, n) in &self.cases {
            let e = by.entry(t).or_default();
            *e = (*e).max(*n);
        }
        if by.is_empty() {
            return "no proptest cases recorded".into();
        }
        let parts: Vec<String> = by.iter().map(|(t, n)| format!("{t}={n}")).collect();
        format!("proptest cases: {}", parts.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skips_and_cases_are_counted_and_fail_when_required() {
        let s = Seen::parse(
            "CASES differential::stages 300\nSKIPPED gpu differential::render: NO GPU ADAPTER\n\
             SKIPPED validator mesh-cube: not installed\nCASES differential::render 40\nnoise\n",
        );
        assert_eq!(s.skipped.len(), 2);
        assert_eq!(
            s.cases_summary(),
            "proptest cases: differential::render=40, differential::stages=300"
        );
        assert_eq!(s.failing_skips_with(false, false), None);
        assert!(s
            .failing_skips_with(true, false)
            .unwrap()
            .contains("1 GPU skips"));
        assert!(s
            .failing_skips_with(false, true)
            .unwrap()
            .contains("1 glTF-Validator"));
        assert_eq!(Seen::parse("").failing_skips_with(true, true), None);
    }
}
