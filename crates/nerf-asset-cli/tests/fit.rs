//! `nerf-asset fit mesh` end to end on the procedural checker sphere: the asset, the report,
//! no clobbering without --force, and one-line errors for bad meshes.

use std::path::Path;
use std::process::Command;

use nerf_asset_fit::procedural::checker_sphere;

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
