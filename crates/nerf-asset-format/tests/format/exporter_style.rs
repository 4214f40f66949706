//! An asset written here by hand exactly as the reference exporter writes one (Python's
//! json.dumps separators, the data-URI prefix, gzip for grids and mesh, raw f32 MLPs, the 30
//! required keys plus the 15 camera/colour keys and the mesh, no node matrix), made without
//! this crate's writer, loads with the right values.

use base64::engine::general_purpose::STANDARD;
use base64::Engine;
use flate2::write::GzEncoder;
use flate2::Compression;
use half::f16;
use nerf_asset_format::{mlp, Document, Limits, WeightLayout};
use std::io::Write;

const PREFIX: &str = "data:application/octet-stream;base64,";

fn gz(b: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::best());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn uri(b: &[u8]) -> String {
    format!("\"{PREFIX}{}\"", STANDARD.encode(b))
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The spec's numpy snippet inverted: logical `W[d1][d2]` to the stored (d1/4, d2/4, 4, 4) order.
fn numpy_pack(w: &[f32], d1: usize, d2: usize) -> Vec<f32> {
    let mut out = vec![0.0; d1 * d2];
    for r in 0..d1 {
        for c in 0..d2 {
            out[((r / 4 * (d2 / 4) + c / 4) * 4 + r % 4) * 4 + c % 4] = w[r * d2 + c];
        }
    }
    out
}

/// Python's repr of an f32 value converted to float (the exporter's `float(np.float32(x))`).
fn py(x: f32) -> String {
    let s = format!("{:?}", f64::from(x));
    if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    }
}

#[test]
fn reference_exporter_style_asset_loads_with_the_right_values() {
    let (levels, table, feats) = (8usize, 16usize, 4usize);
    let hash: Vec<f16> = (0..levels * table * feats)
        .map(|i| f16::from_f32((i as f32 * 0.37).sin() * 0.01))
        .collect();
    let hash_bytes: Vec<u8> = hash.iter().flat_map(|x| x.to_le_bytes()).collect();
    // Default MLP sizes: spatial 32-24-16, vdep 36-24-24-4.
    let sizes = [
        ("spatial_mlp_l0", 32, 24),
        ("spatial_mlp_l1", 24, 16),
        ("vdep_mlp_l0", 36, 24),
        ("vdep_mlp_l1", 24, 24),
        ("vdep_mlp_l2", 24, 4),
    ];
    let logical: Vec<Vec<f32>> = sizes
        .iter()
        .enumerate()
        .map(|(k, &(_, i, o))| (0..i * o).map(|j| (k * 1000 + j) as f32 * 1e-3).collect())
        .collect();
    let density: Vec<u8> = (0..16 * 16 * 16)
        .map(|i| if i % 7 == 0 { 200 } else { 0 })
        .collect();
    let distance: Vec<u8> = (0..8 * 8 * 8).map(|i| (i % 256) as u8).collect();
    let verts: Vec<f16> = (0..4 * 3)
        .map(|i| f16::from_f32(i as f32 * 0.25 - 1.0))
        .collect();
    let faces: Vec<i32> = vec![0, 1, 2, 0, 2, 3];

    let mut keys: Vec<(String, String)> = vec![
        ("hash_grid".into(), uri(&gz(&hash_bytes))),
        (
            "hash_grid_shape".into(),
            format!("[{levels}, {table}, {feats}]"),
        ),
        (
            "hash_grid_res".into(),
            "[80, 117, 172, 254, 373, 549, 807, 1186]".into(),
        ),
    ];
    for (k, &(name, i, o)) in sizes.iter().enumerate() {
        let stored = numpy_pack(&logical[k], i, o);
        let bias: Vec<f32> = (0..o).map(|j| j as f32 * -0.5).collect();
        keys.push((format!("{name}_weight"), uri(&f32_bytes(&stored))));
        keys.push((format!("{name}_weight_shape"), format!("[{}]", i * o)));
        keys.push((format!("{name}_bias"), uri(&f32_bytes(&bias))));
        keys.push((format!("{name}_bias_shape"), format!("[{o}]")));
    }
    let density_max = 123.456f32;
    let sigma = (25.0f64 / 3.0).sqrt();
    keys.extend([
        ("distance_grid".into(), uri(&gz(&distance))),
        ("distance_grid_shape".into(), "[8, 8, 8]".into()),
        ("distance_max".into(), py(0.3)),
        ("density".into(), uri(&gz(&density))),
        ("density_shape".into(), "[16, 16, 16]".into()),
        ("density_max".into(), py(density_max)),
        ("sigma_threshold".into(), format!("{sigma:?}")),
        ("model_type".into(), "\"ngp\"".into()),
        ("version".into(), "\"0.4\"".into()),
        ("bbox_min_xzy".into(), "[-1.0, -1.0, -1.0]".into()),
        ("bbox_max_xzy".into(), "[1.0, 1.0, 1.0]".into()),
        ("camera_dist_minmax".into(), "[1.0, 4.0]".into()),
        ("camera_dist".into(), "2.0".into()),
        ("camera_elev_minmax".into(), "[0.0, 75.0]".into()),
        ("camera_elev".into(), "45.0".into()),
        ("camera_azim_minmax".into(), "[0.0, 360.0]".into()),
        ("camera_azim".into(), "315.0".into()),
        ("camera_lookat_xyz".into(), "[0.0, 0.0, 0.0]".into()),
        ("background_color".into(), "[1.0, 1.0, 1.0]".into()),
        ("exposure".into(), "0.0".into()),
        ("gamma".into(), "2.2".into()),
        ("color_temperature".into(), "6500.0".into()),
        (
            "mesh_verts".into(),
            uri(&gz(&verts
                .iter()
                .flat_map(|x| x.to_le_bytes())
                .collect::<Vec<_>>())),
        ),
        ("mesh_verts_shape".into(), "[4, 3]".into()),
        (
            "mesh_faces".into(),
            uri(&gz(&faces
                .iter()
                .flat_map(|x| x.to_le_bytes())
                .collect::<Vec<_>>())),
        ),
        ("mesh_faces_shape".into(), "[2, 3]".into()),
    ]);
    assert_eq!(keys.len(), 49, "the known real asset's key count");
    let ext: Vec<String> = keys.iter().map(|(k, v)| format!("\"{k}\": {v}")).collect();
    let text = format!(
        "{{\"asset\": {{\"generator\": \"reference exporter\", \"version\": \"2.0\"}}, \"scene\": 0, \
         \"scenes\": [{{\"nodes\": [0]}}], \"nodes\": [{{\"name\": \"neural_asset\", \"extensions\": \
         {{\"ADOBE_nerf_asset\": {{{}}}}}}}], \"extensionsUsed\": [\"ADOBE_nerf_asset\"], \
         \"extensionsRequired\": [\"ADOBE_nerf_asset\"]}}",
        ext.join(", ")
    );

    let loaded = match Document::from_slice(text.as_bytes(), &Limits::default()) {
        Ok(l) => l,
        Err(e) => panic!("{e}\n{:#?}", e.report()),
    };
    assert!(loaded.report.is_empty(), "{:#?}", loaded.report);
    let doc = &loaded.document;
    assert_eq!(doc.generator.as_deref(), Some("reference exporter"));
    assert_eq!(doc.gltf_version, "2.0");
    let n = &doc.nodes[0];
    assert_eq!((n.node_index, n.name.as_deref()), (0, Some("neural_asset")));
    assert!(n.transform.is_empty());
    let a = &n.asset;
    assert_eq!(a.hash_grid.shape, [8, 16, 4]);
    assert_eq!(a.hash_grid.res, [80, 117, 172, 254, 373, 549, 807, 1186]);
    assert_eq!(a.hash_grid.table, hash);
    for (k, &(_, i, o)) in sizes.iter().enumerate() {
        let layer = if k < 2 {
            &a.spatial_mlp[k]
        } else {
            &a.vdep_mlp[k - 2]
        };
        assert_eq!((layer.n_in(), layer.n_out()), (i, o));
        assert_eq!(
            mlp::unpack(WeightLayout::Readme, &layer.weight, i, o),
            logical[k]
        );
        assert_eq!(layer.bias[1], -0.5);
    }
    assert_eq!(a.density.shape, [16, 16, 16]);
    assert_eq!(a.density.data, density);
    assert_eq!(a.density.max, density_max);
    assert_eq!(a.distance.data, distance);
    assert_eq!(a.distance.max, 0.3);
    assert_eq!(a.sigma_threshold, sigma as f32);
    assert_eq!(a.camera_dist(), 2.0);
    assert_eq!(a.gamma(), 2.2);
    assert_eq!(a.optional.warp_bound, None);
    assert_eq!(a.warp_bound(), 1.0);
    assert!(a.split_diffuse_vdep());
    assert_eq!(
        (
            a.spatial_mlp_layer_num(),
            a.vdep_mlp_layer_num(),
            a.viewdir_pos_freq()
        ),
        (2, 3, 4)
    );
    let mesh = a.mesh_if_any().expect("mesh");
    assert_eq!(mesh.verts, verts);
    assert_eq!(mesh.faces, faces);
    assert!(a.unknown.is_empty());
}

#[test]
fn tolerant_forms_are_accepted() {
    // Scalars as one-element arrays, integers as 2.0, bare base64 without the prefix,
    // zlib and raw payloads for fields the exporter gzips.
    let a = nerf_asset_testkit::example::example_asset(
        &nerf_asset_testkit::example::ExampleShape::small(),
        5,
        true,
    );
    let bytes = Document::from_asset(a.clone()).to_gltf_bytes().unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    let e = v["nodes"][0]["extensions"]["ADOBE_nerf_asset"]
        .as_object_mut()
        .unwrap();
    e.insert("density_max".into(), serde_json::json!([a.density.max]));
    e.insert(
        "hash_grid_shape".into(),
        serde_json::json!([2.0, 64.0, 4.0]),
    );
    e.insert("spatial_mlp_layer_num".into(), serde_json::json!(2.0));
    let raw = STANDARD.encode(&a.density.data);
    e.insert("density".into(), serde_json::Value::String(raw));
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Compression::default());
    z.write_all(&a.distance.data).unwrap();
    e.insert(
        "distance_grid".into(),
        serde_json::Value::String(format!("{PREFIX}{}", STANDARD.encode(z.finish().unwrap()))),
    );
    let loaded =
        Document::from_slice(&serde_json::to_vec(&v).unwrap(), &Limits::default()).unwrap();
    assert_eq!(loaded.document.nodes[0].asset, a);
}
