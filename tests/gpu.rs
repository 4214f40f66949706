//! The one wgpu device the whole test binary shares, and the skip rules: no adapter skips
//! with one loud line unless `NERF_ASSET_REQUIRE_GPU=1`; known driver problems are data
//! ([`KNOWN_PROBLEMS`]), never `#[ignore]`. Every skip and every proptest case count is also
//! appended to `$NERF_ASSET_TEST_LOG` ([`record`]), which `cargo xtask test` sets, so its
//! summary counts skips that libtest's output capture would hide.

use std::sync::OnceLock;

use nerf_asset_wgpu::Wgpu;

/// A driver problem a test may skip on.
pub struct KnownProblem {
    /// The adapter's exact name (`AdapterSummary::name`).
    pub adapter: &'static str,
    /// The exact `"{driver} {driver_info}"` of the adapter.
    pub driver: &'static str,
    /// Substring of the test names it covers.
    pub test: &'static str,
    pub why: &'static str,
}

pub const KNOWN_PROBLEMS: &[KnownProblem] = &[
    // None at present. Mesa llvmpipe/lavapipe caps the loop back-edges of one invocation at
    // 65535 (gallivm's loop limiter, all loops together); the renderer is a wavefront whose
    // rounds stay under it (nerf-asset-wgpu render.rs), so long rays no longer stop early.
    // Example entry: KnownProblem { adapter: "llvmpipe (LLVM 15.0.6, 256 bits)",
    //     driver: "llvmpipe Mesa 22.3.6 (LLVM 15.0.6)", test: "differential::render", why: "..." },
];

static GPU: OnceLock<Result<Wgpu, String>> = OnceLock::new();

/// Whether CI demands a GPU (`NERF_ASSET_REQUIRE_GPU=1`).
pub fn required() -> bool {
    std::env::var("NERF_ASSET_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// Whether CI accepts known-problem skips (`NERF_ASSET_ALLOW_KNOWN_PROBLEMS=1`); without it a
/// known problem under `NERF_ASSET_REQUIRE_GPU=1` is a failure, so a new entry cannot pass CI
/// silently.
pub fn known_problems_allowed() -> bool {
    std::env::var("NERF_ASSET_ALLOW_KNOWN_PROBLEMS").is_ok_and(|v| v == "1")
}

/// Prints `line` on stderr and appends it to `$NERF_ASSET_TEST_LOG` when set (one line per
/// call; `O_APPEND` keeps concurrent tests' lines whole).
pub fn record(line: &str) {
    if line.starts_with("SKIPPED") {
        eprintln!("{line}");
    }
    nerf_asset_testkit::test_log::record(line);
}

/// The known problem covering `test` on this adapter, if any: names must match exactly.
pub fn known_problem<'a>(
    problems: &'a [KnownProblem],
    adapter: &str,
    driver: &str,
    test: &str,
) -> Option<&'a KnownProblem> {
    problems
        .iter()
        .find(|p| p.adapter == adapter && p.driver == driver && test.contains(p.test))
}

/// The shared backend, or `None` (after recording why) when the test must skip.
/// Panics when no adapter exists and a GPU is required, and on a known problem under
/// `NERF_ASSET_REQUIRE_GPU=1` unless CI opted in with `NERF_ASSET_ALLOW_KNOWN_PROBLEMS=1`.
pub fn wgpu_for(test: &str) -> Option<Wgpu> {
    let g = GPU.get_or_init(|| Wgpu::new().map_err(|e| e.to_string()));
    match g {
        Ok(w) => {
            let a = w.adapter();
            let driver = format!("{} {}", a.driver, a.driver_info);
            if let Some(p) = known_problem(KNOWN_PROBLEMS, &a.name, &driver, test) {
                if required() && !known_problems_allowed() {
                    panic!(
                        "NERF_ASSET_REQUIRE_GPU=1: {test} on {} hits a known driver problem ({}) \
                         and NERF_ASSET_ALLOW_KNOWN_PROBLEMS=1 is not set",
                        a.describe(),
                        p.why
                    );
                }
                record(&format!(
                    "SKIPPED gpu {test} on {}: known driver problem: {}",
                    a.describe(),
                    p.why
                ));
                return None;
            }
            Some(w.clone())
        }
        Err(e) if required() => panic!("NERF_ASSET_REQUIRE_GPU=1 but no wgpu adapter: {e}"),
        Err(e) => {
            record(&format!("SKIPPED gpu {test}: NO GPU ADAPTER ({e}); set NERF_ASSET_REQUIRE_GPU=1 to make this a failure"));
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &[KnownProblem] = &[KnownProblem {
        adapter: "llvmpipe (LLVM 15.0.6, 256 bits)",
        driver: "llvmpipe Mesa 22.3.6",
        test: "differential::render",
        why: "example",
    }];

    #[test]
    fn known_problems_match_exact_adapter_and_driver_only() {
        let a = "llvmpipe (LLVM 15.0.6, 256 bits)";
        let d = "llvmpipe Mesa 22.3.6";
        assert!(known_problem(P, a, d, "differential::render").is_some());
        assert!(known_problem(P, a, d, "differential::stages").is_none());
        // A substring of the adapter or a newer driver is not the same problem.
        assert!(known_problem(P, "llvmpipe", d, "differential::render").is_none());
        assert!(known_problem(P, a, "llvmpipe Mesa 24.0", "differential::render").is_none());
    }
}
