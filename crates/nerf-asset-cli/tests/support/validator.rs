//! The Khronos glTF-Validator for the CLI tests (khronos.rs, fit.rs): 0 errors on a file.
//!
//! Runner: `$NERF_ASSET_GLTF_VALIDATOR` (set by `cargo xtask test`, which installs the npm
//! package), else tools/gltf-validate.mjs when target/tools holds the package; otherwise one
//! loud skip line in the test log, a failure under `NERF_ASSET_REQUIRE_VALIDATOR=1` (set by
//! `.ci/run`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn runner() -> Option<PathBuf> {
    if let Some(r) = std::env::var_os("NERF_ASSET_GLTF_VALIDATOR") {
        return Some(r.into());
    }
    let module = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"))
        .join("tools/node_modules/gltf-validator");
    module
        .exists()
        .then(|| root().join("tools/gltf-validate.mjs"))
}

fn record(line: &str) {
    eprintln!("{line}");
    nerf_asset_testkit::test_log::record(line);
}

/// The runner, or `None` after recording the skip of `what` (a panic where the validator is
/// required).
pub fn runner_or_skip(what: &str) -> Option<PathBuf> {
    let r = runner();
    if r.is_none() {
        if std::env::var("NERF_ASSET_REQUIRE_VALIDATOR").as_deref() == Ok("1") {
            panic!("NERF_ASSET_REQUIRE_VALIDATOR=1 but no glTF-Validator: set NERF_ASSET_GLTF_VALIDATOR or run `npm install --prefix target/tools gltf-validator`");
        }
        record(&format!(
            "SKIPPED validator khronos::{what}: glTF-Validator not installed (npm install --prefix target/tools gltf-validator)"
        ));
    }
    r
}

/// Runs the validator on `file`: 0 errors, and the report is the validator's JSON.
pub fn validate(runner: &Path, file: &Path) {
    let is_js = runner
        .extension()
        .is_some_and(|e| e == "mjs" || e == "js" || e == "cjs");
    let out = if is_js {
        Command::new("node").arg(runner).arg(file).output()
    } else {
        Command::new(runner).arg(file).output()
    }
    .unwrap_or_else(|e| panic!("cannot run the validator {}: {e}", runner.display()));
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "glTF-Validator on {}: {}\n{report}\n{}",
        file.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&report).expect("validator report is JSON");
    assert_eq!(v["issues"]["numErrors"], 0, "{}: {report}", file.display());
    // The validator read the asset (it reports the extension it does not know).
    assert!(
        report.contains("ADOBE_nerf_asset"),
        "{}: the report does not mention the extension: {report}",
        file.display()
    );
}

/// 0 validator errors on each of `files`, or one recorded skip of `what`.
#[allow(dead_code)] // khronos.rs checks its runner before doing the work
pub fn check(what: &str, files: &[&Path]) {
    if let Some(r) = runner_or_skip(what) {
        for f in files {
            validate(&r, f);
        }
    }
}
