//! The `nerf-asset` binary end to end on the committed fixtures: outputs, exit codes, one-line errors.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixture(name: &str) -> PathBuf {
    root().join("fixtures").join(name)
}

struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

fn run<I, S>(args: I) -> Out
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = Command::new(env!("CARGO_BIN_EXE_nerf-asset"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("the binary runs");
    Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A failure: exit 2 (unless told otherwise) and exactly one line on stderr containing `needle`.
fn assert_one_line_failure(out: &Out, code: i32, needle: &str) {
    assert_eq!(out.code, code, "stderr: {}", out.stderr);
    let lines: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(
        lines.len(),
        1,
        "expected one stderr line, got {:?}",
        out.stderr
    );
    assert!(lines[0].starts_with("error: "), "{:?}", lines[0]);
    assert!(
        lines[0].contains(needle),
        "stderr {:?} does not contain {needle:?}",
        lines[0]
    );
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
}

fn json(out: &Out) -> Value {
    serde_json::from_str(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", out.stdout))
}

#[test]
fn inspect_reports_shapes_and_defaults() {
    let f = fixture("valid/random-small.gltf");
    let out = run([f.as_os_str()]);
    assert_one_line_failure(&out, 2, "see --help");

    let out = run(["inspect".as_ref(), f.as_os_str()]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    for needle in [
        "8 levels x 256 entries x 4 features",
        "32 -> 24 -> 16",
        "36 -> 24 -> 24 -> 4",
        "32 x 32 x 32 u8",
        "16 x 16 x 16 u8",
        "(default)",
        "parse",
        "decode",
        "validate",
    ] {
        assert!(
            out.stdout.contains(needle),
            "{needle:?} missing:\n{}",
            out.stdout
        );
    }

    let out = run(["inspect".as_ref(), "--json".as_ref(), f.as_os_str()]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let v = json(&out);
    let n = &v["nodes"][0];
    assert_eq!(n["hash_grid"]["levels"], 8);
    assert_eq!(n["hash_grid"]["table_size"], 256);
    assert_eq!(n["spatial_mlp"]["sizes"], serde_json::json!([32, 24, 16]));
    assert_eq!(n["camera"]["dist"]["value"], 2.0);
    assert_eq!(n["camera"]["dist"]["default"], true);
    assert_eq!(n["colour"]["gamma"]["value"], 2.2);
    assert!(v["load_ms"]["decode"].as_f64().is_some());

    let f = fixture("valid/all-optional.gltf");
    let v = json(&run(["inspect".as_ref(), "--json".as_ref(), f.as_os_str()]));
    let n = &v["nodes"][0];
    assert_eq!(n["camera"]["dist"]["value"], 2.5);
    assert_eq!(n["camera"]["dist"]["default"], false);
    assert_eq!(
        n["camera"]["lookat_xyz"]["value"],
        serde_json::json!([0.0, 0.0, 0.1])
    );
    assert_eq!(
        n["unknown_keys"],
        serde_json::json!(["x_vendor_note", "x_vendor_params"])
    );
    assert_eq!(n["mesh"]["faces"], 6);
}

#[test]
fn inspect_node_selection() {
    let f = fixture("valid/no-optional.gltf");
    let out = run([
        "inspect".as_ref(),
        "--node".as_ref(),
        "0".as_ref(),
        f.as_os_str(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let out = run([
        "inspect".as_ref(),
        "--node".as_ref(),
        "3".as_ref(),
        f.as_os_str(),
    ]);
    assert_one_line_failure(&out, 2, "--node 3");
}

#[test]
fn validate_valid_fixtures_exit_zero() {
    for name in [
        "random-small.gltf",
        "random-small.glb",
        "all-optional.gltf",
        "no-optional.gltf",
    ] {
        let f = fixture(&format!("valid/{name}"));
        let out = run(["validate".as_ref(), f.as_os_str()]);
        assert_eq!(out.code, 0, "{name}: {}{}", out.stdout, out.stderr);
        assert!(out.stdout.contains("0 errors"), "{}", out.stdout);
        let v = json(&run([
            "validate".as_ref(),
            "--json".as_ref(),
            f.as_os_str(),
        ]));
        assert_eq!(v["issues"]["numErrors"], 0);
    }
    let f = fixture("valid/all-optional.gltf");
    let v = json(&run([
        "validate".as_ref(),
        "--json".as_ref(),
        f.as_os_str(),
    ]));
    let msgs = v["issues"]["messages"].as_array().unwrap();
    assert!(msgs.iter().any(|m| m["code"] == "UNKNOWN_KEY"
        && m["pointer"] == "/nodes/0/extensions/ADOBE_nerf_asset/x_vendor_note"));
}

#[test]
fn hostile_files_give_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8]); 4] = [
        ("empty.gltf", b""),
        ("not-json.gltf", b"this is not json"),
        ("truncated.glb", b"glTF\x02\x00\x00\x00\xff\x00\x00\x00"),
        (
            "no-extension.gltf",
            br#"{"asset":{"version":"2.0"},"nodes":[{}]}"#,
        ),
    ];
    for (name, bytes) in cases {
        let f = dir.path().join(name);
        std::fs::write(&f, bytes).unwrap();
        for cmd in ["inspect", "render"] {
            let mut args = vec![cmd.into(), f.clone().into_os_string()];
            if cmd == "render" {
                args.extend(["-o".into(), dir.path().join("x.png").into_os_string()]);
            }
            let out = run(&args);
            assert_one_line_failure(&out, 2, name);
        }
        let out = run(["validate".as_ref(), f.as_os_str()]);
        assert!(out.code == 1 || out.code == 2, "{name}: {}", out.code);
        assert!(!out.stderr.contains("panicked"));
    }
    let out = run(["inspect", "/nonexistent/file.gltf"]);
    assert_one_line_failure(&out, 2, "/nonexistent/file.gltf");
    let out = run(["inspect".as_ref(), dir.path().as_os_str()]);
    assert_one_line_failure(&out, 2, "directory");
}

#[test]
fn convert_round_trips_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let src = fixture("valid/all-optional.gltf");
    let glb = dir.path().join("a.glb");
    let out = run([
        "convert".as_ref(),
        src.as_os_str(),
        "-o".as_ref(),
        glb.as_os_str(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.contains("wrote"), "{}", out.stdout);
    assert_eq!(&std::fs::read(&glb).unwrap()[..4], b"glTF");

    let back = dir.path().join("b.gltf");
    let out = run([
        "convert".as_ref(),
        glb.as_os_str(),
        "-o".as_ref(),
        back.as_os_str(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    // Every reported field survives .gltf -> .glb -> .gltf.
    let strip = |mut v: Value| {
        for k in ["file", "size", "container", "load_ms"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    let a = strip(json(&run([
        "inspect".as_ref(),
        "--json".as_ref(),
        src.as_os_str(),
    ])));
    let b = strip(json(&run([
        "inspect".as_ref(),
        "--json".as_ref(),
        back.as_os_str(),
    ])));
    assert_eq!(a, b);

    // An existing output is kept unless --force; the input is never overwritten.
    let before = std::fs::read(&glb).unwrap();
    let out = run([
        "convert".as_ref(),
        back.as_os_str(),
        "-o".as_ref(),
        glb.as_os_str(),
    ]);
    assert_one_line_failure(&out, 2, "--force");
    assert_eq!(std::fs::read(&glb).unwrap(), before);
    let out = run([
        "convert".as_ref(),
        glb.as_os_str(),
        "-o".as_ref(),
        glb.as_os_str(),
        "--force".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "input");
    let out = run([
        "convert".as_ref(),
        back.as_os_str(),
        "--output".as_ref(),
        glb.as_os_str(),
        "--force".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);

    let out = run([
        "convert".as_ref(),
        src.as_os_str(),
        "-o".as_ref(),
        dir.path().join("x.obj").as_os_str(),
    ]);
    assert_one_line_failure(&out, 2, ".obj");
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn render_writes_png_and_depth() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("valid/random-small.gltf");
    let png = dir.path().join("r.png");
    let depth = dir.path().join("d.png");
    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        png.as_os_str(),
        "--width".as_ref(),
        "12".as_ref(),
        "--height".as_ref(),
        "8".as_ref(),
        "--backend".as_ref(),
        "cpu".as_ref(),
        "--depth".as_ref(),
        depth.as_os_str(),
        "--bit-depth".as_ref(),
        "16".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.contains("rays/s"), "{}", out.stdout);
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let reader = dec.read_info().unwrap();
    let info = reader.info();
    assert_eq!((info.width, info.height), (12, 8));
    assert_eq!(info.bit_depth, png::BitDepth::Sixteen);
    assert!(info.srgb.is_some());
    assert!(depth.exists());

    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        png.as_os_str(),
        "--width".as_ref(),
        "4".as_ref(),
        "--height".as_ref(),
        "4".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "--force");
    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        dir.path().join("y.png").as_os_str(),
        "--spp".as_ref(),
        "2".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "--spp");
    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        dir.path().join("y.gif").as_os_str(),
    ]);
    assert_one_line_failure(&out, 2, "--turntable");
}

/// `--png-compression` changes the file, never the pixels; `--timings` prints every phase.
#[test]
fn png_compression_and_timings() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("valid/two-spheres.gltf");
    let mut files = Vec::new();
    for level in ["fast", "balanced", "smallest"] {
        let png = dir.path().join(format!("{level}.png"));
        let out = run([
            "render".as_ref(),
            f.as_os_str(),
            "-o".as_ref(),
            png.as_os_str(),
            "--width".as_ref(),
            "48".as_ref(),
            "--height".as_ref(),
            "32".as_ref(),
            "--backend".as_ref(),
            "cpu".as_ref(),
            "--png-compression".as_ref(),
            level.as_ref(),
            "--timings".as_ref(),
        ]);
        assert_eq!(out.code, 0, "{}", out.stderr);
        let line = out
            .stderr
            .lines()
            .find(|l| l.starts_with("timings: "))
            .unwrap_or_else(|| panic!("no timings line in {:?}", out.stderr));
        for phase in [
            "read", "parse", "decode", "validate", "prepare", "render", "encode", "write",
        ] {
            assert!(line.contains(&format!("{phase} ")), "{phase}: {line}");
        }
        files.push(png);
    }
    let fast = read_rgb8(&files[0]);
    for other in &files[1..] {
        assert_eq!(read_rgb8(other), fast, "{}", other.display());
    }
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    assert!(size(&files[2]) <= size(&files[0]));
    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        dir.path().join("x.png").as_os_str(),
        "--png-compression".as_ref(),
        "tiny".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "--png-compression");
}

/// An 8-bit RGB PNG's pixels, row-major, in [0, 1].
fn read_rgb8(path: &Path) -> Vec<[f32; 3]> {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.color_type, info.bit_depth),
        (png::ColorType::Rgb, png::BitDepth::Eight)
    );
    buf[..info.buffer_size()]
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]].map(|v| v as f32 / 255.0))
        .collect()
}

/// README's first command (issue 11) renders the shipped demo asset, and the picture shows what
/// a neural asset is: rendered small on the CPU from the asset's camera and from azimuth 250,
/// the object covers a quarter of the frame or more, is shaded (a spread of brightness over
/// it) and has a highlight (near-white pixels, which its orange diffuse colour cannot make)
/// that moves with the camera. The torus is symmetric about Z, so its silhouette stays put
/// while the highlight pixels change.
#[test]
fn readme_first_command_renders_the_demo_asset() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let first = readme
        .lines()
        .skip_while(|l| !l.starts_with("```"))
        .nth(1)
        .expect("README has a code block");
    let words: Vec<&str> = first.split_whitespace().collect();
    assert!(
        words.len() == 8
            && words[..5] == ["cargo", "run", "--release", "--", "render"]
            && words[6] == "-o",
        "README's first command is not `cargo run --release -- render ASSET -o OUT.png`: {first:?}"
    );
    let asset = root().join(words[5]);
    assert!(asset.is_file(), "{} is missing", asset.display());
    let dir = tempfile::tempdir().unwrap();
    let render = |azim: Option<&str>| {
        let png = dir
            .path()
            .join(format!("{}.png", azim.unwrap_or("default")));
        let mut args: Vec<std::ffi::OsString> = vec![
            "render".into(),
            asset.clone().into(),
            "-o".into(),
            png.clone().into(),
        ];
        for a in ["--width", "96", "--height", "96", "--backend", "cpu"] {
            args.push(a.into());
        }
        if let Some(a) = azim {
            args.extend(["--azim".into(), a.into()]);
        }
        let out = run(&args);
        assert_eq!(out.code, 0, "{}", out.stderr);
        read_rgb8(&png)
    };
    let views = [render(None), render(Some("250"))];
    let background = views[0][0];
    let object = |px: &[[f32; 3]]| -> Vec<bool> {
        px.iter()
            .map(|p| (0..3).any(|c| (p[c] - background[c]).abs() > 0.05))
            .collect()
    };
    let highlight =
        |px: &[[f32; 3]]| -> Vec<bool> { px.iter().map(|p| p.iter().all(|&v| v > 0.6)).collect() };
    let count = |m: &[bool]| m.iter().filter(|&&b| b).count();
    let iou = |a: &[bool], b: &[bool]| {
        let both = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
        let either = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
        both as f32 / either.max(1) as f32
    };
    let masks: Vec<Vec<bool>> = views.iter().map(|v| object(v)).collect();
    let spots: Vec<Vec<bool>> = views.iter().map(|v| highlight(v)).collect();
    for (v, (px, mask)) in views.iter().zip(&masks).enumerate() {
        let covered = count(mask) as f32 / mask.len() as f32;
        assert!(
            covered > 0.25,
            "view {v}: the object covers {covered} of the frame"
        );
        let mut luma: Vec<f32> = px
            .iter()
            .zip(mask)
            .filter(|(_, &m)| m)
            .map(|(p, _)| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
            .collect();
        luma.sort_by(f32::total_cmp);
        let spread = luma[luma.len() * 9 / 10] - luma[luma.len() / 10];
        assert!(
            spread > 0.15,
            "view {v}: flat colour (brightness spread {spread})"
        );
        assert!(
            count(&spots[v]) >= 4,
            "view {v}: no highlight ({} near-white pixels)",
            count(&spots[v])
        );
    }
    let silhouette = iou(&masks[0], &masks[1]);
    assert!(silhouette > 0.95, "the silhouette moved: IoU {silhouette}");
    let spot = iou(&spots[0], &spots[1]);
    assert!(spot < 0.5, "the highlight did not move: IoU {spot}");
}

#[test]
fn turntable_writes_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("valid/no-optional.gltf");
    let pattern = dir.path().join("frames_%04d.png");
    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        pattern.as_os_str(),
        "--turntable".as_ref(),
        "3".as_ref(),
        "--width".as_ref(),
        "6".as_ref(),
        "--height".as_ref(),
        "6".as_ref(),
        "--backend".as_ref(),
        "cpu".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    for i in 0..3 {
        assert!(dir.path().join(format!("frames_{i:04}.png")).exists());
    }
    let gif = dir.path().join("t.gif");
    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        gif.as_os_str(),
        "--turntable".as_ref(),
        "2".as_ref(),
        "--width".as_ref(),
        "6".as_ref(),
        "--height".as_ref(),
        "6".as_ref(),
        "--backend".as_ref(),
        "cpu".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(&std::fs::read(&gif).unwrap()[..3], b"GIF");
}

#[test]
fn bad_arguments_are_one_line() {
    assert_one_line_failure(&run(["frobnicate"]), 2, "frobnicate");
    let f = fixture("valid/no-optional.gltf");
    let out = run(["inspect".as_ref(), f.as_os_str(), "--bogus".as_ref()]);
    assert_one_line_failure(&out, 2, "--bogus");
    let out = run([
        "render".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        "x.png".as_ref(),
        "--lookat".as_ref(),
        "1,2".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "--lookat");
    let out = run(["--help"]);
    assert_eq!(out.code, 0);
    assert!(out.stdout.contains("inspect"));
}

#[test]
fn mesh_exports_the_stored_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("valid/all-optional.gltf");
    for ext in ["obj", "ply", "glb"] {
        let out_path = dir.path().join(format!("m.{ext}"));
        let out = run([
            "mesh".as_ref(),
            f.as_os_str(),
            "-o".as_ref(),
            out_path.as_os_str(),
        ]);
        assert_eq!(out.code, 0, "{ext}: {}", out.stderr);
        assert!(out.stdout.contains("8 vertices, 6 faces"), "{}", out.stdout);
        assert!(out_path.exists());
    }
    let obj = std::fs::read_to_string(dir.path().join("m.obj")).unwrap();
    assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 8);
    assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 6);
    // The .glb is still a neural asset the reader loads.
    let glb = dir.path().join("m.glb");
    let out = run(["validate".as_ref(), glb.as_os_str()]);
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);

    let out = run([
        "mesh".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        glb.as_os_str(),
        "--up".as_ref(),
        "z".as_ref(),
        "--force".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "--up z");
    let f = fixture("valid/no-optional.gltf");
    let out = run([
        "mesh".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        dir.path().join("n.obj").as_os_str(),
    ]);
    assert_one_line_failure(&out, 2, "no mesh");
}

#[test]
fn reconstruct_writes_an_asset_that_loads() {
    let dir = tempfile::tempdir().unwrap();
    let f = fixture("valid/all-optional.gltf");
    let out_path = dir.path().join("r.gltf");
    let out = run([
        "reconstruct".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        out_path.as_os_str(),
        "--resolution".as_ref(),
        "12".as_ref(),
        "--backend".as_ref(),
        "cpu".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.contains("resolution 12"), "{}", out.stdout);
    let out = run(["validate".as_ref(), out_path.as_os_str()]);
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    let out = run([
        "reconstruct".as_ref(),
        f.as_os_str(),
        "-o".as_ref(),
        dir.path().join("x.gltf").as_os_str(),
        "--resolution".as_ref(),
        "1".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "--resolution");
}

#[test]
fn adapters_lists_and_names_the_auto_choice() {
    let out = run(["adapters", "--json"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let v = json(&out);
    assert!(v["adapters"].is_array());
    assert!(v["auto"].as_str().is_some_and(|s| !s.is_empty()));
}

#[test]
fn no_vulkan_loader_noise_without_xdg_runtime_dir() {
    // Mesa's loader prints an "error:" line of its own when XDG_RUNTIME_DIR is unset.
    let out = Command::new(env!("CARGO_BIN_EXE_nerf-asset"))
        .arg("adapters")
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
}

#[test]
fn synth_bake_and_check_density_agree() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = dir.path().join("sphere.gltf");
    let out = run([
        "synth".as_ref(),
        "sphere".as_ref(),
        "-o".as_ref(),
        sphere.as_os_str(),
        "--backend".as_ref(),
        "cpu".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let out = run([
        "check-density".as_ref(),
        sphere.as_os_str(),
        "--backend".as_ref(),
        "cpu".as_ref(),
        "--nodes-per-class".as_ref(),
        "100".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    assert!(out.stdout.contains("consistent"), "{}", out.stdout);
    let rebaked = dir.path().join("rebaked.glb");
    let out = run([
        "bake".as_ref(),
        sphere.as_os_str(),
        "-o".as_ref(),
        rebaked.as_os_str(),
        "--density-shape".as_ref(),
        "16".as_ref(),
        "--distance-shape".as_ref(),
        "8".as_ref(),
        "--backend".as_ref(),
        "cpu".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let v = json(&run([
        "inspect".as_ref(),
        "--json".as_ref(),
        rebaked.as_os_str(),
    ]));
    assert_eq!(
        v["nodes"][0]["density"]["shape"],
        serde_json::json!([16, 16, 16])
    );
    let out = run([
        "synth".as_ref(),
        "cube".as_ref(),
        "-o".as_ref(),
        dir.path().join("c.gltf").as_os_str(),
    ]);
    assert_one_line_failure(&out, 2, "cube");
}

/// Every invalid fixture: `validate` exits 1 with the manifest's code at its path; `inspect`
/// exits 2 with one line naming the file.
#[test]
fn invalid_fixtures_fail_cleanly() {
    let dir = fixture("invalid");
    let manifest: Value = serde_json::from_slice(
        &std::fs::read(dir.join("MANIFEST.json")).expect("fixtures/invalid/MANIFEST.json"),
    )
    .unwrap();
    let files = manifest["files"].as_array().expect("files array");
    assert!(files.len() >= 5, "only {} invalid fixtures", files.len());
    for entry in files {
        let name = entry["file"].as_str().unwrap();
        let f = dir.join(name);
        let out = run(["inspect".as_ref(), f.as_os_str()]);
        assert_one_line_failure(&out, 2, name);

        let out = run(["validate".as_ref(), "--json".as_ref(), f.as_os_str()]);
        let code = entry["code"].as_str().unwrap();
        if out.code == 2 {
            // Not readable at all (e.g. an I/O-level failure): still one line.
            assert_one_line_failure(&out, 2, name);
            continue;
        }
        assert_eq!(out.code, 1, "{name}: {}", out.stderr);
        let v = json(&out);
        let msgs = v["issues"]["messages"].as_array().unwrap();
        let path = entry["path"].as_str().unwrap_or("");
        assert!(
            msgs.iter().any(|m| m["code"] == code && m["path"] == path),
            "{name}: expected {code} at {path:?}, got {msgs:?}"
        );
    }
}

/// Whether a wgpu adapter exists; without one the caller skips loudly, unless CI demands a
/// GPU (`NERF_ASSET_REQUIRE_GPU=1`), where that is a failure.
fn have_adapter(test: &str) -> bool {
    let v = json(&run(["adapters", "--json"]));
    let n = v["adapters"].as_array().map_or(0, |a| a.len());
    if n == 0 {
        assert!(
            std::env::var("NERF_ASSET_REQUIRE_GPU").map_or(true, |v| v != "1"),
            "NERF_ASSET_REQUIRE_GPU=1 but no wgpu adapter"
        );
        eprintln!("SKIPPED {test} on wgpu: NO GPU ADAPTER");
    }
    n > 0
}

fn bench_json(backend: &str) -> Value {
    let f = fixture("valid/two-spheres.gltf");
    let out = run([
        "bench".as_ref(),
        f.as_os_str(),
        "--backend".as_ref(),
        backend.as_ref(),
        "--points".as_ref(),
        "512".as_ref(),
        "--width".as_ref(),
        "24".as_ref(),
        "--height".as_ref(),
        "16".as_ref(),
        "--reps".as_ref(),
        "2".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr.contains("benchmarked") && out.stderr.contains("frames/s"),
        "summary line missing: {}",
        out.stderr
    );
    let v = json(&out);
    let stages: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(
        stages,
        [
            "encode",
            "spatial",
            "vdep",
            "query",
            "density probe",
            "occupancy",
            "render"
        ]
    );
    for s in v["stages"].as_array().unwrap() {
        assert!(s["per_s"].as_f64().unwrap() > 0.0, "{s}");
        assert_eq!(s["runs_ms"].as_array().unwrap().len(), 2, "{s}");
        if cfg!(target_os = "linux") {
            assert!(s["cpu_ms"].as_f64().is_some_and(|c| c >= 0.0), "{s}");
        }
    }
    let render = &v["stages"][6];
    assert_eq!(render["items"], 24 * 16);
    // 512 points: the density probe runs on the nearest cube, 8^3.
    assert_eq!(v["stages"][4]["items"], 512);
    assert!(v["render"]["samples_evaluated"].as_u64().unwrap() > 0);
    v
}

#[test]
fn bench_reports_every_stage_on_the_cpu() {
    let v = bench_json("cpu");
    assert!(v["backend"].as_str().unwrap().starts_with("cpu"), "{v}");
    assert!(v["stages"][6]["gpu_ms"].is_null());

    let f = fixture("valid/two-spheres.gltf");
    let out = run([
        "bench".as_ref(),
        f.as_os_str(),
        "--backend".as_ref(),
        "cpu".as_ref(),
        "--points".as_ref(),
        "64".as_ref(),
        "--width".as_ref(),
        "8".as_ref(),
        "--height".as_ref(),
        "8".as_ref(),
        "--reps".as_ref(),
        "1".as_ref(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    for needle in ["stage", "throughput", "density probe", "render", "rays/s"] {
        assert!(out.stdout.contains(needle), "{needle}: {}", out.stdout);
    }
    let last = out.stdout.lines().last().unwrap();
    assert!(
        last.starts_with("benchmarked") && last.contains("8x8 frame"),
        "{last}"
    );
}

#[test]
fn bench_on_wgpu_names_the_adapter_and_gpu_time() {
    if !have_adapter("bench_on_wgpu_names_the_adapter_and_gpu_time") {
        return;
    }
    let v = bench_json("wgpu");
    assert!(v["backend"].as_str().unwrap().starts_with("wgpu"), "{v}");
    // GPU time is reported exactly when the adapter has timestamp queries.
    let ts = v["timestamps"].as_bool().unwrap();
    assert_eq!(!v["stages"][6]["gpu_ms"].is_null(), ts, "{v}");
}

#[test]
fn bench_bad_flags_exit_2() {
    let f = fixture("valid/two-spheres.gltf");
    for (flag, value, needle) in [
        ("--points", "0", "--points"),
        // The old spelling still parses, and the message names the new one.
        ("--samples", "0", "--points"),
        ("--spp", "2", "--spp"),
        ("--reps", "0", "--reps"),
        ("--backend", "tpu", "tpu"),
        ("--bogus", "1", "see --help"),
    ] {
        let out = run([
            "bench".as_ref(),
            f.as_os_str(),
            flag.as_ref(),
            value.as_ref(),
        ]);
        assert_one_line_failure(&out, 2, needle);
    }
    let out = run(["bench", "no-such-file.gltf", "--backend", "cpu"]);
    assert_one_line_failure(&out, 2, "no-such-file.gltf");
}

#[test]
fn compare_cpu_with_itself_passes_and_writes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("cmp");
    let f = fixture("valid/no-optional.gltf");
    let out = run([
        "compare".as_ref(),
        f.as_os_str(),
        "--backend-a".as_ref(),
        "cpu".as_ref(),
        "--backend-b".as_ref(),
        "cpu".as_ref(),
        "--width".as_ref(),
        "16".as_ref(),
        "--height".as_ref(),
        "12".as_ref(),
        "--points".as_ref(),
        "256".as_ref(),
        "-o".as_ref(),
        out_dir.as_os_str(),
    ]);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    for stage in [
        "hash_indices",
        "encode",
        "spatial",
        "view",
        "occupancy",
        "distance",
        "density_nodes",
        "baked_density",
        "render",
        "render_depth",
        "render_stats",
    ] {
        assert!(out.stdout.contains(stage), "{stage}: {}", out.stdout);
    }
    assert!(!out.stdout.contains("FAIL"), "{}", out.stdout);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap())
            .unwrap();
    let rows = report["results"].as_array().unwrap();
    assert_eq!(rows.len(), 11);
    // The same backend on both sides agrees exactly.
    assert!(rows
        .iter()
        .all(|r| r["pass"] == true && r["max"].as_f64() == Some(0.0)));
    for name in [
        "no-optional-gltf-render-actual.png",
        "no-optional-gltf-render-difference.png",
        "no-optional-gltf-density-difference.png",
    ] {
        assert!(out_dir.join(name).is_file(), "{name} missing");
    }
}

#[test]
fn compare_bad_inputs_exit_2() {
    let out = run(["compare", "no-such-dir", "--backend-b", "cpu"]);
    assert_one_line_failure(&out, 2, "no-such-dir");
    let f = fixture("valid/no-optional.gltf");
    let out = run([
        "compare".as_ref(),
        f.as_os_str(),
        "--width".as_ref(),
        "0".as_ref(),
    ]);
    assert_one_line_failure(&out, 2, "--width");
    let out = run(["compare"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
}

// ---- One consistent command line (issue 11): -o/--output, old spellings, kinds, negative
// numbers, exit codes in the help, query's table layouts.

fn text(p: &Path) -> String {
    p.display().to_string()
}

fn fixture_str(name: &str) -> String {
    text(&fixture(name))
}

/// Writes `rows` of x,y,z to a .csv with a header.
fn write_csv3(path: &Path, rows: &[[f32; 3]]) {
    let mut s = String::from("x,y,z\n");
    for r in rows {
        s.push_str(&format!("{},{},{}\n", r[0], r[1], r[2]));
    }
    std::fs::write(path, s).unwrap();
}

const POINTS: [[f32; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [-0.25, 0.5, -0.125],
    [0.3, -0.6, 0.2],
    [-0.9, -0.1, 0.45],
];
const DIRS: [[f32; 3]; 4] = [
    [1.0, 0.0, 0.0],
    [0.0, -3.0, 4.0],
    [-1.0, -1.0, 0.0],
    [0.0, 0.0, -2.0],
];

#[test]
fn every_writing_command_takes_dash_o_and_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| text(&dir.path().join(name));
    let (pts, dirs) = (d("p.csv"), d("d.csv"));
    write_csv3(Path::new(&pts), &POINTS);
    write_csv3(Path::new(&dirs), &DIRS);
    let small = fixture_str("valid/random-small.gltf");
    let mesh = fixture_str("valid/all-optional.gltf");
    let sphere = fixture_str("valid/sphere.gltf");
    // (command line without the output flag, output path)
    let cases: Vec<(Vec<String>, String)> = vec![
        (vec!["convert".into(), small.clone()], d("c.glb")),
        (
            [
                "render",
                &small,
                "--width",
                "4",
                "--height",
                "4",
                "--backend",
                "cpu",
            ]
            .map(String::from)
            .to_vec(),
            d("r.png"),
        ),
        (
            [
                "query",
                &small,
                "--points",
                &pts,
                "--dirs",
                &dirs,
                "--backend",
                "cpu",
            ]
            .map(String::from)
            .to_vec(),
            d("q.csv"),
        ),
        (
            [
                "bake",
                &small,
                "--density-shape",
                "4",
                "--distance-shape",
                "4",
                "--backend",
                "cpu",
            ]
            .map(String::from)
            .to_vec(),
            d("b.gltf"),
        ),
        (vec!["mesh".into(), mesh.clone()], d("m.obj")),
        (
            [
                "reconstruct",
                &small,
                "--resolution",
                "6",
                "--backend",
                "cpu",
            ]
            .map(String::from)
            .to_vec(),
            d("rc.obj"),
        ),
        (
            [
                "calibrate",
                &sphere,
                "--sampled-nodes",
                "32",
                "--backend",
                "cpu",
            ]
            .map(String::from)
            .to_vec(),
            d("conventions.json"),
        ),
        (
            [
                "compare",
                &small,
                "--backend-a",
                "cpu",
                "--backend-b",
                "cpu",
                "--width",
                "4",
                "--height",
                "4",
                "--points",
                "16",
            ]
            .map(String::from)
            .to_vec(),
            d("cmp"),
        ),
    ];
    for (i, (args, out)) in cases.iter().enumerate() {
        let command = &args[0];
        let help = run([command.as_str(), "--help"]);
        assert!(
            help.stdout.contains("-o, --output"),
            "{command} --help: {}",
            help.stdout
        );
        // Alternate the short and long spellings.
        let flag = if i % 2 == 0 { "-o" } else { "--output" };
        let mut a = args.clone();
        a.extend([flag.to_string(), out.clone()]);
        let r = run(&a);
        assert_eq!(r.code, 0, "{a:?}: {}", r.stderr);
        assert!(Path::new(out).exists(), "{a:?} wrote nothing at {out}");
        // Every file output survives a second run without --force, byte for byte (compare's
        // output is a report directory, the latest run's evidence, replaced each run).
        if command != "compare" {
            let before = std::fs::read(out).unwrap();
            let r = run(&a);
            assert_one_line_failure(&r, 2, "--force");
            assert_eq!(std::fs::read(out).unwrap(), before, "{a:?} replaced {out}");
        }
    }
    assert!(dir.path().join("cmp/report.json").is_file());
    let synth_out = d("s.gltf");
    let r = run([
        "synth",
        "sphere",
        "--output",
        &synth_out,
        "--backend",
        "cpu",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(Path::new(&synth_out).exists());
    let before = std::fs::read(&synth_out).unwrap();
    let r = run(["synth", "sphere", "-o", &synth_out, "--backend", "cpu"]);
    assert_one_line_failure(&r, 2, "--force");
    assert_eq!(std::fs::read(&synth_out).unwrap(), before);
    assert!(run(["synth", "--help"]).stdout.contains("-o, --output"));
}

#[test]
fn old_spellings_still_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| text(&dir.path().join(name));
    let small = fixture_str("valid/random-small.gltf");
    let sphere = fixture_str("valid/sphere.gltf");
    let pts = d("p.csv");
    write_csv3(Path::new(&pts), &POINTS);

    // query --out is a visible alias; the others are hidden.
    let q = d("q.json");
    let r = run([
        "query",
        &small,
        "--points",
        &pts,
        "--out",
        &q,
        "--backend",
        "cpu",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(Path::new(&q).exists());
    assert!(run(["query", "--help"]).stdout.contains("--out"));
    // convert IN OUT, the positional spelling; not together with -o.
    let c = d("c.glb");
    let r = run(["convert", &small, &c]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = run(["convert", &small, &d("x.glb"), "-o", &d("y.glb")]);
    assert_one_line_failure(&r, 2, "cannot be used with");
    let r = run(["convert", &small]);
    assert_one_line_failure(&r, 2, "--output");
    // calibrate --write-conventions and --samples.
    let cj = d("c.json");
    let r = run([
        "calibrate",
        &sphere,
        "--samples",
        "32",
        "--write-conventions",
        &cj,
        "--backend",
        "cpu",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(std::fs::read_to_string(&cj).unwrap().contains("grid_mode"));
    // check-density --samples.
    let r = run([
        "check-density",
        &sphere,
        "--samples",
        "16",
        "--backend",
        "cpu",
    ]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    // compare --out.
    let cmp = d("cmp");
    let r = run([
        "compare",
        &small,
        "--backend-a",
        "cpu",
        "--backend-b",
        "cpu",
        "--width",
        "4",
        "--height",
        "4",
        "--points",
        "16",
        "--out",
        &cmp,
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(Path::new(&cmp).join("report.json").is_file());
    // The help shows only the new names, which say what is sampled.
    for (command, new, old) in [
        ("bench", "--points", "--samples"),
        ("check-density", "--nodes-per-class", "--samples"),
        ("calibrate", "--sampled-nodes", "--samples"),
        ("calibrate", "--output", "--write-conventions"),
        ("compare", "--output", "--out "),
    ] {
        let h = run([command, "--help"]).stdout;
        assert!(h.contains(new), "{command}: {h}");
        assert!(!h.contains(old), "{command} shows {old}: {h}");
    }
    // convert's positional OUT is hidden: the help names only -o/--output.
    let h = run(["convert", "--help"]).stdout;
    assert!(h.contains("-o, --output <OUT>"), "{h}");
    assert!(!h.contains("[OUT]"), "{h}");
}

#[test]
fn synth_help_lists_the_kinds_with_descriptions() {
    let h = run(["synth", "--help"]);
    assert_eq!(h.code, 0);
    for (kind, words) in [
        ("random", "Seeded random"),
        ("sphere", "radius 0.5"),
        ("two-spheres", "flipped Z"),
        ("torus", "Z axis"),
        ("highlight", "view-dependent highlight"),
    ] {
        let line = h
            .stdout
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("- {kind}:")))
            .unwrap_or_else(|| panic!("{kind} missing from synth --help:\n{}", h.stdout));
        assert!(line.contains(words), "{line}");
    }
    let short = run(["synth", "-h"]).stdout;
    assert!(
        short.contains("[possible values: random, sphere, two-spheres, torus, highlight]"),
        "{short}"
    );
    let r = run(["synth", "cube", "-o", "c.gltf"]);
    assert_one_line_failure(&r, 2, "'cube'");
}

#[test]
fn negative_numbers_are_values() {
    let dir = tempfile::tempdir().unwrap();
    let small = fixture_str("valid/random-small.gltf");
    let render = |extra: &[&str], name: &str| {
        let out = text(&dir.path().join(name));
        let mut a: Vec<String> = [
            "render", &small, "-o", &out, "--width", "4", "--height", "4",
        ]
        .map(String::from)
        .to_vec();
        a.extend(["--backend", "cpu"].map(String::from));
        a.extend(extra.iter().map(|s| s.to_string()));
        run(&a)
    };
    // The issue's example, then every signed option at once, `--opt -x` and `--opt=-x`.
    let r = render(&["--elev", "-10", "--unclamped"], "a.png");
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = render(
        &[
            "--elev",
            "-10.5",
            "--azim",
            "-45",
            "--lookat",
            "-0.1,0,-0.2",
            "--exposure",
            "-1",
            "--unclamped",
        ],
        "b.png",
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = render(
        &["--azim=-90", "--exposure=-0.5", "--elev", "-1e1"],
        "c.png",
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    // Negative values that are out of range get our message, not "unexpected argument".
    for (flag, value) in [
        ("--dist", "-1"),
        ("--gamma", "-2.2"),
        ("--fov", "-30"),
        ("--color-temperature", "-6500"),
        ("--background", "-0.5,0,0"),
    ] {
        let r = render(&[flag, value], "bad.png");
        assert_one_line_failure(&r, 2, flag);
        assert!(!r.stderr.contains("unexpected argument"), "{}", r.stderr);
    }
    // A flag after a numeric option is still a flag, not its value.
    let r = render(&["--elev", "--unclamped"], "d.png");
    assert_one_line_failure(&r, 2, "--elev");
}

#[test]
fn top_level_help_states_the_exit_codes() {
    for flag in ["--help", "-h"] {
        let h = run([flag]);
        assert_eq!(h.code, 0);
        for needle in [
            "Exit codes:",
            "0    success",
            "1    validation errors found",
            "2    could not run",
            "130  interrupted by Ctrl-C",
        ] {
            assert!(
                h.stdout.contains(needle),
                "{flag}: {needle:?} in {}",
                h.stdout
            );
        }
    }
}

/// The arrays of an .npz, read with zip + npyz directly (not through the writer's crate).
fn npz_arrays(path: &Path) -> Vec<(String, Vec<u64>, Vec<f32>)> {
    let file = std::fs::File::open(path).unwrap();
    let mut zip = zip::ZipArchive::new(file).unwrap();
    (0..zip.len())
        .map(|i| {
            let entry = zip.by_index(i).unwrap();
            let name = entry.name().strip_suffix(".npy").unwrap().to_string();
            let npy = npyz::NpyFile::new(entry).unwrap();
            assert_eq!(npy.dtype().descr(), "'<f4'", "{name}");
            let shape = npy.shape().to_vec();
            (name, shape, npy.into_vec::<f32>().unwrap())
        })
        .collect()
}

#[test]
fn query_writes_named_columns_and_an_npz_of_named_arrays() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    let f = fixture_str("valid/two-spheres.gltf");
    write_csv3(&d("p.csv"), &POINTS);
    write_csv3(&d("d.csv"), &DIRS);
    for ext in ["csv", "json", "npz", "npy"] {
        let r = run([
            "query",
            &f,
            "--points",
            &text(&d("p.csv")),
            "--dirs",
            &text(&d("d.csv")),
            "-o",
            &text(&d(&format!("q.{ext}"))),
            "--backend",
            "cpu",
        ]);
        assert_eq!(r.code, 0, "{ext}: {}", r.stderr);
    }
    // CSV: a header naming every column.
    let csv = std::fs::read_to_string(d("q.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f32>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), POINTS.len());
    let inspect = json(&run(["inspect", "--json", &f]));
    let spatial = inspect["nodes"][0]["spatial_mlp"]["sizes"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .as_u64()
        .unwrap() as usize;
    let vdep = inspect["nodes"][0]["vdep_mlp"]["sizes"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .as_u64()
        .unwrap() as usize;
    let feats = spatial - 4;
    let mut want: Vec<String> = ["x", "y", "z", "dx", "dy", "dz"].map(String::from).to_vec();
    want.extend((0..spatial).map(|i| format!("s{i}")));
    want.extend(["sigma", "diffuse_r", "diffuse_g", "diffuse_b"].map(String::from));
    want.extend((0..feats).map(|i| format!("f{i}")));
    want.extend((0..vdep).map(|i| format!("v{i}")));
    want.extend(["color_r", "color_g", "color_b"].map(String::from));
    assert_eq!(header, want);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();

    // NPZ: one named array per group; the values are the CSV's.
    let arrays = npz_arrays(&d("q.npz"));
    let n = POINTS.len() as u64;
    let shapes: Vec<(&str, Vec<u64>)> = arrays
        .iter()
        .map(|(name, shape, _)| (name.as_str(), shape.clone()))
        .collect();
    assert_eq!(
        shapes,
        vec![
            ("point", vec![n, 3]),
            ("dir", vec![n, 3]),
            ("spatial", vec![n, spatial as u64]),
            ("sigma", vec![n]),
            ("diffuse", vec![n, 3]),
            ("features", vec![n, feats as u64]),
            ("vdep", vec![n, vdep as u64]),
            ("color", vec![n, 3]),
        ]
    );
    let firsts = ["x", "dx", "s0", "sigma", "diffuse_r", "f0", "v0", "color_r"];
    for ((name, shape, data), first) in arrays.iter().zip(firsts) {
        let k = shape.get(1).copied().unwrap_or(1) as usize;
        for (i, row) in rows.iter().enumerate() {
            let c = col(first);
            assert_eq!(&data[i * k..(i + 1) * k], &row[c..c + k], "{name} row {i}");
        }
    }
    // The points are the input's, the directions normalized.
    assert_eq!(&arrays[0].2[5..9], &[-0.125, 0.3, -0.6, 0.2]);
    assert_eq!(&arrays[1].2[3..6], &[0.0, -0.6, 0.8]);

    // JSON: named fields, sigma a number.
    let v: Value = serde_json::from_str(&std::fs::read_to_string(d("q.json")).unwrap()).unwrap();
    let first = v[0].as_object().unwrap();
    assert_eq!(
        first.keys().map(String::as_str).collect::<Vec<_>>(),
        ["point", "dir", "spatial", "sigma", "diffuse", "features", "vdep", "color"]
    );
    assert_eq!(
        first["sigma"].as_f64().unwrap() as f32,
        rows[0][col("sigma")]
    );

    // NPY: (N, C), the CSV's columns in order.
    let npy = npyz::NpyFile::new(std::fs::File::open(d("q.npy")).unwrap()).unwrap();
    assert_eq!(npy.shape(), &[n, header.len() as u64]);
    let flat: Vec<f32> = npy.into_vec().unwrap();
    assert_eq!(flat, rows.concat());

    // The help documents every layout.
    let h = run(["query", "--help"]).stdout;
    for needle in [
        ".npz",
        "np.load",
        "sigma (N,)",
        ".npy",
        "header row",
        "-o, --output",
    ] {
        assert!(h.contains(needle), "{needle:?} in {h}");
    }
    python_reads_the_npz(&d("q.npz"), &arrays);
}

/// With a python3 that has numpy (not required: skipped loudly without), `np.load` gives a
/// dict with the same names and shapes.
/// numpy reads the `.npz` as the arrays written. With `NERF_ASSET_PYTHON` set (`cargo xtask
/// test` sets it to the Python stage's venv) any failure fails the test; without it a
/// `python3` lacking numpy skips, saying so.
fn python_reads_the_npz(path: &Path, arrays: &[(String, Vec<u64>, Vec<f32>)]) {
    let required = std::env::var("NERF_ASSET_PYTHON").ok();
    let python = required.clone().unwrap_or_else(|| "python3".into());
    let script = "import sys, numpy as np\n\
        z = np.load(sys.argv[1])\n\
        d = dict(z)\n\
        print(';'.join(f'{k}:{v.dtype}:{\",\".join(map(str, v.shape))}' for k, v in d.items()))\n\
        print(repr(float(d['sigma'][1])))\n";
    let out = Command::new(&python)
        .args(["-c", script])
        .arg(path)
        .output();
    match out {
        Ok(o) if o.status.success() => {
            let text = String::from_utf8_lossy(&o.stdout);
            let mut lines = text.lines();
            let want: Vec<String> = arrays
                .iter()
                .map(|(name, shape, _)| {
                    let dims: Vec<String> = shape.iter().map(u64::to_string).collect();
                    format!("{name}:float32:{}", dims.join(","))
                })
                .collect();
            assert_eq!(lines.next().unwrap(), want.join(";"));
            let sigma: f64 = lines.next().unwrap().parse().unwrap();
            assert_eq!(sigma as f32, arrays[3].2[1]);
        }
        Ok(o) if required.is_some() => panic!(
            "NERF_ASSET_PYTHON={python}: numpy could not read {} ({}): {}",
            path.display(),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) if required.is_some() => panic!("NERF_ASSET_PYTHON={python}: could not run: {e}"),
        _ => eprintln!("SKIPPED the numpy check of query's .npz: {python} with numpy not found (set NERF_ASSET_PYTHON)"),
    }
}

#[test]
fn serve_refuses_a_missing_path_and_a_taken_port_in_one_line() {
    let out = run(["serve", "no/such/dir", "--port", "0"]);
    assert_one_line_failure(&out, 2, "no/such/dir");
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port().to_string();
    let valid = fixture("valid");
    let out = run(["serve", valid.to_str().unwrap(), "--port", &port]);
    assert_one_line_failure(&out, 2, &format!("127.0.0.1:{port}"));
}
