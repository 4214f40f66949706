//! Mesh module tests: reconstruction of an analytic sphere (accuracy, topology), simplification,
//! and OBJ / PLY / GLB exports read back by independent readers and the Khronos validator.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Vec3;
use nerf_asset_core::Backend as _;
use serde_json::{json, Value};

use super::*;

const RADIUS: f32 = 0.5;

/// Reconstructs the analytic sphere `0.5 - |p|` over [-1, 1]^3 at resolution `n`.
fn analytic_sphere(n: usize, target_faces: Option<usize>) -> TriMesh {
    let options = ReconstructOptions {
        resolution: n,
        target_faces,
        // Small batches, so several backend calls fill the volume.
        batch_points: 5000,
        ..Default::default()
    };
    let mut last = None;
    let mesh = reconstruct_field(
        Vec3::splat(-1.0),
        Vec3::splat(1.0),
        &options,
        |pts: &[Vec3]| Ok(pts.iter().map(|p| RADIUS - p.length()).collect()),
        &mut |p| last = Some(p),
    )
    .unwrap();
    let last = last.expect("progress was reported");
    assert_eq!(last.done, last.total);
    mesh
}

fn assert_closed_sphere(mesh: &TriMesh, what: &str) {
    let t = topology(mesh);
    assert!(t.is_closed_manifold(), "{what}: {t:?}");
    assert_eq!(t.components, 1, "{what}: {t:?}");
    assert_eq!(t.euler, 2, "{what}: {t:?}");
    assert_eq!(t.vertices, mesh.vertex_count(), "{what}: unused vertices");
    // Counter-clockwise from outside: positive volume, close to 4/3 pi r^3.
    let v = mesh.signed_volume();
    let exact = 4.0 / 3.0 * std::f64::consts::PI * f64::from(RADIUS).powi(3);
    assert!(
        (v - exact).abs() < 0.05 * exact,
        "{what}: volume {v} vs {exact}"
    );
}

#[test]
fn analytic_sphere_is_accurate_and_closed() {
    let n = 48;
    let cell = 2.0 / (n - 1) as f32;
    let mesh = analytic_sphere(n, None);
    assert!(mesh.face_count() > 1000);
    let worst = mesh
        .positions
        .iter()
        .map(|p| (Vec3::from_array(*p).length() - RADIUS).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= cell, "vertex {worst} from the sphere, cell {cell}");
    assert_closed_sphere(&mesh, "sphere");
    // Stored as f16 already: converting to the stored form and back changes nothing.
    let stored = mesh.to_stored().unwrap();
    assert_eq!(TriMesh::from_stored(&stored).unwrap(), mesh);
}

#[test]
fn surface_at_the_bbox_is_closed() {
    // A sphere larger than the bbox: the cut faces must be closed by the padding layer.
    let options = ReconstructOptions {
        resolution: 20,
        ..Default::default()
    };
    let mesh = reconstruct_field(
        Vec3::splat(-0.5),
        Vec3::splat(0.5),
        &options,
        |pts: &[Vec3]| Ok(pts.iter().map(|p| 0.7 - p.length()).collect()),
        &mut |_| {},
    )
    .unwrap();
    let t = topology(&mesh);
    assert!(t.is_closed_manifold(), "{t:?}");
    assert_eq!((t.components, t.euler), (1, 2), "{t:?}");
    let (lo, hi) = mesh.bounds().unwrap();
    assert_eq!((lo, hi), ([-0.5; 3], [0.5; 3]));
}

#[test]
fn empty_field_and_bad_options() {
    let none = reconstruct_field(
        Vec3::splat(-1.0),
        Vec3::splat(1.0),
        &ReconstructOptions {
            resolution: 8,
            ..Default::default()
        },
        |pts: &[Vec3]| Ok(vec![-1.0; pts.len()]),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(none.face_count(), 0);
    for resolution in [1, MAX_RESOLUTION + 1] {
        let e = reconstruct_field(
            Vec3::splat(-1.0),
            Vec3::splat(1.0),
            &ReconstructOptions {
                resolution,
                ..Default::default()
            },
            |pts: &[Vec3]| Ok(vec![1.0; pts.len()]),
            &mut |_| {},
        )
        .unwrap_err();
        assert!(e.to_string().contains("resolution"), "{e}");
    }
    let e = reconstruct_field(
        Vec3::splat(1.0),
        Vec3::splat(-1.0),
        &ReconstructOptions::default(),
        |pts: &[Vec3]| Ok(vec![1.0; pts.len()]),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("bbox"), "{e}");
}

#[test]
fn simplified_sphere_stays_closed() {
    let full = analytic_sphere(48, None);
    let target = 1000;
    let mesh = analytic_sphere(48, Some(target));
    assert!(
        full.face_count() > 3 * target,
        "{} faces",
        full.face_count()
    );
    let faces = mesh.face_count();
    assert!(target / 2 <= faces && faces <= target, "{faces} faces");
    assert_closed_sphere(&mesh, "simplified sphere");
}

fn sample_mesh() -> TriMesh {
    analytic_sphere(12, None)
}

#[test]
fn obj_reads_back_with_tobj() {
    let mesh = sample_mesh();
    for up in [Up::Z, Up::Y] {
        let mut bytes = Vec::new();
        export_obj(&mesh, up, &mut bytes).unwrap();
        let (models, _) =
            tobj::load_obj_buf(&mut bytes.as_slice(), &tobj::LoadOptions::default(), |_| {
                Ok(Default::default())
            })
            .unwrap();
        assert_eq!(models.len(), 1);
        let m = &models[0].mesh;
        assert_eq!(m.positions.len(), mesh.vertex_count() * 3);
        assert_eq!(m.indices.len(), mesh.face_count() * 3);
        for (i, p) in mesh.positions.iter().enumerate() {
            assert_eq!(&m.positions[i * 3..i * 3 + 3], &up.apply(*p)[..]);
        }
        let faces: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
        assert_eq!(m.indices, faces);
    }
}

#[test]
fn ply_reads_back_with_ply_rs() {
    use ply_rs::ply::Property;
    let mesh = sample_mesh();
    for up in [Up::Z, Up::Y] {
        let mut bytes = Vec::new();
        export_ply(&mesh, up, &mut bytes).unwrap();
        let ply = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new()
            .read_ply(&mut bytes.as_slice())
            .unwrap();
        let verts = &ply.payload["vertex"];
        let faces = &ply.payload["face"];
        assert_eq!(verts.len(), mesh.vertex_count());
        assert_eq!(faces.len(), mesh.face_count());
        let get = |e: &ply_rs::ply::DefaultElement, k: &str| match e[k] {
            Property::Float(v) => v,
            ref other => panic!("{k}: {other:?}"),
        };
        for (v, p) in verts.iter().zip(&mesh.positions) {
            assert_eq!([get(v, "x"), get(v, "y"), get(v, "z")], up.apply(*p));
        }
        for (f, t) in faces.iter().zip(&mesh.faces) {
            match &f["vertex_indices"] {
                Property::ListInt(l) => assert_eq!(l, &t.map(|i| i as i32).to_vec()),
                other => panic!("vertex_indices: {other:?}"),
            }
        }
    }
}

/// A minimal document with one neural node away from the origin (the transform must survive).
fn neural_document() -> Value {
    json!({
        "asset": {"version": "2.0", "generator": "nerf-asset mesh tests"},
        "extensionsUsed": ["ADOBE_nerf_asset"],
        "extensionsRequired": ["ADOBE_nerf_asset"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{
            "name": "neural",
            "translation": [1.0, 2.0, 3.0],
            "extensions": {"ADOBE_nerf_asset": {"sigma_threshold": 2.5}}
        }]
    })
}

/// Reads a GLB with the `gltf` crate: (node translation, node extension, positions, indices).
fn read_glb(bytes: &[u8]) -> ([f32; 3], Value, Vec<[f32; 3]>, Vec<u32>) {
    let gltf = gltf::Gltf::from_slice_without_validation(bytes).unwrap();
    let node = gltf.nodes().next().unwrap();
    let ext = node
        .extension_value("ADOBE_nerf_asset")
        .cloned()
        .expect("the neural extension is kept on the node");
    let (t, _, _) = node.transform().decomposed();
    let mesh = node.mesh().expect("the node has the mesh");
    let prim = mesh.primitives().next().unwrap();
    assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles);
    let blob = gltf.blob.as_deref();
    let reader = prim.reader(|b| match b.source() {
        gltf::buffer::Source::Bin => blob,
        gltf::buffer::Source::Uri(_) => None,
    });
    let pos = reader.read_positions().unwrap().collect();
    let idx = reader.read_indices().unwrap().into_u32().collect();
    (t, ext, pos, idx)
}

#[test]
fn glb_lines_up_with_the_neural_node() {
    let mesh = sample_mesh();
    let doc = neural_document();
    let bytes = export_glb(&doc, 0, &mesh).unwrap();
    let (t, ext, pos, idx) = read_glb(&bytes);
    assert_eq!(t, [1.0, 2.0, 3.0]);
    assert_eq!(ext, json!({"sigma_threshold": 2.5}));
    assert_eq!(pos.len(), mesh.vertex_count());
    assert_eq!(idx.len(), mesh.face_count() * 3);
    for (g, p) in pos.iter().zip(&mesh.positions) {
        assert_eq!(*g, asset_to_gltf(*p));
    }
    let faces: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    assert_eq!(idx, faces);
    // Refused: an unknown node, an empty mesh.
    assert!(export_glb(&doc, 1, &mesh).is_err());
    assert!(export_glb(&doc, 0, &TriMesh::default()).is_err());
    validate_glb(&bytes, "sphere-mesh");
}

#[test]
fn glb_moves_existing_uri_buffers_up() {
    let mesh = sample_mesh();
    let mut doc = neural_document();
    // An unrelated data-URI buffer with a view: the BIN buffer must become index 0.
    doc["buffers"] =
        json!([{"byteLength": 4, "uri": "data:application/octet-stream;base64,AAAAAA=="}]);
    doc["bufferViews"] = json!([{"buffer": 0, "byteLength": 4}]);
    let bytes = export_glb(&doc, 0, &mesh).unwrap();
    let gltf = gltf::Gltf::from_slice_without_validation(&bytes).unwrap();
    let views: Vec<usize> = gltf.views().map(|v| v.buffer().index()).collect();
    assert_eq!(views, vec![1, 0, 0]);
    let (_, _, pos, _) = read_glb(&bytes);
    assert_eq!(pos.len(), mesh.vertex_count());
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the Khronos glTF-Validator on `bytes` and asserts 0 errors. Runner: the script in
/// `$NERF_ASSET_GLTF_VALIDATOR`, else tools/gltf-validate.mjs when target/tools holds the npm
/// package; otherwise one loud SKIP line (a failure under `NERF_ASSET_REQUIRE_VALIDATOR=1`).
pub(crate) fn validate_glb(bytes: &[u8], case: &str) {
    let ext = if bytes.starts_with(b"glTF") {
        "glb"
    } else {
        "gltf"
    };
    let root = repo_root();
    let runner = match std::env::var_os("NERF_ASSET_GLTF_VALIDATOR") {
        Some(r) => PathBuf::from(r),
        None => {
            let module = std::env::var_os("CARGO_TARGET_DIR")
                .map(PathBuf::from)
                .unwrap_or_else(|| root.join("target"))
                .join("tools/node_modules/gltf-validator");
            if module.exists() {
                root.join("tools/gltf-validate.mjs")
            } else if std::env::var("NERF_ASSET_REQUIRE_VALIDATOR").as_deref() == Ok("1") {
                panic!("NERF_ASSET_REQUIRE_VALIDATOR=1 but no validator: set NERF_ASSET_GLTF_VALIDATOR or run `npm install --prefix target/tools gltf-validator`");
            } else {
                let line = format!("SKIPPED validator {case}: glTF-Validator not installed (npm install --prefix target/tools gltf-validator)");
                eprintln!("{line}");
                if let Some(log) = std::env::var_os("NERF_ASSET_TEST_LOG") {
                    use std::io::Write;
                    if let Ok(mut f) = std::fs::OpenOptions::new()
                        .create(true)
                        .append(true)
                        .open(log)
                    {
                        let _ = writeln!(f, "{line}");
                    }
                }
                return;
            }
        }
    };
    let dir = root.join("target/mesh-tests");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{case}.{ext}"));
    std::fs::write(&file, bytes).unwrap();
    let is_js = runner
        .extension()
        .is_some_and(|e| e == "mjs" || e == "js" || e == "cjs");
    let output = if is_js {
        Command::new("node").arg(&runner).arg(&file).output()
    } else {
        Command::new(&runner).arg(&file).output()
    }
    .unwrap_or_else(|e| panic!("cannot run the validator {}: {e}", runner.display()));
    let report = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "glTF-Validator on {}: {}\n{report}\n{}",
        file.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let parsed: Value = serde_json::from_str(&report).expect("validator report is JSON");
    assert_eq!(parsed["issues"]["numErrors"], 0, "{report}");
}

/// A small valid asset (format crate example) carrying the analytic sphere's mesh.
fn document_with_sphere() -> (nerf_asset_format::Document, TriMesh) {
    use nerf_asset_testkit::example::{example_asset, ExampleShape};
    let asset = example_asset(&ExampleShape::small(), 7, false);
    let mut doc = nerf_asset_format::Document::from_asset(asset);
    doc.nodes[0].transform.translation = Some([0.5, -1.0, 2.0]);
    let mesh = sample_mesh();
    store_mesh(&mut doc, 0, &mesh).unwrap();
    (doc, mesh)
}

#[test]
fn mesh_fields_round_trip_through_the_format_crate() {
    let (doc, mesh) = document_with_sphere();
    let dir = tempfile::tempdir().unwrap();
    for name in ["asset.gltf", "asset.glb"] {
        let path = dir.path().join(name);
        doc.write_path(&path, nerf_asset_format::Overwrite::Never)
            .unwrap();
        let loaded = nerf_asset_format::Document::from_path(&path, &Default::default()).unwrap();
        assert_eq!(stored_mesh(&loaded.document, 0).unwrap(), mesh, "{name}");
        assert_eq!(loaded.document.nodes[0].asset.mesh, doc.nodes[0].asset.mesh);
    }
    // An empty mesh removes the fields.
    let mut empty = doc.clone();
    store_mesh(&mut empty, 0, &TriMesh::default()).unwrap();
    assert!(matches!(stored_mesh(&empty, 0), Err(MeshError::NoMesh)));
    assert!(store_mesh(&mut empty, 1, &mesh).is_err());
}

#[test]
fn document_glb_has_both_the_neural_asset_and_the_mesh() {
    let (doc, mesh) = document_with_sphere();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("with-mesh.glb");
    assert_eq!(
        write_output(&doc, 0, &mesh, &out, None).unwrap(),
        MeshFormat::Glb
    );
    let bytes = std::fs::read(&out).unwrap();
    let (t, ext, pos, idx) = read_glb(&bytes);
    assert_eq!(t, [0.5, -1.0, 2.0]);
    assert!(ext.get("hash_grid").is_some() && ext.get("mesh_verts").is_some());
    assert_eq!(
        (pos.len(), idx.len()),
        (mesh.vertex_count(), mesh.face_count() * 3)
    );
    for (g, p) in pos.iter().zip(&mesh.positions) {
        assert_eq!(*g, asset_to_gltf(*p));
    }
    // The format crate reads it back (BIN chunk ignored), mesh fields intact.
    let loaded = nerf_asset_format::Document::from_path(&out, &Default::default()).unwrap();
    assert_eq!(stored_mesh(&loaded.document, 0).unwrap(), mesh);
    validate_glb(&bytes, "document-with-mesh");
    // Exporting again from the GLB (it has a BIN chunk and a mesh on the node) works too.
    let again = dir.path().join("again.glb");
    write_output(&loaded.document, 0, &mesh, &again, Some(Up::Y)).unwrap();
    let bytes = std::fs::read(&again).unwrap();
    let (_, _, pos2, _) = read_glb(&bytes);
    assert_eq!(pos2, pos);
    validate_glb(&bytes, "document-with-mesh-again");
    // --up z makes no sense for glTF.
    assert!(write_output(&doc, 0, &mesh, &out, Some(Up::Z)).is_err());
    assert!(write_output(&doc, 0, &mesh, &dir.path().join("x.stl"), None).is_err());
}

#[test]
fn document_gltf_embeds_the_mesh_buffer() {
    use base64::Engine as _;
    let (doc, mesh) = document_with_sphere();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("with-mesh.gltf");
    write_output(&doc, 0, &mesh, &out, None).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    let gltf = gltf::Gltf::from_slice_without_validation(&bytes).unwrap();
    let buffers: Vec<Vec<u8>> = gltf
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Uri(u) => base64::engine::general_purpose::STANDARD
                .decode(u.split_once(',').unwrap().1)
                .unwrap(),
            gltf::buffer::Source::Bin => panic!("a .gltf has no BIN chunk"),
        })
        .collect();
    let prim = gltf
        .nodes()
        .next()
        .unwrap()
        .mesh()
        .unwrap()
        .primitives()
        .next()
        .unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let pos: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    assert_eq!(pos.len(), mesh.vertex_count());
    assert_eq!(pos[0], asset_to_gltf(mesh.positions[0]));
    let loaded = nerf_asset_format::Document::from_path(&out, &Default::default()).unwrap();
    assert_eq!(stored_mesh(&loaded.document, 0).unwrap(), mesh);
    validate_glb(&bytes, "document-with-mesh-gltf");
}

#[test]
fn obj_and_ply_outputs_by_extension() {
    let (doc, mesh) = document_with_sphere();
    let dir = tempfile::tempdir().unwrap();
    for (name, format) in [("m.obj", MeshFormat::Obj), ("m.PLY", MeshFormat::Ply)] {
        let out = dir.path().join(name);
        assert_eq!(
            write_output(&doc, 0, &mesh, &out, Some(Up::Y)).unwrap(),
            format
        );
        assert!(std::fs::metadata(&out).unwrap().len() > 0);
    }
}

/// The tools crate's analytic `sphere` (small shapes), baked on the CPU backend.
fn baked_sphere() -> nerf_asset_format::Asset {
    use crate::synth::{synthesize, AnalyticKind, SynthKind, SynthSpec};
    let spec = SynthSpec::new(SynthKind::Analytic(AnalyticKind::Sphere), false);
    synthesize(&nerf_asset_cpu::Cpu::new(), &spec, &mut |_| {})
        .unwrap()
        .0
}

#[test]
fn sphere_asset_reconstructs_on_the_cpu_backend() {
    let asset = baked_sphere();
    let conventions = nerf_asset_core::Conventions::default();
    let model = nerf_asset_core::Model::new(&asset, &conventions).unwrap();
    let n = 40;
    let cell = (model.bbox_max - model.bbox_min).max_element() / (n - 1) as f32;
    let mut doc = nerf_asset_format::Document::from_asset(asset);
    let options = ReconstructOptions {
        resolution: n,
        batch_points: 10_000,
        ..Default::default()
    };
    let cpu = nerf_asset_cpu::Cpu::new();
    let mut stages = Vec::new();
    let mesh = reconstruct_node(&cpu, &mut doc, 0, &conventions, &options, &mut |p| {
        stages.push(p.stage)
    })
    .unwrap();
    assert!(stages.contains(&Stage::Sample) && stages.contains(&Stage::Extract));
    let worst = mesh
        .positions
        .iter()
        .map(|p| (Vec3::from_array(*p).length() - RADIUS).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= cell, "vertex {worst} from radius 0.5, cell {cell}");
    assert_closed_sphere(&mesh, "cpu sphere");
    // Stored in the asset, f16 / i32, and identical when read back.
    assert_eq!(stored_mesh(&doc, 0).unwrap(), mesh);

    // The density-grid skip only leaves out space the grid shows empty: same mesh.
    let prepared = cpu.prepare(&model).unwrap();
    let everywhere = reconstruct(
        &cpu,
        &prepared,
        &model,
        &ReconstructOptions {
            skip_empty: false,
            ..options.clone()
        },
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(everywhere, mesh);

    // An unbaked (all-empty) density grid shows nothing: nothing is reconstructed unless
    // the skip is off.
    let mut blank = model.clone();
    std::sync::Arc::make_mut(&mut blank.density).data.fill(0);
    let none = reconstruct(&cpu, &prepared, &blank, &options, &mut |_| {}).unwrap();
    assert_eq!(none.face_count(), 0);
}

#[test]
fn malformed_stored_meshes_are_format_validation_errors() {
    use nerf_asset_format::{validate_asset, Code};
    let (doc, _) = document_with_sphere();
    let good = doc.nodes[0].asset.clone();
    assert!(!validate_asset(&good, 0).has_errors());
    let mut cases = Vec::new();
    let mut neg = good.clone();
    neg.mesh.as_mut().unwrap().faces[1] = -1;
    cases.push((neg, "mesh_faces", Code::MeshIndex));
    let mut big = good.clone();
    let n = big.mesh.as_ref().unwrap().vertex_count() as i32;
    big.mesh.as_mut().unwrap().faces[0] = n;
    cases.push((big, "mesh_faces", Code::MeshIndex));
    let mut odd = good.clone();
    odd.mesh.as_mut().unwrap().verts.pop();
    cases.push((odd, "mesh_verts", Code::ShapeMismatch));
    let mut odd_faces = good;
    odd_faces.mesh.as_mut().unwrap().faces.pop();
    cases.push((odd_faces, "mesh_faces", Code::ShapeMismatch));
    for (asset, field, code) in cases {
        let report = validate_asset(&asset, 0);
        let path = format!("nodes[0].extensions.ADOBE_nerf_asset.{field}");
        assert!(report.contains(code, &path), "{field}: {report:?}");
        // The writer refuses it too.
        let mut bad = doc.clone();
        bad.nodes[0].asset = asset;
        assert!(bad.to_gltf_bytes().is_err());
    }
}

/// `simplify_at_most` keeps its bound on a mesh that is all border: 4000 separate triangles
/// down to 100 (meshoptimizer removes whole components here; the sloppy fallback covers the
/// meshes where it stops above the bound).
#[test]
fn simplify_at_most_keeps_its_bound_on_an_all_border_mesh() {
    let mut mesh = TriMesh::default();
    for i in 0..4000u32 {
        let (x, y) = ((i % 64) as f32 * 0.1, (i / 64) as f32 * 0.1);
        mesh.positions
            .extend([[x, y, 0.0], [x + 0.05, y, 0.0], [x, y + 0.05, 0.01]]);
        mesh.faces.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let bound = 100;
    let kept = simplify::simplify(&mesh, bound).unwrap().face_count();
    let at_most = simplify::simplify_at_most(&mesh, bound).unwrap();
    assert!(
        at_most.face_count() <= bound && at_most.face_count() > 0,
        "{} faces (simplify alone kept {kept})",
        at_most.face_count()
    );
    assert!(at_most
        .faces
        .iter()
        .flatten()
        .all(|&i| (i as usize) < at_most.positions.len()));
}

/// A mesh the topology-keeping simplifier cannot reduce, so `simplify_at_most` must take its
/// sloppy fallback: a 40 x 40 checkerboard of quads (two triangles each) that touch only at
/// their corners, so every inner corner is a bowtie with two open edge loops, which
/// meshoptimizer locks (it cannot collapse a quad whose corners are all locked). The bound
/// holds, the result is a valid mesh of input vertices, and its bounds are the input's
/// (within the sloppy simplifier's grid).
#[test]
fn simplify_at_most_falls_back_to_the_sloppy_simplifier_and_keeps_bounds() {
    let n = 40u32;
    let mut mesh = TriMesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f32 * 0.1, j as f32 * 0.1);
            mesh.positions
                .push([x, y, 0.3 * (x * 1.3).sin() * (y * 0.7).cos()]);
        }
    }
    let v = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            if (i + j) % 2 == 0 {
                let (a, b, c, d) = (v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1));
                mesh.faces.extend([[a, b, c], [a, c, d]]);
            }
        }
    }
    let bound = 300;
    let faces_in = mesh.face_count();
    let kept = simplify::simplify(&mesh, bound).unwrap().face_count();
    // The premise: the regular simplifier stops above the bound, so the fallback runs.
    assert!(
        kept > bound,
        "simplify alone reached {kept} <= {bound}: the fallback is not exercised"
    );
    let at_most = simplify::simplify_at_most(&mesh, bound).unwrap();
    let n = at_most.face_count();
    assert!(
        n <= bound && n >= bound / 10,
        "{n} faces from {faces_in} (bound {bound}, simplify alone kept {kept})"
    );
    assert!(at_most
        .faces
        .iter()
        .flatten()
        .all(|&i| (i as usize) < at_most.positions.len()));
    assert!(at_most
        .faces
        .iter()
        .all(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2]));
    // Every kept vertex is an input vertex, and the result spans the input's box.
    assert!(at_most.positions.iter().all(|p| mesh.positions.contains(p)));
    let (lo, hi) = mesh.bounds().unwrap();
    let (lo2, hi2) = at_most.bounds().unwrap();
    for a in 0..3 {
        let extent = hi[a] - lo[a];
        assert!(
            lo2[a] >= lo[a] && hi2[a] <= hi[a],
            "axis {a}: {lo2:?}..{hi2:?} outside {lo:?}..{hi:?}"
        );
        assert!(
            (lo2[a] - lo[a]).abs() <= 0.2 * extent && (hi[a] - hi2[a]).abs() <= 0.2 * extent,
            "axis {a}: {lo2:?}..{hi2:?} lost the bounds {lo:?}..{hi:?}"
        );
    }
}
