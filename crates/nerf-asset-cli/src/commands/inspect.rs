//! `nerf-asset inspect`: an overview in the style of gltf-transform's inspect.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use nerf_asset::format::AssetNode;
use nerf_asset_tools::inspect::overview;
use serde_json::Value;

use super::common;
use crate::exit::Status;
use crate::progress::{bytes, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Only this glTF node index (default: every extension node).
    #[arg(long)]
    pub node: Option<usize>,
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    let size = std::fs::metadata(&args.file).map(|m| m.len()).unwrap_or(0);
    let loaded = common::open_quietly(&args.file)?;
    let wall = start.elapsed();
    let nodes: Vec<&AssetNode> = match args.node {
        Some(n) => vec![loaded.node(Some(n))?],
        None => loaded.document.nodes.iter().collect(),
    };
    let info = overview(&args.file, size, &loaded, &nodes, wall);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        common::print_warnings(&loaded);
        print_text(&info);
    }
    Ok(Status::Success)
}

/// Formats a JSON value compactly for the text view (`[1, 2, 3]`, `2.2`, `"ngp"` -> `ngp`).
fn show(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Array(a) => format!("[{}]", a.iter().map(show).collect::<Vec<_>>().join(", ")),
        Value::Null => "-".into(),
        other => other.to_string(),
    }
}

/// `value` plus ` (default)` when the spec default was applied.
fn shown_opt(v: &Value) -> String {
    let mark = if v["default"].as_bool() == Some(true) {
        " (default)"
    } else {
        ""
    };
    format!("{}{mark}", show(&v["value"]))
}

fn print_text(info: &Value) {
    let row = |k: &str, v: String| println!("  {k:<20} {v}");
    println!(
        "{}  {} ({})",
        show(&info["file"]),
        bytes(info["size"].as_u64().unwrap_or(0)),
        show(&info["container"])
    );
    row(
        "glTF",
        format!(
            "{}, generator {}",
            show(&info["gltf_version"]),
            show(&info["generator"])
        ),
    );
    row("extension nodes", show(&info["extension_nodes"]));
    for n in info["nodes"].as_array().into_iter().flatten() {
        println!();
        println!(
            "node {} {}",
            n["node_index"],
            n["name"]
                .as_str()
                .map(|s| format!("\"{s}\""))
                .unwrap_or_default()
        );
        row(
            "transform",
            if n["transform"].is_null() {
                "identity".into()
            } else {
                show(&n["transform"])
            },
        );
        row(
            "model",
            format!(
                "model_type {}, version {}",
                shown_opt(&n["model_type"]),
                shown_opt(&n["version"])
            ),
        );
        let hg = &n["hash_grid"];
        row(
            "hash grid",
            format!(
                "{} levels x {} entries x {} features, f16, {}",
                hg["levels"],
                hg["table_size"],
                hg["features"],
                bytes(hg["bytes"].as_u64().unwrap_or(0))
            ),
        );
        row("resolutions", show(&hg["resolutions"]));
        for (key, label) in [("spatial_mlp", "spatial MLP"), ("vdep_mlp", "vdep MLP")] {
            let m = &n[key];
            let sizes: Vec<String> = m["sizes"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|s| s.to_string())
                .collect();
            row(
                label,
                format!(
                    "{} ({} layers, layer_num {})",
                    sizes.join(" -> "),
                    m["layers"],
                    shown_opt(&m["layer_num"])
                ),
            );
        }
        for (key, label, max_key) in [
            ("density", "density", "density_max"),
            ("distance_grid", "distance grid", "distance_max"),
        ] {
            let g = &n[key];
            let shape: Vec<String> = g["shape"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|s| s.to_string())
                .collect();
            row(
                label,
                format!(
                    "{} u8, {}, {max_key} {}, max q {}, {:.2}% nonzero",
                    shape.join(" x "),
                    bytes(g["bytes"].as_u64().unwrap_or(0)),
                    g["max"],
                    g["max_q"],
                    g["nonzero_fraction"].as_f64().unwrap_or(0.0) * 100.0
                ),
            );
        }
        row("sigma_threshold", show(&n["sigma_threshold"]));
        row(
            "bbox (xzy as stored)",
            format!(
                "{} .. {}",
                shown_opt(&n["bbox_min_xzy"]),
                shown_opt(&n["bbox_max_xzy"])
            ),
        );
        row(
            "encoding",
            format!(
                "warp_bound {}, viewdir_pos_freq {}, split_diffuse_vdep {}",
                shown_opt(&n["warp_bound"]),
                shown_opt(&n["viewdir_pos_freq"]),
                shown_opt(&n["split_diffuse_vdep"])
            ),
        );
        let c = &n["camera"];
        row(
            "camera",
            format!(
                "dist {} in {}, elev {} in {}",
                shown_opt(&c["dist"]),
                shown_opt(&c["dist_minmax"]),
                shown_opt(&c["elev"]),
                shown_opt(&c["elev_minmax"])
            ),
        );
        row(
            "",
            format!(
                "azim {} in {}, lookat {}",
                shown_opt(&c["azim"]),
                shown_opt(&c["azim_minmax"]),
                shown_opt(&c["lookat_xyz"])
            ),
        );
        let col = &n["colour"];
        row(
            "colour",
            format!(
                "background {}, exposure {}, gamma {}, color_temperature {}",
                shown_opt(&col["background_color"]),
                shown_opt(&col["exposure"]),
                shown_opt(&col["gamma"]),
                shown_opt(&col["color_temperature"])
            ),
        );
        row(
            "mesh",
            if n["mesh"].is_null() {
                "none".into()
            } else {
                format!(
                    "{} vertices, {} faces",
                    n["mesh"]["vertices"], n["mesh"]["faces"]
                )
            },
        );
        let unknown = n["unknown_keys"].as_array().map_or(0, Vec::len);
        row(
            "unknown keys",
            if unknown == 0 {
                "none".into()
            } else {
                show(&n["unknown_keys"])
            },
        );
        row(
            "decoded memory",
            bytes(n["decoded_bytes"].as_u64().unwrap_or(0)),
        );
    }
    println!();
    let r = &info["report"];
    println!(
        "report   {} errors, {} warnings, {} infos",
        r["errors"], r["warnings"], r["infos"]
    );
    let l = &info["load_ms"];
    let d = |k: &str| {
        duration(std::time::Duration::from_secs_f64(
            l[k].as_f64().unwrap_or(0.0) / 1e3,
        ))
    };
    println!(
        "load     parse {}, decode {}, validate {} (total {}, {} with file read)",
        d("parse"),
        d("decode"),
        d("validate"),
        d("total"),
        d("wall_including_read")
    );
}
