//! `nerf-asset fit mesh` end to end on the procedural checker sphere: the asset, the report,
//! no clobbering without --force, and one-line errors for bad meshes; `fit images` end to end
//! on a small dataset `render --poses` makes from a committed fixture. Both outputs pass
//! `validate`, `check-density` and the Khronos glTF-Validator (0 errors).

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Vec3;
use serde_json::json;

#[path = "support/validator.rs"]
mod validator;

use nerf_asset_fit::procedural::checker_sphere;
use nerf_asset_testkit::poses::c2w_towards_origin as c2w;

fn run(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_nerf-asset"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn fit_args<'a>(mesh: &'a Path, out: &'a Path, extra: &'a [&'a str]) -> Vec<&'a std::ffi::OsStr> {
    let mut v: Vec<&std::ffi::OsStr> = vec!["fit".as_ref(), "mesh".as_ref(), mesh.as_os_str()];
    v.extend(["-o".as_ref(), out.as_os_str()]);
    for a in [
        "--steps",
        "20",
        "--batch",
        "1024",
        "--eval-views",
        "2",
        "--eval-size",
        "32",
    ] {
        v.push(a.as_ref());
    }
    v.extend(extra.iter().map(|s| -> &std::ffi::OsStr { s.as_ref() }));
    v
}

#[test]
fn fit_mesh_writes_a_valid_asset_and_a_report_and_never_clobbers() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("ball.glb");
    std::fs::write(&mesh, checker_sphere(0.5, 16, 32).to_glb()).unwrap();
    let out = dir.path().join("ball.gltf");
    let report = dir.path().join("r.json");
    let (code, stdout, stderr) = run(&fit_args(
        &mesh,
        &out,
        &["--report", report.to_str().unwrap()],
    ));
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("wrote") && stdout.contains("held-out PSNR"),
        "{stdout}"
    );
    assert_eq!(stdout.lines().count(), 1, "one-line summary: {stdout}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["fit"]["steps"], 20);
    assert!(r["eval"]["psnr"].as_f64().unwrap() > 5.0, "{r}");

    let (code, _, stderr) = run(&["validate".as_ref(), out.as_os_str()]);
    assert_eq!(code, 0, "validate: {stderr}");
    let (code, _, stderr) = run(&["check-density".as_ref(), out.as_os_str()]);
    assert_eq!(code, 0, "check-density: {stderr}");
    validator::check("fit-mesh", &[&out]);

    // The output exists now: without --force nothing is touched.
    let before = std::fs::read(&out).unwrap();
    let (code, _, stderr) = run(&fit_args(&mesh, &out, &[]));
    assert_eq!(code, 2);
    assert!(
        stderr.contains("exists") && stderr.lines().count() == 1,
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
}

#[test]
fn bad_meshes_get_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.gltf");
    let empty = dir.path().join("empty.glb");
    std::fs::write(&empty, b"").unwrap();
    let obj = dir.path().join("nothing.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\n").unwrap();
    for bad in [&empty, &obj, &dir.path().join("missing.obj")] {
        let (code, _, stderr) = run(&fit_args(bad, &out, &[]));
        assert_eq!(code, 2, "{}: {stderr}", bad.display());
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains(bad.file_name().unwrap().to_str().unwrap()),
            "{stderr}"
        );
        assert!(!out.exists());
    }
}

/// A posed dataset of `n` 32 x 32 views of the committed two-spheres fixture, rendered by
/// `render --poses` (RGB PNGs named after their file_path, beside the transforms.json).
fn rendered_dataset(dir: &Path, n: usize) -> PathBuf {
    let frames: Vec<_> = (0..n)
        .map(|i| {
            let a = i as f32 * 2.4;
            let eye = Vec3::new(3.2 * a.cos(), 3.2 * a.sin(), 1.0 + 0.3 * (i % 3) as f32);
            json!({"file_path": format!("r_{i}"), "transform_matrix": c2w(eye)})
        })
        .collect();
    let poses = dir.join("transforms.json");
    std::fs::write(
        &poses,
        json!({"camera_angle_x": 0.7, "w": 32, "h": 32, "frames": frames}).to_string(),
    )
    .unwrap();
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/valid/two-spheres.gltf");
    let (code, _, stderr) = run(&[
        "render".as_ref(),
        fixture.as_os_str(),
        "--poses".as_ref(),
        poses.as_os_str(),
        "-o".as_ref(),
        dir.as_os_str(),
        "--backend".as_ref(),
        "cpu".as_ref(),
    ]);
    assert_eq!(code, 0, "render --poses: {stderr}");
    poses
}

#[test]
fn fit_images_writes_a_valid_asset_and_a_report_and_never_clobbers() {
    let dir = tempfile::tempdir().unwrap();
    let poses = rendered_dataset(dir.path(), 6);
    let out = dir.path().join("fitted.glb");
    let report = dir.path().join("r.json");
    let args = |extra: &[&str]| -> Vec<std::ffi::OsString> {
        let mut v: Vec<std::ffi::OsString> =
            vec!["fit".into(), "images".into(), poses.clone().into()];
        // No --test: scoring held-out pixels every step would take most of the test's time.
        v.extend(["-o".into(), out.clone().into()]);
        for a in ["--steps", "4", "--threads", "2"] {
            v.push(a.into());
        }
        v.extend(extra.iter().map(std::ffi::OsString::from));
        v
    };
    let a = args(&["--report", report.to_str().unwrap()]);
    let refs: Vec<&std::ffi::OsStr> = a.iter().map(|s| s.as_os_str()).collect();
    let (code, stdout, stderr) = run(&refs);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("wrote") && stdout.contains("4 steps") && stdout.lines().count() == 1,
        "{stdout}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["fit"]["steps"], 4, "{r}");
    assert_eq!(r["output"], out.display().to_string(), "{r}");

    let (code, _, stderr) = run(&["validate".as_ref(), out.as_os_str()]);
    assert_eq!(code, 0, "validate: {stderr}");
    let (code, _, stderr) = run(&["check-density".as_ref(), out.as_os_str()]);
    assert_eq!(code, 0, "check-density: {stderr}");
    validator::check("fit-images", &[&out]);

    // Without --force an existing output is left alone.
    let before = std::fs::read(&out).unwrap();
    let a = args(&[]);
    let refs: Vec<&std::ffi::OsStr> = a.iter().map(|s| s.as_os_str()).collect();
    let (code, _, stderr) = run(&refs);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("exists") && stderr.lines().count() == 1,
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
}
