//! Field reading: one extension node's small fields (shapes, scalars, optional keys), each
//! shape checked against `Limits` before its payload is queued; and, once the payloads are
//! decoded, the typed [`Asset`] assembled from both.

use super::decode::{add_job, product, Decoded, Elem, Job, NodeOut};
use crate::asset::{Asset, Grid, HashGrid, Layer, Mesh, Optional};
use crate::fields::Fields;
use crate::limits::Limits;
use crate::payload;
use crate::problem::Code;
use serde_json::{Map, Value};
use std::collections::{BTreeMap, BTreeSet};

/// The small fields of one node, read before any payload.
pub(super) struct Pending {
    node_index: usize,
    pub(super) base: String,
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
    pub(super) unknown: Map<String, Value>,
    pub(super) broken: BTreeSet<String>,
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

pub(super) fn read_small(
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
pub(super) fn assemble(p: Pending, mut d: BTreeMap<String, Decoded>) -> NodeOut {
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
