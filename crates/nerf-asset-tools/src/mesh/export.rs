//! Writers for the coarse mesh: Wavefront OBJ (text), PLY (binary little-endian), GLB and
//! glTF.
//!
//! OBJ and PLY keep the asset frame (Z-up) unless [`Up::Y`] is asked for. GLB always follows
//! SEMANTICS.md section 2 so that the mesh lines up with the neural asset: the positions are
//! written in glTF's Y-up frame, `(x, y, z) -> (x, z, -y)`, as a mesh primitive attached to
//! the very node that carries `ADOBE_nerf_asset`, whose transform is kept; the glTF world
//! position of a vertex is then `NodeWorld * Rx(-90deg) * asset`, exactly where the importer
//! puts the neural asset's content.
//!
//! The GLB is built from the glTF JSON the format crate writes (the extension and its data
//! URIs untouched; the format crate's writer has no API for foreign buffers): the buffer
//! view, accessor and mesh objects are `gltf-json` types, serialized and appended to that
//! JSON, the geometry goes into the GLB BIN chunk as buffer 0 (a data URI in a `.gltf`) and
//! the container is written by `gltf::binary::Glb`.

use std::io::{self, Write};
use std::path::Path;

use gltf::json;
use gltf::json::validation::{Checked, USize64};
use serde_json::Value;

use super::frame::{asset_to_gltf, Up};
use super::tri::TriMesh;
use super::MeshError;

/// An output format, chosen from a file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    Obj,
    Ply,
    Glb,
    Gltf,
}

impl MeshFormat {
    /// `.obj`, `.ply`, `.glb` or `.gltf` (case-insensitive); anything else is an error naming
    /// the path.
    pub fn from_path(path: &Path) -> Result<MeshFormat, MeshError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("obj") => Ok(MeshFormat::Obj),
            Some("ply") => Ok(MeshFormat::Ply),
            Some("glb") => Ok(MeshFormat::Glb),
            Some("gltf") => Ok(MeshFormat::Gltf),
            _ => Err(MeshError::Option(format!(
                "{}: unknown output format, expected .obj, .ply, .glb or .gltf",
                path.display()
            ))),
        }
    }
}

/// Writes `mesh` as Wavefront OBJ: `v x y z` lines (shortest f32 round-trip form, so f16
/// values are exact) and 1-based `f a b c` lines, counter-clockwise from outside.
pub fn export_obj(mesh: &TriMesh, up: Up, out: &mut impl Write) -> io::Result<()> {
    let mut w = io::BufWriter::new(out);
    writeln!(
        w,
        "# nerf-asset coarse mesh: {} vertices, {} faces, {}",
        mesh.vertex_count(),
        mesh.face_count(),
        frame_comment(up)
    )?;
    for &p in &mesh.positions {
        let [x, y, z] = up.apply(p);
        writeln!(w, "v {x} {y} {z}")?;
    }
    for f in &mesh.faces {
        writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1)?;
    }
    w.flush()
}

/// Writes `mesh` as binary little-endian PLY: `vertex` (float x, y, z) and `face`
/// (`list uchar int vertex_indices`), the property names most readers expect.
pub fn export_ply(mesh: &TriMesh, up: Up, out: &mut impl Write) -> io::Result<()> {
    let mut w = io::BufWriter::new(out);
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment nerf-asset coarse mesh, {}\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        frame_comment(up),
        mesh.vertex_count(),
        mesh.face_count()
    )?;
    for &p in &mesh.positions {
        for c in up.apply(p) {
            w.write_all(&c.to_le_bytes())?;
        }
    }
    for f in &mesh.faces {
        w.write_all(&[3u8])?;
        for &i in f {
            w.write_all(&(i as i32).to_le_bytes())?;
        }
    }
    w.flush()
}

fn frame_comment(up: Up) -> &'static str {
    match up {
        Up::Z => "asset frame (Z-up)",
        Up::Y => "Y-up frame (x, z, -y)",
    }
}

/// Returns GLB bytes of the glTF document `root` (JSON as the format crate writes it) with
/// `mesh` attached as a mesh primitive to `nodes[node]`, the node carrying the neural asset;
/// the geometry is the BIN chunk.
pub fn export_glb(root: &Value, node: usize, mesh: &TriMesh) -> Result<Vec<u8>, MeshError> {
    let (root, bin) = attach_mesh(root, node, mesh)?;
    let json_bytes = serde_json::to_vec(&root).map_err(|e| MeshError::Gltf(e.to_string()))?;
    if json_bytes.len() + bin.len() + 64 > u32::MAX as usize {
        return Err(MeshError::TooLarge(
            "the document is too large for glb (at most 4 GiB)".into(),
        ));
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            // Computed by `to_vec`.
            length: 0,
        },
        json: json_bytes.into(),
        bin: Some(bin.into()),
    };
    glb.to_vec().map_err(|e| MeshError::Gltf(e.to_string()))
}

/// As [`export_glb`], as `.gltf` JSON bytes: the geometry buffer is embedded as a base64 data
/// URI (the prefix SEMANTICS.md section 1 uses).
pub fn export_gltf(root: &Value, node: usize, mesh: &TriMesh) -> Result<Vec<u8>, MeshError> {
    use base64::Engine as _;
    let (mut root, bin) = attach_mesh(root, node, mesh)?;
    root["buffers"][0]["uri"] = Value::String(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    ));
    serde_json::to_vec(&root).map_err(|e| MeshError::Gltf(e.to_string()))
}

/// Appends buffer 0 (the geometry), two buffer views, two accessors and a mesh to `root` and
/// points `nodes[node].mesh` at it. Returns the new JSON and the buffer's bytes.
///
/// The new buffer must be `buffers[0]` (the GLB BIN chunk is buffer 0): buffers the document
/// already has (with URIs) move up one index. A document that relies on a BIN chunk it does
/// not carry (a buffer without URI) cannot be merged and is an error. A mesh already on the
/// node is replaced (the old one stays in `meshes`, unused).
fn attach_mesh(root: &Value, node: usize, mesh: &TriMesh) -> Result<(Value, Vec<u8>), MeshError> {
    let err = |m: String| MeshError::Gltf(m);
    if mesh.face_count() == 0 {
        return Err(MeshError::NoMesh);
    }
    let mut root = root.clone();
    let obj = root
        .as_object_mut()
        .ok_or_else(|| err("the document root is not a JSON object".into()))?;
    for key in ["nodes", "buffers", "bufferViews", "accessors", "meshes"] {
        match obj.get(key) {
            None => {
                obj.insert(key.into(), Value::Array(Vec::new()));
            }
            Some(v) if !v.is_array() => return Err(err(format!("{key}: not an array"))),
            Some(_) => {}
        }
    }
    let node_count = obj["nodes"].as_array().map_or(0, Vec::len);
    if node >= node_count || !obj["nodes"][node].is_object() {
        return Err(err(format!(
            "nodes[{node}]: no such node object (the document has {node_count} nodes)"
        )));
    }

    // Geometry: f32 positions in glTF's frame, then u32 indices (both 4-aligned).
    let positions: Vec<[f32; 3]> = mesh.positions.iter().map(|&p| asset_to_gltf(p)).collect();
    let mut bin = Vec::with_capacity(positions.len() * 12 + mesh.faces.len() * 12);
    for p in &positions {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let positions_len = bin.len();
    for f in &mesh.faces {
        for i in f {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let indices_len = bin.len() - positions_len;
    let (min, max) = bounds(&positions);

    // Make room for the geometry buffer at index 0.
    let buffers = obj["buffers"].as_array_mut().expect("made an array above");
    if buffers.iter().any(|b| b.get("uri").is_none()) {
        return Err(err(
            "buffers: the document refers to a GLB binary chunk it does not carry".into(),
        ));
    }
    let geometry = json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: Some("coarse mesh".into()),
        uri: None,
        extensions: None,
        extras: Default::default(),
    };
    buffers.insert(0, to_value(&geometry)?);
    for v in obj["bufferViews"]
        .as_array_mut()
        .expect("made an array above")
    {
        if let Some(b) = v.get("buffer").and_then(Value::as_u64) {
            v["buffer"] = Value::from(b + 1);
        }
    }

    let view = |offset: usize, len: usize, target: json::buffer::Target| json::buffer::View {
        buffer: json::Index::new(0),
        byte_length: USize64::from(len),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: None,
        name: None,
        target: Some(Checked::Valid(target)),
        extensions: None,
        extras: Default::default(),
    };
    let pos_view = push(
        obj,
        "bufferViews",
        to_value(&view(0, positions_len, json::buffer::Target::ArrayBuffer))?,
    );
    let idx_view = push(
        obj,
        "bufferViews",
        to_value(&view(
            positions_len,
            indices_len,
            json::buffer::Target::ElementArrayBuffer,
        ))?,
    );
    let accessor = |view: usize,
                    count: usize,
                    component: json::accessor::ComponentType,
                    type_: json::accessor::Type,
                    min: Option<Value>,
                    max: Option<Value>| json::Accessor {
        buffer_view: Some(json::Index::new(view as u32)),
        byte_offset: None,
        count: USize64::from(count),
        component_type: Checked::Valid(json::accessor::GenericComponentType(component)),
        extensions: None,
        extras: Default::default(),
        type_: Checked::Valid(type_),
        min,
        max,
        name: None,
        normalized: false,
        sparse: None,
    };
    // min/max written as the exact f64 value of each f32, so they equal the data bit for bit.
    let vec3 = |v: [f32; 3]| Value::from(v.map(f64::from).to_vec());
    let pos_acc = push(
        obj,
        "accessors",
        to_value(&accessor(
            pos_view,
            positions.len(),
            json::accessor::ComponentType::F32,
            json::accessor::Type::Vec3,
            Some(vec3(min)),
            Some(vec3(max)),
        ))?,
    );
    let idx_acc = push(
        obj,
        "accessors",
        to_value(&accessor(
            idx_view,
            mesh.faces.len() * 3,
            json::accessor::ComponentType::U32,
            json::accessor::Type::Scalar,
            None,
            None,
        ))?,
    );
    let primitive = json::mesh::Primitive {
        attributes: [(
            Checked::Valid(json::mesh::Semantic::Positions),
            json::Index::new(pos_acc as u32),
        )]
        .into_iter()
        .collect(),
        extensions: None,
        extras: Default::default(),
        indices: Some(json::Index::new(idx_acc as u32)),
        material: None,
        mode: Checked::Valid(json::mesh::Mode::Triangles),
        targets: None,
    };
    let gmesh = json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some("coarse mesh".into()),
        primitives: vec![primitive],
        weights: None,
    };
    let mesh_index = push(obj, "meshes", to_value(&gmesh)?);
    obj["nodes"][node]["mesh"] = Value::from(mesh_index);
    Ok((root, bin))
}

/// Appends `v` to the array `obj[key]` (made an array by the caller) and returns its index.
fn push(obj: &mut serde_json::Map<String, Value>, key: &str, v: Value) -> usize {
    match obj.get_mut(key) {
        Some(Value::Array(a)) => {
            a.push(v);
            a.len() - 1
        }
        _ => unreachable!("{key} was made an array before"),
    }
}

fn to_value<T: serde::Serialize>(v: &T) -> Result<Value, MeshError> {
    serde_json::to_value(v).map_err(|e| MeshError::Gltf(e.to_string()))
}

fn bounds(p: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let first = p.first().copied().unwrap_or([0.0; 3]);
    p.iter().fold((first, first), |(mut lo, mut hi), q| {
        for a in 0..3 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
        (lo, hi)
    })
}

/// Writes `mesh` to `path` as OBJ or PLY (by extension) in the `up` frame. GLB needs the
/// document: use [`export_glb`].
pub fn export_path(mesh: &TriMesh, up: Up, path: &Path) -> Result<(), MeshError> {
    let io_err = |source| MeshError::Io {
        path: path.display().to_string(),
        source,
    };
    let format = MeshFormat::from_path(path)?;
    let mut file = std::fs::File::create(path).map_err(io_err)?;
    match format {
        MeshFormat::Obj => export_obj(mesh, up, &mut file).map_err(io_err),
        MeshFormat::Ply => export_ply(mesh, up, &mut file).map_err(io_err),
        MeshFormat::Glb | MeshFormat::Gltf => Err(MeshError::Option(format!(
            "{}: a glTF export needs the document (export_glb, export_gltf)",
            path.display()
        ))),
    }
}
