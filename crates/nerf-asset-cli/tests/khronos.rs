//! The Khronos glTF-Validator on what the neural-asset writer produces (issue 16 item 6):
//! `synth` outputs (.gltf with its buffer, .glb), `convert` both ways and `bake` outputs must
//! have 0 validator errors (the `ADOBE_nerf_asset` extension itself is only "unsupported",
//! an info, to the validator).
//!
//! Runner: `$NERF_ASSET_GLTF_VALIDATOR` (set by `cargo xtask test`, which installs the npm
//! package), else tools/gltf-validate.mjs when target/tools holds the package; otherwise one
//! loud skip line, a failure under `NERF_ASSET_REQUIRE_VALIDATOR=1` (set by `.ci/run`).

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
    use std::io::Write;
    eprintln!("{line}");
    if let Some(path) = std::env::var_os("NERF_ASSET_TEST_LOG") {
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
        {
            let _ = writeln!(f, "{line}");
        }
    }
}

fn nerf_asset(args: &[&std::ffi::OsStr]) {
    let out = Command::new(env!("CARGO_BIN_EXE_nerf-asset"))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "nerf-asset {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs the validator on `file`: 0 errors, and the report is the validator's JSON.
fn validate(runner: &Path, file: &Path) {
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

#[test]
fn the_validator_accepts_synth_convert_and_bake_outputs() {
    let Some(runner) = runner() else {
        if std::env::var("NERF_ASSET_REQUIRE_VALIDATOR").as_deref() == Ok("1") {
            panic!("NERF_ASSET_REQUIRE_VALIDATOR=1 but no glTF-Validator: set NERF_ASSET_GLTF_VALIDATOR or run `npm install --prefix target/tools gltf-validator`");
        }
        record("SKIPPED validator khronos::neural-asset-writer: glTF-Validator not installed (npm install --prefix target/tools gltf-validator)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let os = |p: &PathBuf| p.as_os_str().to_owned();
    let cpu = ["--backend".as_ref(), "cpu".as_ref()];
    let sphere = p("sphere.gltf");
    let random = p("random.glb");
    nerf_asset(&[
        "synth".as_ref(),
        "sphere".as_ref(),
        "-o".as_ref(),
        &os(&sphere),
        cpu[0],
        cpu[1],
    ]);
    nerf_asset(&[
        "synth".as_ref(),
        "random".as_ref(),
        "-o".as_ref(),
        &os(&random),
        cpu[0],
        cpu[1],
    ]);
    let (glb, gltf) = (p("sphere.glb"), p("random.gltf"));
    nerf_asset(&["convert".as_ref(), &os(&sphere), "-o".as_ref(), &os(&glb)]);
    nerf_asset(&["convert".as_ref(), &os(&random), "-o".as_ref(), &os(&gltf)]);
    let baked = p("baked.gltf");
    nerf_asset(&[
        "bake".as_ref(),
        &os(&sphere),
        "-o".as_ref(),
        &os(&baked),
        "--density-shape".as_ref(),
        "16".as_ref(),
        "--distance-shape".as_ref(),
        "8".as_ref(),
        cpu[0],
        cpu[1],
    ]);
    for f in [&sphere, &random, &glb, &gltf, &baked] {
        validate(&runner, f);
    }
}
