//! Writing (SEMANTICS.md section 1, "Writer: strict, compatible"): the data-URI prefix, gzip
//! for the grids and the mesh, raw f32 for MLP tensors, `*_shape` for every array, shortest
//! f32 text, optional keys only when present, unknown keys verbatim.

use crate::asset::{Asset, EXTENSION_NAME};
use crate::document::{AssetNode, Document, NodeTransform};
use crate::error::FormatError;
use crate::payload::{self, le};
use crate::validate::validate_asset;
use nerf_asset_publish::Overwrite;
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::borrow::Cow;
use std::path::Path;

/// The generator string the writer puts in `asset.generator`.
pub const GENERATOR: &str = concat!("nerf-asset ", env!("CARGO_PKG_VERSION"));

/// gzip level for written payloads: 6 is zlib's default, a size/speed balance.
const LEVEL: u32 = 6;

/// An f32 as the JSON number with its shortest round-trip text (`0.1`, not
/// `0.10000000149011612`): Rust's `Display` for f32 is shortest round-trip, and the f64
/// nearest to that decimal prints back as the same decimal.
pub(crate) fn f32_value(x: f32) -> Value {
    let f: f64 = x.to_string().parse().unwrap_or(f64::from(x));
    Value::from(f)
}

fn f32s(v: &[f32]) -> Value {
    Value::Array(v.iter().map(|&x| f32_value(x)).collect())
}

fn shape(v: &[u64]) -> Value {
    Value::Array(v.iter().map(|&x| Value::from(x)).collect())
}

/// A payload to encode: key, bytes, whether gzip-compressed.
struct Enc<'a> {
    key: String,
    bytes: Cow<'a, [u8]>,
    gzip: bool,
}

/// The extension object of one asset, keys in the spec's order then the unknown keys.
fn extension_object(a: &Asset) -> Map<String, Value> {
    let mut encs: Vec<Enc> = vec![Enc {
        key: "hash_grid".into(),
        bytes: Cow::Owned(le::from_f16(&a.hash_grid.table)),
        gzip: true,
    }];
    for (prefix, layers) in [("spatial_mlp", &a.spatial_mlp), ("vdep_mlp", &a.vdep_mlp)] {
        for (k, l) in layers.iter().enumerate() {
            for (part, v) in [("weight", &l.weight), ("bias", &l.bias)] {
                encs.push(Enc {
                    key: format!("{prefix}_l{k}_{part}"),
                    bytes: Cow::Owned(le::from_f32(v)),
                    gzip: false,
                });
            }
        }
    }
    for (key, g) in [("distance_grid", &a.distance), ("density", &a.density)] {
        encs.push(Enc {
            key: key.into(),
            bytes: Cow::Borrowed(&g.data),
            gzip: true,
        });
    }
    if let Some(m) = &a.mesh {
        encs.push(Enc {
            key: "mesh_verts".into(),
            bytes: Cow::Owned(le::from_f16(&m.verts)),
            gzip: true,
        });
        encs.push(Enc {
            key: "mesh_faces".into(),
            bytes: Cow::Owned(le::from_i32(&m.faces)),
            gzip: true,
        });
    }
    // The big fields compress in parallel.
    let mut encoded: std::collections::HashMap<String, Value> = encs
        .into_par_iter()
        .map(|e| {
            let s = payload::encode(&e.bytes, e.gzip, LEVEL);
            (e.key, Value::String(s))
        })
        .collect();
    let mut take = |k: &str| encoded.remove(k).unwrap_or(Value::Null);

    let g = &a.hash_grid;
    let mut m = Map::new();
    m.insert("hash_grid".into(), take("hash_grid"));
    m.insert("hash_grid_shape".into(), shape(&g.shape.map(|x| x as u64)));
    m.insert(
        "hash_grid_res".into(),
        shape(&g.res.iter().map(|&r| u64::from(r)).collect::<Vec<_>>()),
    );
    for (prefix, layers) in [("spatial_mlp", &a.spatial_mlp), ("vdep_mlp", &a.vdep_mlp)] {
        for (k, l) in layers.iter().enumerate() {
            for (part, v, s) in [
                ("weight", &l.weight, &l.weight_shape),
                ("bias", &l.bias, &l.bias_shape),
            ] {
                let key = format!("{prefix}_l{k}_{part}");
                m.insert(key.clone(), take(&key));
                // The shape as read (validation checked its product), else the flat length.
                let s = if s.is_empty() {
                    vec![v.len() as u64]
                } else {
                    s.clone()
                };
                m.insert(format!("{key}_shape"), shape(&s));
            }
        }
    }
    m.insert("distance_grid".into(), take("distance_grid"));
    m.insert(
        "distance_grid_shape".into(),
        shape(&a.distance.shape.map(|x| x as u64)),
    );
    m.insert("distance_max".into(), f32_value(a.distance.max));
    m.insert("density".into(), take("density"));
    m.insert(
        "density_shape".into(),
        shape(&a.density.shape.map(|x| x as u64)),
    );
    m.insert("density_max".into(), f32_value(a.density.max));
    m.insert("sigma_threshold".into(), f32_value(a.sigma_threshold));

    let o = &a.optional;
    let mut opt = |key: &str, v: Option<Value>| {
        if let Some(v) = v {
            m.insert(key.into(), v);
        }
    };
    opt("model_type", o.model_type.clone().map(Value::String));
    opt("version", o.version.clone().map(Value::String));
    opt("bbox_min_xzy", o.bbox_min_xzy.map(|v| f32s(&v)));
    opt("bbox_max_xzy", o.bbox_max_xzy.map(|v| f32s(&v)));
    opt("camera_dist_minmax", o.camera_dist_minmax.map(|v| f32s(&v)));
    opt("camera_dist", o.camera_dist.map(f32_value));
    opt("camera_elev_minmax", o.camera_elev_minmax.map(|v| f32s(&v)));
    opt("camera_elev", o.camera_elev.map(f32_value));
    opt("camera_azim_minmax", o.camera_azim_minmax.map(|v| f32s(&v)));
    opt("camera_azim", o.camera_azim.map(f32_value));
    opt("camera_lookat_xyz", o.camera_lookat_xyz.map(|v| f32s(&v)));
    opt("background_color", o.background_color.map(|v| f32s(&v)));
    opt("exposure", o.exposure.map(f32_value));
    opt("gamma", o.gamma.map(f32_value));
    opt("color_temperature", o.color_temperature.map(f32_value));
    if let Some(mesh) = &a.mesh {
        opt("mesh_verts", Some(take("mesh_verts")));
        opt(
            "mesh_verts_shape",
            Some(shape(&[mesh.vertex_count() as u64, 3])),
        );
        opt("mesh_faces", Some(take("mesh_faces")));
        opt(
            "mesh_faces_shape",
            Some(shape(&[mesh.face_count() as u64, 3])),
        );
    }
    opt("split_diffuse_vdep", o.split_diffuse_vdep.map(Value::Bool));
    opt("warp_bound", o.warp_bound.map(f32_value));
    opt(
        "spatial_mlp_layer_num",
        o.spatial_mlp_layer_num.map(Value::from),
    );
    opt("vdep_mlp_layer_num", o.vdep_mlp_layer_num.map(Value::from));
    opt("viewdir_pos_freq", o.viewdir_pos_freq.map(Value::from));
    for (k, v) in &a.unknown {
        m.entry(k.clone()).or_insert_with(|| v.clone());
    }
    m
}

/// Updates the node's transform keys in place (key order is kept, so a rewrite of what was
/// read gives the same bytes).
fn set_transform(node: &mut Map<String, Value>, t: &NodeTransform) {
    let parts: [(&str, Option<Value>); 4] = [
        ("matrix", t.matrix.map(|v| f32s(&v))),
        ("translation", t.translation.map(|v| f32s(&v))),
        ("rotation", t.rotation.map(|v| f32s(&v))),
        ("scale", t.scale.map(|v| f32s(&v))),
    ];
    for (k, v) in parts {
        match v {
            Some(v) => {
                node.insert(k.into(), v);
            }
            None => {
                node.shift_remove(k);
            }
        }
    }
}

fn ensure_listed(root: &mut Map<String, Value>, list: &str) {
    let entry = root.entry(list.to_string()).or_insert_with(|| json!([]));
    if !entry.is_array() {
        *entry = json!([]);
    }
    if let Value::Array(a) = entry {
        if !a.iter().any(|v| v.as_str() == Some(EXTENSION_NAME)) {
            a.push(Value::String(EXTENSION_NAME.into()));
        }
    }
}

impl Document {
    /// A document of one node named `nerf_asset` without a transform, in one scene.
    pub fn from_asset(asset: Asset) -> Document {
        Document {
            nodes: vec![AssetNode {
                node_index: 0,
                name: Some("nerf_asset".into()),
                transform: NodeTransform::default(),
                asset,
            }],
            generator: Some(GENERATOR.to_string()),
            gltf_version: "2.0".into(),
            json: json!({
                "asset": {"version": "2.0", "generator": GENERATOR},
                "extensionsUsed": [EXTENSION_NAME],
                "extensionsRequired": [EXTENSION_NAME],
                "scene": 0,
                "scenes": [{"nodes": [0]}],
                "nodes": [{"name": "nerf_asset"}],
            }),
            bin: None,
        }
    }

    /// The complete glTF JSON value to write.
    fn to_json(&self, embed_bin: bool) -> Result<Value, FormatError> {
        let mut report = crate::Report::new();
        for n in &self.nodes {
            report.extend(validate_asset(&n.asset, n.node_index));
        }
        if report.has_errors() {
            return Err(FormatError::from_report(report));
        }
        let mut root = match &self.json {
            Value::Object(m) => m.clone(),
            _ => Map::new(),
        };
        let asset = root.entry("asset").or_insert_with(|| json!({}));
        if !asset.is_object() {
            *asset = json!({});
        }
        asset["version"] = json!("2.0");
        asset["generator"] = json!(GENERATOR);
        ensure_listed(&mut root, "extensionsUsed");
        ensure_listed(&mut root, "extensionsRequired");

        let nodes = root.entry("nodes").or_insert_with(|| json!([]));
        let Value::Array(nodes) = nodes else {
            return Err(FormatError::write("the document's nodes are not an array"));
        };
        let node_count = nodes.len();
        // Drop the placeholders of nodes that are no longer in the document.
        for node in nodes.iter_mut() {
            if let Some(exts) = node.get_mut("extensions").and_then(Value::as_object_mut) {
                if exts.get(EXTENSION_NAME).is_some_and(Value::is_null) {
                    exts.shift_remove(EXTENSION_NAME);
                }
            }
        }
        let encoded: Vec<Map<String, Value>> = self
            .nodes
            .par_iter()
            .map(|n| extension_object(&n.asset))
            .collect();
        for (n, ext) in self.nodes.iter().zip(encoded) {
            let Some(Value::Object(node)) = nodes.get_mut(n.node_index) else {
                return Err(FormatError::write(format!(
                    "node index {} does not exist (the document has {node_count} nodes)",
                    n.node_index
                )));
            };
            match &n.name {
                Some(name) => node.insert("name".into(), Value::String(name.clone())),
                None => node.shift_remove("name"),
            };
            set_transform(node, &n.transform);
            let exts = node.entry("extensions").or_insert_with(|| json!({}));
            if !exts.is_object() {
                *exts = json!({});
            }
            exts[EXTENSION_NAME] = Value::Object(ext);
        }
        for node in nodes.iter_mut() {
            if let Some(node) = node.as_object_mut() {
                if node
                    .get("extensions")
                    .and_then(Value::as_object)
                    .is_some_and(Map::is_empty)
                {
                    node.shift_remove("extensions");
                }
            }
        }
        // The Khronos validator wants the nodes reachable from a scene.
        let has_scenes = root
            .get("scenes")
            .and_then(Value::as_array)
            .is_some_and(|s| !s.is_empty());
        if !has_scenes {
            let roots: Vec<usize> = self.nodes.iter().map(|n| n.node_index).collect();
            root.insert("scenes".into(), json!([{ "nodes": roots }]));
            root.insert("scene".into(), json!(0));
        }
        if embed_bin {
            if let Some(bin) = &self.bin {
                // A .gltf cannot hold a BIN chunk: embed it where buffers[0] referred to it.
                if let Some(b0) = root
                    .get_mut("buffers")
                    .and_then(Value::as_array_mut)
                    .and_then(|b| b.first_mut())
                    .and_then(Value::as_object_mut)
                {
                    if !b0.contains_key("uri") {
                        b0.insert("uri".into(), Value::String(payload::encode(bin, false, 0)));
                    }
                }
            }
        }
        Ok(Value::Object(root))
    }

    /// The document as `.gltf` JSON bytes.
    pub fn to_gltf_bytes(&self) -> Result<Vec<u8>, FormatError> {
        let root = self.to_json(true)?;
        serde_json::to_vec(&root)
            .map_err(|e| FormatError::write(format!("cannot serialize json: {e}")))
    }

    /// The document as `.glb` bytes: the JSON chunk padded with spaces, a BIN chunk only
    /// when the source had one.
    pub fn to_glb_bytes(&self) -> Result<Vec<u8>, FormatError> {
        let root = self.to_json(false)?;
        let json = serde_json::to_vec(&root)
            .map_err(|e| FormatError::write(format!("cannot serialize json: {e}")))?;
        let total = 12
            + 8
            + json.len().div_ceil(4) * 4
            + self.bin.as_ref().map_or(0, |b| 8 + b.len().div_ceil(4) * 4);
        if total > u32::MAX as usize {
            return Err(FormatError::write(format!(
                "{total} bytes is too large for glb (at most 4 GiB)"
            )));
        }
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: total as u32,
            },
            json: Cow::Owned(json),
            bin: self.bin.as_deref().map(Cow::Borrowed),
        };
        glb.to_vec()
            .map_err(|e| FormatError::write(format!("cannot write glb: {e}")))
    }

    /// The bytes of `.gltf` or `.glb` by the path's extension (what [`Document::write_path`]
    /// writes; for callers that publish the file themselves).
    pub fn to_bytes_for(&self, path: impl AsRef<Path>) -> Result<Vec<u8>, FormatError> {
        let path = path.as_ref();
        match crate::document::glb_hint(path) {
            Some(true) => self.to_glb_bytes(),
            Some(false) => self.to_gltf_bytes(),
            None => Err(FormatError::write(
                "unsupported output extension, expected .gltf or .glb",
            )),
        }
        .map_err(|e| e.with_file(path.to_path_buf()))
    }

    /// Writes `.gltf` or `.glb` by the path's extension through the one publish API
    /// (atomic; an existing file is replaced only under [`Overwrite::Force`]).
    pub fn write_path(
        &self,
        path: impl AsRef<Path>,
        overwrite: Overwrite,
    ) -> Result<(), FormatError> {
        let path = path.as_ref();
        let bytes = self.to_bytes_for(path)?;
        nerf_asset_publish::publish_bytes(path, &bytes, overwrite)?;
        Ok(())
    }
}
