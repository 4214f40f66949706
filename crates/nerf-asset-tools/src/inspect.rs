//! The overview `nerf-asset inspect --json` prints, as a JSON value: shapes, memory, MLP
//! sizes, camera and colour values (each with whether the spec default applied), load
//! timings. Shared by the CLI and the Python bindings (`Asset.info`), so both say the same.

use std::path::Path;

use nerf_asset::format::{Asset, AssetNode, Grid, Layer};
use nerf_asset::AssetFile;
use serde_json::{json, Value};

/// A value with whether the spec default was applied (the key was absent).
fn opt(value: impl ToJson, present: bool) -> Value {
    json!({ "value": value.to_json(), "default": !present })
}

/// JSON with f32 values in their shortest round-trip form (`0.1`, not `0.10000000149011612`).
trait ToJson {
    fn to_json(&self) -> Value;
}

impl ToJson for f32 {
    fn to_json(&self) -> Value {
        // The shortest decimal that reads back as this f32, as an f64 JSON number.
        format!("{self}")
            .parse::<f64>()
            .ok()
            .and_then(serde_json::Number::from_f64)
            .map_or(Value::Null, Value::Number)
    }
}

impl<const N: usize> ToJson for [f32; N] {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(ToJson::to_json).collect())
    }
}

macro_rules! plain_json {
    ($($t:ty),*) => {$(
        impl ToJson for $t {
            fn to_json(&self) -> Value {
                json!(self)
            }
        }
    )*};
}
plain_json!(u32, bool, String);

fn layer_sizes(layers: &[Layer]) -> Vec<usize> {
    let mut sizes = Vec::new();
    if let Some(first) = layers.first() {
        sizes.push(first.n_in());
    }
    sizes.extend(layers.iter().map(Layer::n_out));
    sizes
}

fn grid_info(g: &Grid) -> Value {
    let nonzero = g.data.iter().filter(|&&q| q > 0).count();
    let max_q = g.data.iter().copied().max().unwrap_or(0);
    json!({
        "shape": g.shape,
        "bytes": g.data.len(),
        "max": g.max.to_json(),
        "max_q": max_q,
        "nonzero_fraction": if g.data.is_empty() { 0.0 } else { nonzero as f64 / g.data.len() as f64 },
    })
}

fn asset_info(node: &AssetNode) -> Value {
    let a: &Asset = &node.asset;
    let o = &a.optional;
    let hg = &a.hash_grid;
    let mesh = a
        .mesh
        .as_ref()
        .map(|m| json!({"vertices": m.vertex_count(), "faces": m.face_count()}));
    json!({
        "node_index": node.node_index,
        "name": node.name,
        "transform": if node.transform.is_empty() { Value::Null } else { node.transform.matrix().to_json() },
        "model_type": opt(a.model_type(), o.model_type.is_some()),
        "version": opt(a.version(), o.version.is_some()),
        "hash_grid": {
            "levels": hg.levels(),
            "table_size": hg.table_size(),
            "features": hg.features(),
            "resolutions": hg.res,
            "bytes": hg.table.len() * 2,
        },
        "spatial_mlp": {
            "layers": a.spatial_mlp.len(),
            "sizes": layer_sizes(&a.spatial_mlp),
            "layer_num": opt(a.spatial_mlp_layer_num(), o.spatial_mlp_layer_num.is_some()),
        },
        "vdep_mlp": {
            "layers": a.vdep_mlp.len(),
            "sizes": layer_sizes(&a.vdep_mlp),
            "layer_num": opt(a.vdep_mlp_layer_num(), o.vdep_mlp_layer_num.is_some()),
        },
        "density": grid_info(&a.density),
        "distance_grid": grid_info(&a.distance),
        "sigma_threshold": a.sigma_threshold.to_json(),
        "bbox_min_xzy": opt(a.bbox_min_xzy(), o.bbox_min_xzy.is_some()),
        "bbox_max_xzy": opt(a.bbox_max_xzy(), o.bbox_max_xzy.is_some()),
        "warp_bound": opt(a.warp_bound(), o.warp_bound.is_some()),
        "split_diffuse_vdep": opt(a.split_diffuse_vdep(), o.split_diffuse_vdep.is_some()),
        "viewdir_pos_freq": opt(a.viewdir_pos_freq(), o.viewdir_pos_freq.is_some()),
        "camera": {
            "dist": opt(a.camera_dist(), o.camera_dist.is_some()),
            "dist_minmax": opt(a.camera_dist_minmax(), o.camera_dist_minmax.is_some()),
            "elev": opt(a.camera_elev(), o.camera_elev.is_some()),
            "elev_minmax": opt(a.camera_elev_minmax(), o.camera_elev_minmax.is_some()),
            "azim": opt(a.camera_azim(), o.camera_azim.is_some()),
            "azim_minmax": opt(a.camera_azim_minmax(), o.camera_azim_minmax.is_some()),
            "lookat_xyz": opt(a.camera_lookat_xyz(), o.camera_lookat_xyz.is_some()),
        },
        "colour": {
            "background_color": opt(a.background_color(), o.background_color.is_some()),
            "exposure": opt(a.exposure(), o.exposure.is_some()),
            "gamma": opt(a.gamma(), o.gamma.is_some()),
            "color_temperature": opt(a.color_temperature(), o.color_temperature.is_some()),
        },
        "mesh": mesh,
        "unknown_keys": a.unknown.keys().collect::<Vec<_>>(),
        "decoded_bytes": hg.table.len() * 2
            + a.spatial_mlp.iter().chain(&a.vdep_mlp).map(|l| (l.weight.len() + l.bias.len()) * 4).sum::<usize>()
            + a.density.data.len() + a.distance.data.len()
            + a.mesh.as_ref().map_or(0, |m| m.verts.len() * 2 + m.faces.len() * 4),
    })
}

/// The overview of `nodes` of `loaded` (read from `file`, `size` bytes; `wall` is the time
/// the load took including the read).
pub fn overview(
    file: &Path,
    size: u64,
    loaded: &AssetFile,
    nodes: &[&AssetNode],
    wall: std::time::Duration,
) -> Value {
    let t = &loaded.timings;
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    json!({
        "file": file.display().to_string(),
        "size": size,
        "container": if file.extension().is_some_and(|e| e.eq_ignore_ascii_case("glb")) { "glb" } else { "gltf" },
        "gltf_version": loaded.document.gltf_version,
        "generator": loaded.document.generator,
        "extension_nodes": loaded.document.nodes.iter().map(|n| n.node_index).collect::<Vec<_>>(),
        "nodes": nodes.iter().map(|n| asset_info(n)).collect::<Vec<_>>(),
        "report": {
            "errors": loaded.report.errors().count(),
            "warnings": loaded.report.warnings().count(),
            "infos": loaded.report.infos().count(),
        },
        "load_ms": {
            "parse": ms(t.parse),
            "decode": ms(t.decode),
            "validate": ms(t.validate),
            "total": ms(t.total()),
            "wall_including_read": ms(wall),
        },
    })
}
