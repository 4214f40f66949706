//! `render --poses` and `eval` end to end: frames written per file_path, the renders line up
//! with the mesh reference at the same poses, and bad datasets fail with one line.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Vec3;
use nerf_asset_fit::mesh::srgb_to_linear;
use nerf_asset_fit::procedural::{checker_sphere, glb_bytes};
use nerf_asset_testkit::poses::c2w_towards_origin as c2w;
use nerf_asset_tools::synth::analytic::TWO_SPHERES;
use serde_json::{json, Value};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/valid")
        .join(name)
}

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

macro_rules! args {
    ($($a:expr),* $(,)?) => { &[$(std::ffi::OsStr::new(&$a)),*] };
}

/// The analytic two-spheres scene as a glTF mesh: one unit sphere, placed twice by node
/// transforms (asset (x, y, z) is glTF (x, z, -y)), each ball its display colour.
fn two_spheres_glb() -> Vec<u8> {
    let (mut j, bin) = checker_sphere(1.0, 48, 96).gltf_parts();
    let prim = j["meshes"][0]["primitives"][0].clone();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let mut materials = Vec::new();
    for (k, b) in TWO_SPHERES.iter().enumerate() {
        let mut p = prim.clone();
        p["material"] = json!(k);
        meshes.push(json!({"primitives": [p]}));
        let c = b.color.map(srgb_to_linear);
        materials.push(json!({"pbrMetallicRoughness": {"baseColorFactor": [c[0], c[1], c[2], 1.0], "metallicFactor": 0.0}}));
        let [x, y, z] = b.center;
        let r = b.radius;
        nodes.push(json!({"mesh": k, "translation": [x, z, -y], "scale": [r, r, r]}));
    }
    j["meshes"] = json!(meshes);
    j["nodes"] = json!(nodes);
    j["materials"] = json!(materials);
    j["scenes"] = json!([{"nodes": [0, 1]}]);
    glb_bytes(&j, &bin)
}

fn dataset(dir: &Path) -> PathBuf {
    let eyes = [
        Vec3::new(3.0, -1.0, 1.2),
        Vec3::new(-2.0, -2.5, 0.5),
        Vec3::new(0.5, 3.0, 2.5),
    ];
    let frames: Vec<_> = eyes
        .iter()
        .enumerate()
        .map(|(i, e)| json!({"file_path": format!("./test/r_{i}"), "transform_matrix": c2w(*e)}))
        .collect();
    let p = dir.join("transforms_test.json");
    std::fs::write(
        &p,
        json!({"camera_angle_x": 0.6, "w": 96, "h": 96, "frames": frames}).to_string(),
    )
    .unwrap();
    p
}

fn read_png(p: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn render_poses_lines_up_with_the_mesh_reference() {
    let dir = tempfile::tempdir().unwrap();
    let poses = dataset(dir.path());
    let out = dir.path().join("renders");
    let asset = fixture("two-spheres.gltf");
    let (code, stdout, stderr) = run(args![
        "render",
        asset,
        "--poses",
        poses,
        "--frames",
        "0,2",
        "-o",
        out,
        "--backend",
        "cpu"
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("rendered 2 frames"), "{stdout}");
    assert!(out.join("r_0.png").is_file() && out.join("r_2.png").is_file());
    assert!(!out.join("r_1.png").exists());
    // Existing frames are not overwritten without --force.
    let (code, _, stderr) = run(args![
        "render",
        asset,
        "--poses",
        poses,
        "--frames",
        "0",
        "-o",
        out,
        "--backend",
        "cpu"
    ]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("r_0.png") && stderr.contains("--force"),
        "{stderr}"
    );

    // The PNGs against the mesh's reference render at the same dataset cameras.
    let mesh_path = dir.path().join("two.glb");
    std::fs::write(&mesh_path, two_spheres_glb()).unwrap();
    let oracle = nerf_asset_fit::MeshOracle::new(
        nerf_asset_fit::Mesh::open(&mesh_path).unwrap(),
        nerf_asset_fit::Appearance::Unlit,
    );
    let ds = nerf_asset_fit::Dataset::open(&poses).unwrap();
    let bg = nerf_asset::open(&asset)
        .unwrap()
        .node(None)
        .unwrap()
        .asset
        .background_color();
    for i in [0usize, 2] {
        let cam = ds.frames[i].camera(&poses).unwrap();
        let reference = nerf_asset_fit::render_reference(
            &oracle,
            &cam,
            &nerf_asset_fit::ReferenceOptions {
                spp: 1,
                background: bg,
            },
        )
        .unwrap();
        let (w, h, rgb) = read_png(&out.join(format!("r_{i}.png")));
        assert_eq!((w, h), (96, 96));
        let mut rgba = Vec::new();
        for px in rgb.chunks_exact(3) {
            rgba.extend(px.iter().map(|&v| v as f32 / 255.0));
            rgba.push(1.0);
        }
        let ours = nerf_asset::Image {
            width: w,
            height: h,
            rgba,
            depth: None,
            stats: Default::default(),
        };
        let psnr = nerf_asset_fit::metrics::psnr(&ours, &reference).unwrap();
        // Measured 28-30 dB (the analytic shell's rim); a misplaced camera gives < 20.
        assert!(psnr > 24.0, "frame {i}: {psnr} dB");
    }

    // eval prints the same comparison as a table.
    let (code, stdout, stderr) = run(args![
        "eval",
        asset,
        "--mesh",
        mesh_path,
        "--poses",
        poses,
        "--json",
        "--backend",
        "cpu"
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["views"].as_array().unwrap().len(), 3);
    assert!(v["mean_psnr"].as_f64().unwrap() > 24.0, "{stdout}");
    assert!(v["mean_ssim"].as_f64().unwrap() > 0.9, "{stdout}");
}

#[test]
fn eval_orbit_views_write_side_by_side_images() {
    let dir = tempfile::tempdir().unwrap();
    let mesh_path = dir.path().join("two.glb");
    std::fs::write(&mesh_path, two_spheres_glb()).unwrap();
    let images = dir.path().join("cmp");
    let asset = fixture("two-spheres.gltf");
    let (code, stdout, stderr) = run(args![
        "eval",
        asset,
        "--mesh",
        mesh_path,
        "--views",
        "3",
        "--width",
        "48",
        "--height",
        "40",
        "--images",
        images,
        "--backend",
        "cpu"
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("evaluated 3 views") && stdout.contains("mean"),
        "{stdout}"
    );
    let (w, h, _) = read_png(&images.join("view_001.png"));
    assert_eq!((w, h), (144, 40));
}

#[test]
fn bad_datasets_fail_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let asset = fixture("two-spheres.gltf");
    let p = dir.path().join("t.json");
    let bad = json!({"camera_angle_x": 0.6, "w": 8, "h": 8, "frames": [
        {"file_path": "a", "transform_matrix": c2w(Vec3::new(0.0, -3.0, 0.0))},
        {"file_path": "b", "transform_matrix": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3], [0, 0, 0, 1]]}]});
    std::fs::write(&p, bad.to_string()).unwrap();
    let out = dir.path().join("o");
    let (code, _, stderr) = run(args!["render", asset, "--poses", p, "-o", out]);
    assert_eq!(code, 2);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("frames[1] (b)") && stderr.contains("not a rigid transform"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing is created for a bad dataset");
    let off = json!({"fl_x": 10.0, "cx": 5.0, "w": 8, "h": 8, "frames": [
        {"file_path": "a", "transform_matrix": c2w(Vec3::new(0.0, -3.0, 0.0))}]});
    std::fs::write(&p, off.to_string()).unwrap();
    let (code, _, stderr) = run(args!["render", asset, "--poses", p, "-o", out]);
    assert_eq!(code, 2);
    assert!(stderr.contains("off-centre principal point"), "{stderr}");
    let (code, _, stderr) = run(args!["render", asset, "--frames", "1", "-o", out]);
    assert_eq!(code, 2, "{stderr}");
}
