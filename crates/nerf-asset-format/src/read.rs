//! Reading: container (glTF JSON or GLB), JSON, glTF validation, then every extension node's
//! fields (shapes first, `Limits` next, payloads last, in parallel), then validation.
//!
//! One job per module: [`container`] (GLB chunks, the JSON root, the `gltf` crate's
//! validation), [`node`] (one node's fields against `Limits`, and the typed asset built from
//! them), [`decode`] (the schedule: limits across the file, payloads in parallel); this file
//! runs them in order and builds the [`Document`].

mod container;
mod decode;
mod node;

use crate::asset::EXTENSION_NAME;
use crate::document::{AssetNode, Document, LoadTimings, NodeTransform};
use crate::limits::Limits;
use crate::problem::{Code, Report};
use crate::validate;
use container::{parse, validate_gltf, Parsed};
use decode::decode_nodes;
use serde_json::Value;
use std::time::Instant;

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
