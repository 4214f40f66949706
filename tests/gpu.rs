//! The one wgpu device the whole test binary shares, and the skip rules: no adapter skips
//! with one loud line unless `NERF_ASSET_REQUIRE_GPU=1`; known driver problems are data
//! ([`KNOWN_PROBLEMS`]), never `#[ignore]`.

use std::sync::OnceLock;

use nerf_asset_wgpu::Wgpu;

/// (adapter-name substring, driver substring, test-name substring, why).
pub const KNOWN_PROBLEMS: &[(&str, &str, &str, &str)] = &[
    // None at present. Mesa llvmpipe/lavapipe caps the loop back-edges of one invocation at
    // 65535 (gallivm's loop limiter, all loops together); the renderer is a wavefront whose
    // rounds stay under it (nerf-asset-wgpu render.rs), so long rays no longer stop early.
    // Example entry: ("llvmpipe", "Mesa 22.3", "differential::render", "why"),
];

static GPU: OnceLock<Result<Wgpu, String>> = OnceLock::new();

/// Whether CI demands a GPU (`NERF_ASSET_REQUIRE_GPU=1`).
pub fn required() -> bool {
    std::env::var("NERF_ASSET_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// The shared backend, or `None` (after printing why) when the test must skip.
/// Panics when no adapter exists and a GPU is required.
pub fn wgpu_for(test: &str) -> Option<Wgpu> {
    let g = GPU.get_or_init(|| Wgpu::new().map_err(|e| e.to_string()));
    match g {
        Ok(w) => {
            let a = w.adapter();
            for (name, driver, t, why) in KNOWN_PROBLEMS {
                if a.name.contains(name)
                    && format!("{} {}", a.driver, a.driver_info).contains(driver)
                    && test.contains(t)
                {
                    eprintln!(
                        "SKIPPED {test} on {}: known driver problem: {why}",
                        a.describe()
                    );
                    return None;
                }
            }
            Some(w.clone())
        }
        Err(e) if required() => panic!("NERF_ASSET_REQUIRE_GPU=1 but no wgpu adapter: {e}"),
        Err(e) => {
            eprintln!("SKIPPED {test}: NO GPU ADAPTER ({e}); set NERF_ASSET_REQUIRE_GPU=1 to make this a failure");
            None
        }
    }
}
