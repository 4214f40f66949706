//! Reading: container (glTF JSON or GLB), JSON, glTF validation, then every extension node's
//! fields (shapes first, `Limits` next, payloads last, in parallel), then validation.

use crate::asset::{Asset, Grid, HashGrid, Layer, Mesh, Optional, EXTENSION_NAME};
use crate::document::{AssetNode, Document, LoadTimings, NodeTransform};
use crate::fields::{type_name, Fields};
use crate::limits::Limits;
use crate::payload::{self, DecodeError};
use crate::problem::{Code, Report};
use crate::validate;
use half::f16;
use rayon::prelude::*;
use serde::Deserialize;
use serde_json::{Map, Value};
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// Output of the parse phase: the JSON root and what came with it.
struct Parsed {
    root: Value,
    bin: Option<Vec<u8>>,
}

pub(crate) fn load(
    bytes: &[u8],
    limits: &Limits,
    glb_hint: Option<bool>,
) -> (Option<Document>, Report, LoadTimings) {
    let t = Instant::now();
    let mut report = Report::new();
    let parsed = parse(bytes, glb_hint, &mut report);
    finish_load(parsed, limits, report, t)
}

/// Like [`load`], dropping the file bytes as soon as the JSON is parsed.
pub(crate) fn load_owned(
    bytes: Vec<u8>,
    limits: &Limits,
    glb_hint: Option<bool>,
) -> (Option<Document>, Report, LoadTimings) {
    let t = Instant::now();
    let mut report = Report::new();
    let parsed = parse(&bytes, glb_hint, &mut report);
    drop(bytes);
    finish_load(parsed, limits, report, t)
}

fn finish_load(
    parsed: Option<Parsed>,
    limits: &Limits,
    mut report: Report,
    t: Instant,
) -> (Option<Document>, Report, LoadTimings) {
    let mut timings = LoadTimings::default();
    let Some(parsed) = parsed else {
        timings.parse = t.elapsed();
        return (None, report, timings);
    };
    let doc = read_document(parsed, limits, &mut report, &mut timings, t);
    (doc, report, timings)
}

fn parse(bytes: &[u8], glb_hint: Option<bool>, report: &mut Report) -> Option<Parsed> {
    if bytes.is_empty() {
        report.add("", Code::EmptyFile, "file is empty");
        return None;
    }
    let (json, bin): (&[u8], Option<Vec<u8>>) = if bytes.starts_with(b"glTF") {
        let glb = split_glb(bytes, report)?;
        (glb.0, glb.1.map(<[u8]>::to_vec))
    } else {
        let looks_binary = bytes.len() >= 20 && &bytes[16..20] == b"JSON";
        if glb_hint == Some(true) || looks_binary {
            let magic = String::from_utf8_lossy(&bytes[..bytes.len().min(4)]).into_owned();
            report.add(
                "",
                Code::BadGlb,
                format!("bad glb magic {magic:?}, expected \"glTF\""),
            );
            return None;
        }
        (bytes, None)
    };
    let root: Value = match serde_json::from_slice(json) {
        Ok(v) => v,
        Err(e) => {
            report.add("", Code::BadJson, format!("not valid json: {e}"));
            return None;
        }
    };
    if !root.is_object() {
        report.add(
            "",
            Code::BadJson,
            format!(
                "top level is a json {}, expected an object",
                type_name(&root)
            ),
        );
        return None;
    }
    Some(Parsed { root, bin })
}

/// GLB header and chunks through the `gltf` crate, after the checks SEMANTICS.md section 1
/// adds (header length = file size, 4-aligned chunks); the crate would not catch a short
/// header length without underflowing.
fn split_glb<'a>(bytes: &'a [u8], report: &mut Report) -> Option<(&'a [u8], Option<&'a [u8]>)> {
    if bytes.len() < 20 {
        report.add(
            "",
            Code::BadGlb,
            format!(
                "file is {} bytes, too short for a glb header and json chunk",
                bytes.len()
            ),
        );
        return None;
    }
    let word = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let (version, length) = (word(4), word(8));
    if version != 2 {
        report.add(
            "",
            Code::BadGlb,
            format!("glb version {version}, expected 2"),
        );
        return None;
    }
    if length as usize != bytes.len() {
        report.add(
            "",
            Code::BadGlb,
            format!(
                "glb header length {length}, but the file is {} bytes",
                bytes.len()
            ),
        );
        return None;
    }
    let glb = match gltf::binary::Glb::from_slice(bytes) {
        Ok(g) => g,
        Err(e) => {
            report.add(
                "",
                Code::BadGlb,
                format!("malformed glb: {}", payload::lower(&e.to_string())),
            );
            return None;
        }
    };
    let (json, bin) = match (glb.json, glb.bin) {
        (std::borrow::Cow::Borrowed(j), b) => (
            j,
            b.map(|b| match b {
                std::borrow::Cow::Borrowed(b) => b,
                // from_slice only borrows.
                std::borrow::Cow::Owned(_) => &[][..],
            }),
        ),
        _ => {
            report.add("", Code::BadGlb, "malformed glb json chunk");
            return None;
        }
    };
    if json.len() % 4 != 0 || bin.is_some_and(|b| b.len() % 4 != 0) {
        report.add("", Code::BadGlb, "glb chunk length is not a multiple of 4");
        return None;
    }
    Some((json, bin))
}

/// glTF validation by the `gltf` crate, dropping only its complaint that our extension is
/// an unsupported required extension.
fn validate_gltf(root: &Value, report: &mut Report) -> Option<gltf::json::Root> {
    use gltf::json::validation::Validate;
    let typed = match gltf::json::Root::deserialize(root) {
        Ok(r) => r,
        Err(e) => {
            report.add(
                "",
                Code::GltfInvalid,
                format!("invalid gltf: {}", payload::lower(&e.to_string())),
            );
            return None;
        }
    };
    let mut found = Vec::new();
    typed.validate(&typed, gltf::json::Path::new, &mut |path, err| {
        found.push((path().to_string(), err));
    });
    for (path, err) in found {
        if err == gltf::json::validation::Error::Unsupported && path.contains(EXTENSION_NAME) {
            continue;
        }
        let msg = match err {
            gltf::json::validation::Error::Unsupported => {
                "required extension is not supported".to_string()
            }
            e => format!("invalid gltf: {e}").to_lowercase(),
        };
        report.add(path, Code::GltfInvalid, msg);
    }
    Some(typed)
}

fn read_document(
    mut parsed: Parsed,
    limits: &Limits,
    report: &mut Report,
    timings: &mut LoadTimings,
    t: Instant,
) -> Option<Document> {
    // Take the extension objects out first, so the rest is small to validate and keep.
    let mut exts: Vec<(usize, Value)> = Vec::new();
    if let Some(Value::Array(nodes)) = parsed.root.get_mut("nodes") {
        for (i, node) in nodes.iter_mut().enumerate() {
            if let Some(v) = node
                .get_mut("extensions")
                .and_then(|e| e.as_object_mut())
                .and_then(|e| e.get_mut(EXTENSION_NAME))
            {
                exts.push((i, std::mem::take(v)));
            }
        }
    }
    let typed = validate_gltf(&parsed.root, report);
    let declared = |list: &str| {
        parsed
            .root
            .get(list)
            .and_then(Value::as_array)
            .is_some_and(|a| a.iter().any(|v| v.as_str() == Some(EXTENSION_NAME)))
    };
    if !exts.is_empty() {
        for list in ["extensionsUsed", "extensionsRequired"] {
            if !declared(list) {
                report.add(
                    list,
                    Code::ExtensionNotDeclared,
                    format!("{EXTENSION_NAME} is used by a node but not listed in {list}"),
                );
            }
        }
    } else {
        report.add(
            "nodes",
            Code::NoExtensionNode,
            format!("no node carries the {EXTENSION_NAME} extension"),
        );
    }
    let asset_obj = parsed.root.get("asset");
    let generator = asset_obj
        .and_then(|a| a.get("generator"))
        .and_then(Value::as_str)
        .map(str::to_string);
    let gltf_version = asset_obj
        .and_then(|a| a.get("version"))
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_string();
    timings.parse = t.elapsed();

    let t = Instant::now();
    let assets = decode_nodes(exts, limits, report);
    timings.decode = t.elapsed();

    let t = Instant::now();
    let mut nodes = Vec::new();
    for (node_index, asset, broken) in assets {
        let r = validate::validate_asset_skipping(&asset, node_index, &broken);
        report.extend(r);
        let node_json = parsed.root["nodes"].get(node_index);
        let name = node_json
            .and_then(|n| n.get("name"))
            .and_then(Value::as_str)
            .map(str::to_string);
        let transform = typed
            .as_ref()
            .and_then(|r| r.nodes.get(node_index))
            .map(|n| NodeTransform {
                matrix: n.matrix,
                translation: n.translation,
                rotation: n.rotation.map(|q| q.0),
                scale: n.scale,
            })
            .unwrap_or_default();
        nodes.push(AssetNode {
            node_index,
            name,
            transform,
            asset,
        });
    }
    timings.validate = t.elapsed();
    if report.has_errors() || typed.is_none() {
        return None;
    }
    Some(Document {
        nodes,
        generator,
        gltf_version,
        json: parsed.root,
        bin: parsed.bin,
    })
}

/// Element type of a payload.
#[derive(Debug, Clone, Copy)]
enum Elem {
    F16,
    F32,
    U8,
    I32,
}

impl Elem {
    fn size(self) -> u64 {
        match self {
            Elem::U8 => 1,
            Elem::F16 => 2,
            Elem::F32 | Elem::I32 => 4,
        }
    }
}

enum Decoded {
    F16(Vec<f16>),
    F32(Vec<f32>),
    U8(Vec<u8>),
    I32(Vec<i32>),
}

/// One payload to decode once every shape has passed the limits.
struct Job {
    node: usize,
    key: String,
    data: String,
    elem: Elem,
    count: usize,
    shape: Vec<u64>,
    shape_key: String,
}

/// The small fields of one node, read before any payload.
struct Pending {
    node_index: usize,
    base: String,
    hash_shape: [usize; 3],
    hash_res: Vec<u32>,
    spatial: Vec<(Vec<u64>, Vec<u64>)>,
    vdep: Vec<(Vec<u64>, Vec<u64>)>,
    density_shape: [usize; 3],
    distance_shape: [usize; 3],
    density_max: f32,
    distance_max: f32,
    sigma_threshold: f32,
    optional: Optional,
    mesh_present: bool,
    unknown: Map<String, Value>,
    broken: BTreeSet<String>,
}

type JobResult = (usize, String, Result<Decoded, (Code, String)>);
type NodeOut = (usize, Asset, BTreeSet<String>);

fn decode_nodes(exts: Vec<(usize, Value)>, limits: &Limits, report: &mut Report) -> Vec<NodeOut> {
    let mut pendings = Vec::new();
    let mut jobs = Vec::new();
    let mut total_bytes: u64 = 0;
    let mut limit_hit = false;
    for (node_index, ext) in exts {
        let base = format!("nodes[{node_index}].extensions.{EXTENSION_NAME}");
        let Value::Object(map) = ext else {
            report.add(
                base,
                Code::WrongType,
                format!("expected an object, found {}", type_name(&ext)),
            );
            continue;
        };
        let mut f = Fields::new(map, base, report);
        let mut node_jobs = Vec::new();
        let mut pending = read_small(&mut f, node_index, limits, &mut node_jobs, &mut limit_hit);
        for j in &mut node_jobs {
            j.node = pendings.len();
            total_bytes = total_bytes.saturating_add(j.count as u64 * j.elem.size());
        }
        pending.unknown = f.unknown();
        pending.broken = std::mem::take(&mut f.broken);
        pendings.push(pending);
        jobs.extend(node_jobs);
    }
    if total_bytes > limits.max_total_bytes {
        report.add(
            "",
            Code::LimitExceeded,
            format!(
                "the file would decode to {total_bytes} bytes, over the limit of {}",
                limits.max_total_bytes
            ),
        );
        limit_hit = true;
    }
    if limit_hit {
        // SEMANTICS.md section 1: nothing is decoded unless every shape passed.
        return Vec::new();
    }

    let results: Vec<JobResult> = jobs
        .into_par_iter()
        .map(|job| {
            let r = decode_job(&job);
            (job.node, job.key, r)
        })
        .collect();

    let mut decoded: Vec<BTreeMap<String, Decoded>> =
        pendings.iter().map(|_| BTreeMap::new()).collect();
    for (node, key, r) in results {
        match r {
            Ok(d) => {
                decoded[node].insert(key, d);
            }
            Err((code, msg)) => {
                let p = &mut pendings[node];
                report.add(format!("{}.{key}", p.base), code, msg);
                p.broken.insert(key);
            }
        }
    }
    pendings
        .into_iter()
        .zip(decoded)
        .map(|(p, d)| assemble(p, d))
        .collect()
}

fn decode_job(job: &Job) -> Result<Decoded, (Code, String)> {
    // Bounded memory: nothing is allocated for a payload that cannot fill its buffer.
    let expected = job.count.saturating_mul(job.elem.size() as usize);
    let (decoded, r) = match payload::precheck(&job.data, expected) {
        Err(e) => (Decoded::U8(Vec::new()), Err(e)),
        Ok(()) => decode_typed(job),
    };
    match r {
        Ok(_) => Ok(decoded),
        Err(e) => {
            let msg = match &e {
                DecodeError::Base64(m) | DecodeError::Compression(m) => m.clone(),
                DecodeError::Length { actual } => {
                    let size = job.elem.size() as usize;
                    let dims: Vec<String> = job.shape.iter().map(u64::to_string).collect();
                    let have = if actual % size == 0 {
                        format!("length {}", actual / size)
                    } else {
                        format!("{actual} bytes (not a whole number of {size}-byte values)")
                    };
                    let product = if dims.len() > 1 {
                        format!(" = {}", dims.join(" x "))
                    } else {
                        String::new()
                    };
                    format!(
                        "{have}, expected {}{product} ({} {:?})",
                        job.count, job.shape_key, job.shape
                    )
                }
            };
            Err((e.code(), msg))
        }
    }
}

/// Decodes a payload that passed [`payload::precheck`] into its final, typed buffer.
fn decode_typed(job: &Job) -> (Decoded, Result<payload::Compressed, DecodeError>) {
    // The buffer is viewed as bytes; the view of an aligned typed Vec as u8 is always
    // valid, unlike the reverse on payload bytes.
    let n = job.count;
    match job.elem {
        Elem::U8 => {
            let mut v = vec![0u8; n];
            let r = payload::decode_into(&job.data, &mut v);
            (Decoded::U8(v), r)
        }
        Elem::F16 => {
            let mut v = vec![f16::ZERO; n];
            let r = payload::decode_into(&job.data, bytemuck::cast_slice_mut(&mut v));
            if cfg!(target_endian = "big") {
                v.iter_mut()
                    .for_each(|x| *x = f16::from_bits(u16::from_le(x.to_bits())));
            }
            (Decoded::F16(v), r)
        }
        Elem::F32 => {
            let mut v = vec![0f32; n];
            let r = payload::decode_into(&job.data, bytemuck::cast_slice_mut(&mut v));
            if cfg!(target_endian = "big") {
                v.iter_mut()
                    .for_each(|x| *x = f32::from_bits(u32::from_le(x.to_bits())));
            }
            (Decoded::F32(v), r)
        }
        Elem::I32 => {
            let mut v = vec![0i32; n];
            let r = payload::decode_into(&job.data, bytemuck::cast_slice_mut(&mut v));
            if cfg!(target_endian = "big") {
                v.iter_mut().for_each(|x| *x = i32::from_le(*x));
            }
            (Decoded::I32(v), r)
        }
    }
}

/// Product of a shape, or `None` on overflow.
fn product(shape: &[u64]) -> Option<u64> {
    shape.iter().try_fold(1u64, |a, &b| a.checked_mul(b))
}

fn add_job(
    jobs: &mut Vec<Job>,
    key: &str,
    shape_key: &str,
    shape: &[u64],
    elem: Elem,
    data: Option<String>,
) {
    let Some(data) = data else { return };
    // Callers checked the product against a limit; usize is 64-bit on supported targets.
    let count = product(shape).unwrap_or(0) as usize;
    jobs.push(Job {
        node: 0,
        key: key.to_string(),
        data,
        elem,
        count,
        shape: shape.to_vec(),
        shape_key: shape_key.to_string(),
    });
}

/// Checks `count <= limit`, reporting `LIMIT_EXCEEDED` at `key`.
fn within(
    f: &mut Fields,
    key: &str,
    count: Option<u64>,
    limit: u64,
    what: &str,
    hit: &mut bool,
) -> bool {
    match count {
        Some(c) if c <= limit => true,
        c => {
            let have = c.map_or("more than 2^64".to_string(), |c| c.to_string());
            f.fail(
                key,
                Code::LimitExceeded,
                format!("{have} {what}, over the limit of {limit}"),
            );
            *hit = true;
            false
        }
    }
}

fn read_small(
    f: &mut Fields,
    node_index: usize,
    limits: &Limits,
    jobs: &mut Vec<Job>,
    hit: &mut bool,
) -> Pending {
    let optional = read_optional(f);

    // Hash grid.
    let hash_shape = f.shape3("hash_grid_shape", "[levels, table size, features]");
    let hash_data = f.payload("hash_grid", true, false);
    if let Some(s) = hash_shape {
        if within(
            f,
            "hash_grid_shape",
            product(&s),
            limits.max_hash_values,
            "hash-grid values",
            hit,
        ) {
            add_job(
                jobs,
                "hash_grid",
                "hash_grid_shape",
                &s,
                Elem::F16,
                hash_data,
            );
        }
    }
    let hash_res = read_res(f);

    // MLPs: the layer counts in force decide which keys are required.
    let spatial_n = optional
        .spatial_mlp_layer_num
        .unwrap_or(crate::defaults::SPATIAL_MLP_LAYER_NUM);
    let vdep_n = optional
        .vdep_mlp_layer_num
        .unwrap_or(crate::defaults::VDEP_MLP_LAYER_NUM);
    let spatial = read_layers(f, "spatial_mlp", spatial_n, limits, jobs, hit);
    let vdep = read_layers(f, "vdep_mlp", vdep_n, limits, jobs, hit);

    // Grids.
    let mut grid =
        |f: &mut Fields, key: &str, shape_key: &str, jobs: &mut Vec<Job>| -> [usize; 3] {
            let s = f.shape3(shape_key, "[nx, ny, nz]");
            let data = f.payload(key, true, false);
            match s {
                Some(s)
                    if within(
                        f,
                        shape_key,
                        product(&s),
                        limits.max_grid_voxels,
                        "voxels",
                        hit,
                    ) =>
                {
                    add_job(jobs, key, shape_key, &s, Elem::U8, data);
                    [s[0] as usize, s[1] as usize, s[2] as usize]
                }
                _ => {
                    f.broken.insert(key.to_string());
                    [0; 3]
                }
            }
        };
    let distance_shape = grid(f, "distance_grid", "distance_grid_shape", jobs);
    let density_shape = grid(f, "density", "density_shape", jobs);
    let distance_max = f.f32("distance_max", true).unwrap_or(0.0);
    let density_max = f.f32("density_max", true).unwrap_or(0.0);
    let sigma_threshold = f.f32("sigma_threshold", true).unwrap_or(1.0);

    let mesh_present = read_mesh(f, limits, jobs, hit);

    let hash_shape_usize = match hash_shape {
        Some(s) if !f.broken.contains("hash_grid_shape") => {
            [s[0] as usize, s[1] as usize, s[2] as usize]
        }
        _ => {
            f.broken.insert("hash_grid".to_string());
            [0; 3]
        }
    };
    Pending {
        node_index,
        base: f.base.clone(),
        hash_shape: hash_shape_usize,
        hash_res,
        spatial,
        vdep,
        density_shape,
        distance_shape,
        density_max,
        distance_max,
        sigma_threshold,
        optional,
        mesh_present,
        unknown: Map::new(),
        broken: BTreeSet::new(),
    }
}

fn read_res(f: &mut Fields) -> Vec<u32> {
    let Some(res) = f.shape("hash_grid_res", true) else {
        return Vec::new();
    };
    let mut out = Vec::with_capacity(res.len());
    for (i, r) in res.iter().enumerate() {
        match u32::try_from(*r) {
            Ok(r) => out.push(r),
            Err(_) => {
                f.fail(
                    "hash_grid_res",
                    Code::OutOfRange,
                    format!("hash_grid_res[{i}] = {r}, expected 1 ..= 16777216"),
                );
                return Vec::new();
            }
        }
    }
    out
}

/// Reads `{prefix}_l{k}_*` shapes for `k < n`, queueing their payloads.
fn read_layers(
    f: &mut Fields,
    prefix: &str,
    n: u32,
    limits: &Limits,
    jobs: &mut Vec<Job>,
    hit: &mut bool,
) -> Vec<(Vec<u64>, Vec<u64>)> {
    let mut layers = Vec::new();
    for k in 0..n {
        let mut one = |part: &str, f: &mut Fields, jobs: &mut Vec<Job>| -> Vec<u64> {
            let key = format!("{prefix}_l{k}_{part}");
            let shape_key = format!("{key}_shape");
            let data = f.payload(&key, true, false);
            let shape = f.shape(&shape_key, true);
            match shape {
                Some(s)
                    if within(
                        f,
                        &shape_key,
                        product(&s),
                        limits.max_total_bytes / 4,
                        "values",
                        hit,
                    ) =>
                {
                    add_job(jobs, &key, &shape_key, &s, Elem::F32, data);
                    s
                }
                _ => {
                    f.broken.insert(key);
                    Vec::new()
                }
            }
        };
        let w = one("weight", f, jobs);
        let b = one("bias", f, jobs);
        layers.push((w, b));
    }
    layers
}

/// Mesh keys: present if any is; empty payloads (`""`, prefix only, `null`, `[]`) are allowed.
fn read_mesh(f: &mut Fields, limits: &Limits, jobs: &mut Vec<Job>, hit: &mut bool) -> bool {
    let keys = [
        "mesh_verts",
        "mesh_verts_shape",
        "mesh_faces",
        "mesh_faces_shape",
    ];
    if !keys.iter().any(|k| f.has(k)) {
        for k in keys {
            f.known.insert(k.to_string());
        }
        return false;
    }
    for (key, elem, limit, what) in [
        (
            "mesh_verts",
            Elem::F16,
            limits.max_mesh_vertices,
            "mesh vertices",
        ),
        ("mesh_faces", Elem::I32, limits.max_mesh_faces, "mesh faces"),
    ] {
        let shape_key = format!("{key}_shape");
        let data = f.payload(key, true, true);
        let empty = data
            .as_deref()
            .is_some_and(|d| payload::strip_data_uri(d).is_ok_and(str::is_empty));
        let shape = if empty && !f.has(&shape_key) {
            f.known.insert(shape_key.clone());
            Some(vec![0, 3])
        } else {
            f.shape(&shape_key, true)
        };
        let Some(shape) = shape else {
            f.broken.insert(key.to_string());
            continue;
        };
        let rows_ok = shape.len() == 2 && shape[1] == 3;
        if !rows_ok && product(&shape) != Some(0) {
            f.fail(
                &shape_key,
                Code::ShapeMismatch,
                format!("{shape_key} is {shape:?}, expected [n, 3]"),
            );
            f.broken.insert(key.to_string());
            continue;
        }
        let rows = if rows_ok { Some(shape[0]) } else { Some(0) };
        if !within(f, &shape_key, rows, limit, what, hit) {
            f.broken.insert(key.to_string());
            continue;
        }
        let shape = if rows_ok { shape } else { vec![0, 3] };
        add_job(jobs, key, &shape_key, &shape, elem, data);
    }
    true
}

fn read_optional(f: &mut Fields) -> Optional {
    Optional {
        model_type: f.string("model_type"),
        version: f.string("version"),
        bbox_min_xzy: f.vec("bbox_min_xzy"),
        bbox_max_xzy: f.vec("bbox_max_xzy"),
        camera_dist_minmax: f.vec("camera_dist_minmax"),
        camera_dist: f.f32("camera_dist", false),
        camera_elev_minmax: f.vec("camera_elev_minmax"),
        camera_elev: f.f32("camera_elev", false),
        camera_azim_minmax: f.vec("camera_azim_minmax"),
        camera_azim: f.f32("camera_azim", false),
        camera_lookat_xyz: f.vec("camera_lookat_xyz"),
        background_color: f.vec("background_color"),
        exposure: f.f32("exposure", false),
        gamma: f.f32("gamma", false),
        color_temperature: f.f32("color_temperature", false),
        split_diffuse_vdep: f.bool("split_diffuse_vdep"),
        warp_bound: f.f32("warp_bound", false),
        spatial_mlp_layer_num: f.int("spatial_mlp_layer_num", 1, 64),
        vdep_mlp_layer_num: f.int("vdep_mlp_layer_num", 1, 64),
        viewdir_pos_freq: f.int("viewdir_pos_freq", 0, 64),
    }
}

/// Builds the typed asset; failed fields get empty placeholders (listed in `broken`).
fn assemble(p: Pending, mut d: BTreeMap<String, Decoded>) -> NodeOut {
    let mut take_f32 = |key: &str| match d.remove(key) {
        Some(Decoded::F32(v)) => v,
        _ => Vec::new(),
    };
    let layers = |prefix: &str,
                  shapes: Vec<(Vec<u64>, Vec<u64>)>,
                  take: &mut dyn FnMut(&str) -> Vec<f32>| {
        shapes
            .into_iter()
            .enumerate()
            .map(|(k, (ws, bs))| Layer {
                weight: take(&format!("{prefix}_l{k}_weight")),
                weight_shape: ws,
                bias: take(&format!("{prefix}_l{k}_bias")),
                bias_shape: bs,
            })
            .collect::<Vec<_>>()
    };
    let spatial_mlp = layers("spatial_mlp", p.spatial, &mut take_f32);
    let vdep_mlp = layers("vdep_mlp", p.vdep, &mut take_f32);
    let mut u8s = |key: &str| match d.remove(key) {
        Some(Decoded::U8(v)) => v,
        _ => Vec::new(),
    };
    let density = u8s("density");
    let distance = u8s("distance_grid");
    let table = match d.remove("hash_grid") {
        Some(Decoded::F16(v)) => v,
        _ => Vec::new(),
    };
    let mesh = p.mesh_present.then(|| Mesh {
        verts: match d.remove("mesh_verts") {
            Some(Decoded::F16(v)) => v,
            _ => Vec::new(),
        },
        faces: match d.remove("mesh_faces") {
            Some(Decoded::I32(v)) => v,
            _ => Vec::new(),
        },
    });
    let asset = Asset {
        hash_grid: HashGrid {
            shape: p.hash_shape,
            res: p.hash_res,
            table,
        },
        spatial_mlp,
        vdep_mlp,
        density: Grid {
            shape: p.density_shape,
            data: density,
            max: p.density_max,
        },
        distance: Grid {
            shape: p.distance_shape,
            data: distance,
            max: p.distance_max,
        },
        sigma_threshold: p.sigma_threshold,
        optional: p.optional,
        mesh,
        unknown: p.unknown,
    };
    (p.node_index, asset, p.broken)
}
