//! The Khronos glTF-Validator on what the neural-asset writer produces (issue 16 item 6):
//! `synth` outputs (.gltf with its buffer, .glb), `convert` both ways and `bake` outputs must
//! have 0 validator errors (the `ADOBE_nerf_asset` extension itself is only "unsupported",
//! an info, to the validator).
//!
//! The fitted assets (`fit mesh`, `fit images`) are validated in fit.rs. Runner and skip
//! rules: support/validator.rs.

use std::path::PathBuf;
use std::process::Command;

#[path = "support/validator.rs"]
mod validator;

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

#[test]
fn the_validator_accepts_synth_convert_and_bake_outputs() {
    let Some(runner) = validator::runner_or_skip("neural-asset-writer") else {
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
        validator::validate(&runner, f);
    }
}
