//! Mesh input: the procedural sphere through glTF and OBJ, the frame mapping, and every bad
//! file (generated here) refused with one line naming the file.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use serde_json::json;

use super::*;
use crate::procedural::{checker_sphere, glb_bytes, CHECKER_A};

fn sphere() -> crate::procedural::ProceduralMesh {
    checker_sphere(0.75, 12, 24)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// The error's text, checked to be one line naming the file.
fn error_line(path: &Path) -> String {
    let e = Mesh::open(path).expect_err("the file should be refused");
    let s = e.to_string();
    assert!(!s.contains('\n'), "{s}");
    assert!(s.contains(&path.display().to_string()), "{s}");
    s
}

#[test]
fn glb_reads_every_triangle_in_the_asset_frame() {
    let dir = tempfile::tempdir().unwrap();
    let src = sphere();
    let path = write(dir.path(), "s.glb", &src.to_glb());
    let m = Mesh::open(&path).unwrap();
    assert_eq!(m.triangles.len(), src.indices.len() / 3);
    let (lo, hi) = m.bounds();
    assert!((lo + Vec3::splat(0.75)).abs().max_element() < 1e-3, "{lo}");
    assert!((hi - Vec3::splat(0.75)).abs().max_element() < 1e-3, "{hi}");
    // glTF's +Y pole is the asset's +Z pole.
    assert_eq!(m.positions[0], Vec3::new(0.0, 0.0, 0.75));
    assert_eq!(m.textures.len(), 1);
    assert_eq!((m.textures[0].width, m.textures[0].height), (64, 32));
    assert_eq!(m.materials[0].roughness, 0.5);
    // The texel centre (4, 4) is checker colour A, decoded to linear.
    let t = m.textures[0].sample(Vec2::new(4.5 / 64.0, 4.5 / 32.0));
    assert!((t.x - srgb_to_linear(CHECKER_A[0] as f32 / 255.0)).abs() < 1e-5);
}

#[test]
fn node_transforms_are_applied_before_the_frame_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let (mut j, bin) = sphere().gltf_parts();
    // A parent node translating by +2 along glTF Z and scaling the child by 2.
    j["nodes"] = json!([
        {"children": [1], "translation": [0.0, 0.0, 2.0]},
        {"mesh": 0, "scale": [2.0, 2.0, 2.0]}
    ]);
    j["scenes"] = json!([{"nodes": [0]}]);
    let path = write(dir.path(), "t.glb", &glb_bytes(&j, &bin));
    let (lo, hi) = Mesh::open(&path).unwrap().bounds();
    let centre = (lo + hi) / 2.0;
    // glTF (0, 0, 2) is asset (0, -2, 0).
    assert!(
        (centre - Vec3::new(0.0, -2.0, 0.0)).length() < 1e-3,
        "{centre}"
    );
    assert!(((hi - lo).x - 3.0).abs() < 1e-3);
}

#[test]
fn obj_matches_the_glb() {
    let dir = tempfile::tempdir().unwrap();
    let src = sphere();
    let glb = Mesh::open(write(dir.path(), "s.glb", &src.to_glb())).unwrap();
    let obj = Mesh::open(src.write_obj(dir.path(), "s").unwrap()).unwrap();
    assert_eq!(obj.triangles.len(), glb.triangles.len());
    let (a, b) = (obj.bounds(), glb.bounds());
    assert!((a.0 - b.0).abs().max_element() < 1e-5 && (a.1 - b.1).abs().max_element() < 1e-5);
    // The same texel through the flipped OBJ v and map_Kd (Kd ignored beside a texture).
    assert_eq!(obj.materials[0].base_colour, glam::Vec4::ONE);
    assert_eq!(obj.textures[0].texels, glb.textures[0].texels);
    let t = 7;
    let [i, ..] = obj.triangles[t];
    let [k, ..] = glb.triangles[t];
    assert!(
        (obj.uvs[0][i as usize] - glb.uvs[0][k as usize])
            .abs()
            .max_element()
            < 1e-6
    );
}

#[test]
fn no_triangles_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (mut j, bin) = sphere().gltf_parts();
    j["meshes"][0]["primitives"][0]["mode"] = json!(0); // points
    let path = write(dir.path(), "points.glb", &glb_bytes(&j, &bin));
    assert!(error_line(&path).contains("no triangles"));
    let path = write(dir.path(), "empty.obj", b"# nothing\nv 0 0 0\n");
    assert!(error_line(&path).contains("no triangles"));
}

#[test]
fn nan_positions_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (mut j, mut bin) = sphere().gltf_parts();
    bin[12..16].copy_from_slice(&f32::NAN.to_le_bytes()); // vertex 1's x
    j["accessors"][0].as_object_mut().unwrap().remove("min");
    j["accessors"][0].as_object_mut().unwrap().remove("max");
    j["accessors"][0]["min"] = json!([-1.0, -1.0, -1.0]);
    j["accessors"][0]["max"] = json!([1.0, 1.0, 1.0]);
    let path = write(dir.path(), "nan.glb", &glb_bytes(&j, &bin));
    let s = error_line(&path);
    assert!(
        s.contains("vertex position 1") && s.contains("not finite"),
        "{s}"
    );
    let path = write(
        dir.path(),
        "nan.obj",
        b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    assert!(error_line(&path).contains("not finite"));
}

#[test]
fn missing_and_corrupt_textures_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (mut j, bin) = sphere().gltf_parts();
    j["images"] = json!([{"uri": "gone.png"}]);
    let path = write(dir.path(), "missing.glb", &glb_bytes(&j, &bin));
    let s = error_line(&path);
    assert!(
        s.contains("texture") && s.contains("gone.png") && s.contains("cannot read"),
        "{s}"
    );

    write(dir.path(), "bad.png", b"\x89PNG\r\n\x1a\nnot really a png");
    j["images"] = json!([{"uri": "bad.png"}]);
    let path = write(dir.path(), "corrupt.glb", &glb_bytes(&j, &bin));
    let s = error_line(&path);
    assert!(s.contains("cannot decode"), "{s}");

    let src = sphere();
    let obj = src.write_obj(dir.path(), "o").unwrap();
    std::fs::remove_file(dir.path().join("o.png")).unwrap();
    let s = error_line(&obj);
    assert!(s.contains("o.png") && s.contains("map_Kd"), "{s}");
    std::fs::write(dir.path().join("o.png"), b"garbage").unwrap();
    assert!(error_line(&obj).contains("cannot decode"));
}

#[test]
fn compressed_geometry_extensions_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["KHR_draco_mesh_compression", "EXT_meshopt_compression"] {
        let (mut j, bin) = sphere().gltf_parts();
        j["extensionsUsed"] = json!([ext]);
        j["extensionsRequired"] = json!([ext]);
        let path = write(dir.path(), &format!("{ext}.glb"), &glb_bytes(&j, &bin));
        let s = error_line(&path);
        assert!(s.contains(ext) && s.contains("does not support"), "{s}");
    }
}

#[test]
fn malformed_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let s = error_line(&write(dir.path(), "junk.glb", b"glTF\x02\0\0\0junk"));
    assert!(s.contains("not a glTF file"), "{s}");
    let (mut j, bin) = sphere().gltf_parts();
    j["meshes"][0]["primitives"][0]["indices"] = json!(9);
    let s = error_line(&write(dir.path(), "badref.glb", &glb_bytes(&j, &bin)));
    assert!(s.contains("invalid glTF"), "{s}");
    let s = error_line(&write(dir.path(), "m.stl", b"solid"));
    assert!(s.contains("unsupported file type"), "{s}");
    let gone = dir.path().join("gone.glb");
    assert!(error_line(&gone).contains("cannot read"));
}

#[test]
fn out_of_range_indices_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let src = sphere();
    let (j, mut bin) = src.gltf_parts();
    let off = j["bufferViews"][3]["byteOffset"].as_u64().unwrap() as usize;
    bin[off..off + 4].copy_from_slice(&100_000u32.to_le_bytes());
    let s = error_line(&write(dir.path(), "idx.glb", &glb_bytes(&j, &bin)));
    assert!(s.contains("out of range"), "{s}");
}
