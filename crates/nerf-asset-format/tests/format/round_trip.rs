//! Read -> write -> read is lossless for every field and every unknown key.

use nerf_asset_format::{Asset, Document, Limits, NodeTransform, Overwrite};
use nerf_asset_testkit::example::{example_asset, ExampleShape};
use proptest::prelude::*;
use serde_json::json;

fn shapes() -> impl Strategy<Value = ExampleShape> {
    (
        (1usize..5, prop::sample::select(vec![1usize, 2, 4, 8]))
            .prop_filter("L x F multiple of 4", |(l, f)| (l * f) % 4 == 0),
        1usize..40,
        prop::sample::select(vec![4usize, 8, 12]),
        prop::sample::select(vec![4usize, 8, 16]),
        prop::sample::select(vec![4usize, 8]),
        prop::sample::select(vec![0u32, 2, 4, 6]),
        [1usize..6, 1usize..6, 1usize..6],
        [1usize..5, 1usize..5, 1usize..5],
        prop::option::of((1usize..12, 0usize..12)),
    )
        .prop_map(
            |((levels, features), table_size, sh, so, vh, freq, density, distance, mesh)| {
                ExampleShape {
                    levels,
                    table_size,
                    features,
                    spatial_hidden: sh,
                    spatial_out: so,
                    vdep_hidden: vh,
                    viewdir_pos_freq: freq,
                    density,
                    distance,
                    mesh,
                }
            },
        )
}

fn finite() -> impl Strategy<Value = f32> {
    prop::num::f32::NORMAL | prop::num::f32::SUBNORMAL | prop::num::f32::ZERO
}

fn positive() -> impl Strategy<Value = f32> {
    prop::num::f32::POSITIVE.prop_filter("finite", |x| x.is_finite() && *x > 0.0)
}

/// Round-trips through both containers and checks equality.
fn round_trip(doc: &Document) -> Result<(), TestCaseError> {
    for glb in [false, true] {
        let bytes = if glb {
            doc.to_glb_bytes()
        } else {
            doc.to_gltf_bytes()
        };
        let bytes = bytes.map_err(|e| TestCaseError::fail(e.to_string()))?;
        let loaded = Document::from_slice(&bytes, &Limits::default())
            .map_err(|e| TestCaseError::fail(format!("glb={glb}: {e}")))?;
        prop_assert_eq!(loaded.document.nodes.len(), doc.nodes.len());
        for (a, b) in doc.nodes.iter().zip(&loaded.document.nodes) {
            prop_assert_eq!(&a.asset, &b.asset, "glb={}", glb);
            prop_assert_eq!(&a.name, &b.name);
            prop_assert_eq!(a.transform, b.transform);
        }
        // Writing what was read gives the same bytes again.
        let again = if glb {
            loaded.document.to_glb_bytes()
        } else {
            loaded.document.to_gltf_bytes()
        };
        prop_assert!(
            again.unwrap() == bytes,
            "second write differs (glb={})",
            glb
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_shapes_and_values_round_trip(
        shape in shapes(),
        seed in any::<u64>(),
        all in any::<bool>(),
        density_max in positive(),
        sigma in positive(),
        exposure in finite(),
        w0 in finite(),
        lookat in [finite(), finite(), finite()],
        translation in prop::option::of([finite(), finite(), finite()]),
        unknown in prop::collection::btree_map("[a-z_]{1,12}", any::<i32>(), 0..3),
    ) {
        let mut a: Asset = example_asset(&shape, seed, all);
        a.density.max = density_max;
        a.sigma_threshold = sigma;
        a.optional.exposure = Some(exposure);
        a.optional.camera_lookat_xyz = Some(lookat);
        a.spatial_mlp[0].weight[0] = w0;
        for (k, v) in unknown {
            if !k.starts_with("spatial_mlp_l") && !k.starts_with("vdep_mlp_l") {
                a.unknown.insert(format!("x_{k}"), json!({ "v": v, "s": [1.5, "t"] }));
            }
        }
        let mut doc = Document::from_asset(a);
        doc.nodes[0].transform = NodeTransform { translation, ..NodeTransform::default() };
        round_trip(&doc)?;
    }
}

#[test]
fn shapes_as_written_survive_a_round_trip() {
    let mut a = example_asset(&ExampleShape::small(), 3, false);
    // [32, 24]-style two-dimensional shapes are kept as written.
    let l0 = &mut a.spatial_mlp[0];
    l0.weight_shape = vec![(l0.weight.len() / 8) as u64, 8];
    let doc = Document::from_asset(a);
    let bytes = doc.to_gltf_bytes().unwrap();
    let loaded = Document::from_slice(&bytes, &Limits::default()).unwrap();
    assert_eq!(
        loaded.document.nodes[0].asset.spatial_mlp[0].weight_shape,
        vec![8, 8]
    );
}

#[test]
fn f32_scalars_are_written_in_shortest_form() {
    let mut a = example_asset(&ExampleShape::small(), 3, true);
    a.density.max = 0.1;
    a.optional.gamma = Some(2.2);
    let text = String::from_utf8(Document::from_asset(a).to_gltf_bytes().unwrap()).unwrap();
    assert!(
        text.contains("\"density_max\":0.1,"),
        "{}",
        &text[text.find("density_max").unwrap()..][..40]
    );
    assert!(text.contains("\"gamma\":2.2"));
    assert!(!text.contains("0.10000000149011612"));
}

#[test]
fn several_nodes_keep_their_order_names_transforms_and_other_json() {
    let a = example_asset(&ExampleShape::small(), 1, false);
    let b = example_asset(&ExampleShape::small(), 2, true);
    let doc = Document::from_asset(a.clone());
    let mut v: serde_json::Value = serde_json::from_slice(&doc.to_gltf_bytes().unwrap()).unwrap();
    let ext_b: serde_json::Value = {
        let d = Document::from_asset(b.clone());
        let w: serde_json::Value = serde_json::from_slice(&d.to_gltf_bytes().unwrap()).unwrap();
        w["nodes"][0]["extensions"]["ADOBE_nerf_asset"].clone()
    };
    v["nodes"] = json!([
        {"name": "plain", "children": [1, 2], "extras": {"keep": "me"}},
        v["nodes"][0].clone(),
        {"name": "second", "translation": [1.0, 2.0, 3.0], "rotation": [0.0, 0.0, std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2],
         "extensions": {"ADOBE_nerf_asset": ext_b, "OTHER_ext": {"x": 1}}}
    ]);
    v["scenes"] = json!([{"nodes": [0]}]);
    let bytes = serde_json::to_vec(&v).unwrap();
    let loaded = Document::from_slice(&bytes, &Limits::default())
        .unwrap()
        .document;
    assert_eq!(loaded.nodes.len(), 2);
    assert_eq!(
        (loaded.nodes[0].node_index, loaded.nodes[1].node_index),
        (1, 2)
    );
    assert_eq!(loaded.nodes[0].asset, a);
    assert_eq!(loaded.nodes[1].asset, b);
    assert_eq!(loaded.nodes[1].name.as_deref(), Some("second"));
    let m = loaded.nodes[1].transform.matrix();
    // A quarter turn about z maps x to y: column 0 is (0, 1, 0).
    assert!((m[0]).abs() < 1e-6 && (m[1] - 1.0).abs() < 1e-6, "{m:?}");
    assert_eq!(&m[12..15], &[1.0, 2.0, 3.0]);
    let out: serde_json::Value = serde_json::from_slice(&loaded.to_gltf_bytes().unwrap()).unwrap();
    assert_eq!(out["nodes"][0]["extras"]["keep"], "me");
    assert_eq!(out["nodes"][2]["extensions"]["OTHER_ext"]["x"], 1);
    assert_eq!(out["asset"]["generator"], nerf_asset_format::GENERATOR);
}

#[test]
fn written_files_are_declared_and_in_a_scene() {
    let a = example_asset(&ExampleShape::small(), 1, false);
    let v: serde_json::Value =
        serde_json::from_slice(&Document::from_asset(a).to_gltf_bytes().unwrap()).unwrap();
    assert_eq!(v["extensionsUsed"], json!(["ADOBE_nerf_asset"]));
    assert_eq!(v["extensionsRequired"], json!(["ADOBE_nerf_asset"]));
    assert_eq!(v["asset"]["version"], "2.0");
    assert_eq!(v["scenes"][0]["nodes"], json!([0]));
    assert!(v["nodes"][0].get("matrix").is_none());
    let e = &v["nodes"][0]["extensions"]["ADOBE_nerf_asset"];
    // Optional keys only when present: none here.
    assert!(e.get("camera_dist").is_none() && e.get("warp_bound").is_none());
    assert!(e["hash_grid"]
        .as_str()
        .unwrap()
        .starts_with("data:application/octet-stream;base64,H4sI"));
    assert!(!e["spatial_mlp_l0_weight"]
        .as_str()
        .unwrap()
        .contains(",H4sI"));
}

#[test]
fn write_path_is_atomic_and_chooses_by_extension() {
    let dir = tempfile::tempdir().unwrap();
    let doc = Document::from_asset(example_asset(&ExampleShape::small(), 1, false));
    for name in ["a.gltf", "a.glb"] {
        let p = dir.path().join(name);
        doc.write_path(&p, Overwrite::Never).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(bytes.starts_with(b"glTF"), name.ends_with(".glb"));
        Document::from_path(&p, &Limits::default()).unwrap();
        // An existing file survives without Force, and is replaced with it.
        let err = doc.write_path(&p, Overwrite::Never).unwrap_err();
        assert!(
            err.to_string().contains(name) && err.to_string().contains("exists"),
            "{err}"
        );
        assert_eq!(std::fs::read(&p).unwrap(), bytes);
        std::fs::write(&p, b"old").unwrap();
        doc.write_path(&p, Overwrite::Force).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), bytes);
    }
    let err = doc
        .write_path(dir.path().join("a.obj"), Overwrite::Never)
        .unwrap_err()
        .to_string();
    assert!(err.contains("a.obj") && err.contains(".gltf"), "{err}");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "no temp files left"
    );
    let err = Document::from_path(dir.path().join("missing.gltf"), &Limits::default()).unwrap_err();
    assert!(err.to_string().contains("missing.gltf"), "{err}");
}

#[test]
fn invalid_assets_are_not_written() {
    let mut a = example_asset(&ExampleShape::small(), 1, false);
    a.sigma_threshold = f32::NAN;
    let err = Document::from_asset(a).to_gltf_bytes().unwrap_err();
    assert!(err.to_string().contains("sigma_threshold"), "{err}");
}
