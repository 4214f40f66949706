//! The viewer page of `web/`, embedded in the binary (so `nerf-asset serve` works from any
//! directory), and the HTML of the directory index.

use crate::routes::{encode, escape};

/// `(path under /viewer/, content type, body)`.
pub const FILES: &[(&str, &str, &str)] = &[
    (
        "index.html",
        "text/html; charset=utf-8",
        include_str!("../../../web/index.html"),
    ),
    ("app.js", JS, include_str!("../../../web/app.js")),
    (
        "nerf-asset-viewer.js",
        JS,
        include_str!("../../../web/nerf-asset-viewer.js"),
    ),
    ("loader.js", JS, include_str!("../../../web/loader.js")),
    ("host.js", JS, include_str!("../../../web/host.js")),
    ("gpu.js", JS, include_str!("../../../web/gpu.js")),
    (
        "gen/layout.js",
        JS,
        include_str!("../../../web/gen/layout.js"),
    ),
    (
        "gen/shaders.js",
        JS,
        include_str!("../../../web/gen/shaders.js"),
    ),
];

const JS: &str = "text/javascript; charset=utf-8";

pub fn file(path: &str) -> Option<(&'static str, &'static str)> {
    FILES
        .iter()
        .find(|(p, _, _)| *p == path)
        .map(|(_, t, b)| (*t, *b))
}

/// The directory index: one card per asset with its thumbnail and a link to the viewer.
pub fn index(title: &str, assets: &[String]) -> String {
    let mut cards = String::new();
    for a in assets {
        let href = crate::site::viewer_path(a);
        cards.push_str(&format!(
            "<a class=\"card\" href=\"{}\"><img src=\"/thumb/{}\" width=\"{s}\" height=\"{s}\" alt=\"\" loading=\"lazy\"><span>{}</span></a>\n",
            escape(&href),
            escape(&encode_path(a)),
            escape(a),
            s = crate::THUMB_SIDE,
        ));
    }
    if assets.is_empty() {
        cards.push_str("<p>No .gltf or .glb files here.</p>");
    }
    format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t} - nerf-asset</title>\
<style>body{{font:14px system-ui,sans-serif;margin:2em;background:#f4f4f4}}\
.grid{{display:flex;flex-wrap:wrap;gap:1em}}.card{{display:flex;flex-direction:column;\
align-items:center;background:#fff;padding:.5em;border-radius:6px;text-decoration:none;color:#222;\
box-shadow:0 1px 3px #0002}}.card img{{background:#ddd}}</style></head>\
<body><h1>{t}</h1><p>{n} asset(s). Thumbnails are rendered on the CPU backend.</p>\
<div class=\"grid\">\n{cards}</div></body></html>\n",
        t = escape(title),
        n = assets.len(),
    )
}

/// A relative path with each component percent-encoded (slashes kept).
fn encode_path(rel: &str) -> String {
    rel.split('/').map(encode).collect::<Vec<_>>().join("/")
}
