//! Request handling: method and size checks, then one function per route.

use nerf_asset::{CameraRequest, FrameRequest};
use percent_encoding::{percent_decode_str, utf8_percent_encode, AsciiSet, NON_ALPHANUMERIC};
use tiny_http::{Header, Method, Request, Response};

use crate::render::Renderer;
use crate::site::{Refusal, Site};

/// A response body with its status and content type.
struct Reply {
    status: u16,
    content_type: &'static str,
    body: Vec<u8>,
    location: Option<String>,
}

fn reply(status: u16, content_type: &'static str, body: impl Into<Vec<u8>>) -> Reply {
    Reply {
        status,
        content_type,
        body: body.into(),
        location: None,
    }
}

fn text(status: u16, message: impl std::fmt::Display) -> Reply {
    reply(status, "text/plain; charset=utf-8", format!("{message}\n"))
}

fn refused(r: Refusal) -> Reply {
    match r {
        Refusal::Forbidden(m) => text(403, m),
        Refusal::NotFound(m) => text(404, m),
    }
}

/// Everything but RFC 3986's unreserved characters (letters, digits, `-._~`).
const COMPONENT: &AsciiSet = &NON_ALPHANUMERIC
    .remove(b'-')
    .remove(b'.')
    .remove(b'_')
    .remove(b'~');

/// Percent-encodes one path or query component.
pub fn encode(s: &str) -> String {
    utf8_percent_encode(s, COMPONENT).to_string()
}

/// HTML-escapes text and attribute values.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

/// Decodes a percent-encoded path or query component; `plus` turns `+` into a space.
fn decode(s: &str, plus: bool) -> Result<String, Reply> {
    let s = if plus {
        s.replace('+', " ")
    } else {
        s.to_string()
    };
    percent_decode_str(&s)
        .decode_utf8()
        .map(|c| c.into_owned())
        .map_err(|_| text(400, "the request path is not UTF-8 after percent-decoding"))
}

pub fn handle(site: &Site, renderer: &Renderer, mut request: Request) {
    let head = *request.method() == Method::Head;
    let r = route(site, renderer, &mut request);
    let mut response = Response::from_data(if head { Vec::new() } else { r.body })
        .with_status_code(r.status)
        .with_header(header("Content-Type", r.content_type))
        .with_header(header("X-Content-Type-Options", "nosniff"))
        .with_header(header("Cache-Control", "no-store"));
    if let Some(l) = &r.location {
        response = response.with_header(header("Location", l));
    }
    // A client that went away is not the server's problem.
    let _ = request.respond(response);
}

fn header(name: &str, value: &str) -> Header {
    Header::from_bytes(name.as_bytes(), value.as_bytes())
        .unwrap_or_else(|_| Header::from_bytes(&b"X-Invalid"[..], &b"1"[..]).expect("valid header"))
}

fn route(site: &Site, renderer: &Renderer, request: &mut Request) -> Reply {
    if !matches!(request.method(), Method::Get | Method::Head) {
        return text(
            405,
            format!(
                "{} is not allowed: this server answers GET and HEAD",
                request.method()
            ),
        );
    }
    let url = request.url().to_string();
    if url.len() > crate::MAX_URL_BYTES {
        return text(
            414,
            format!("request target longer than {} bytes", crate::MAX_URL_BYTES),
        );
    }
    // GET has no body here: refuse one rather than read it.
    if request.body_length().is_some_and(|n| n > 0) {
        return text(413, "GET requests must not carry a body");
    }
    if request
        .headers()
        .iter()
        .any(|h| h.field.equiv("Transfer-Encoding"))
    {
        return text(413, "GET requests must not carry a body");
    }
    if !url.starts_with('/') {
        return text(400, "the request target must be a path");
    }
    let (raw_path, query) = match url.split_once('?') {
        Some((p, q)) => (p, q),
        None => (url.as_str(), ""),
    };
    // Route on the raw path, decode only the part naming a file: an encoded `/` or `..` then
    // stays inside one component and is refused there.
    if raw_path == "/" {
        return match site.single_file() {
            Some(_) => Reply {
                location: Some(site.start_path()),
                ..text(302, "see the viewer")
            },
            None => reply(
                200,
                "text/html; charset=utf-8",
                crate::page::index(&site.root().display().to_string(), &site.assets()),
            ),
        };
    }
    if raw_path == "/api/assets" {
        let list = serde_json::json!({
            "assets": site.assets().iter().map(|a| serde_json::json!({
                "path": a,
                "url": format!("/files/{a}"),
                "viewer": crate::site::viewer_path(a),
                "thumbnail": format!("/thumb/{a}"),
            })).collect::<Vec<_>>(),
        });
        return reply(200, "application/json", list.to_string());
    }
    if let Some(rest) = raw_path.strip_prefix("/viewer/") {
        return match crate::page::file(rest) {
            Some((ty, body)) => reply(200, ty, body),
            None => text(404, format!("/viewer/{rest}: no such page file")),
        };
    }
    if let Some(rest) = raw_path.strip_prefix("/files/") {
        return match file_path(site, rest) {
            Ok(p) => match std::fs::read(&p) {
                Ok(bytes) => reply(200, content_type(rest), bytes),
                Err(e) => text(500, format!("{rest}: {e}")),
            },
            Err(r) => r,
        };
    }
    if let Some(rest) = raw_path.strip_prefix("/thumb/") {
        let path = match file_path(site, rest) {
            Ok(p) => p,
            Err(r) => return r,
        };
        let shown = decode(rest, false).unwrap_or_default();
        return match renderer.thumbnail(&path, &shown, site.cache_dir()) {
            Ok(png) => reply(200, "image/png", png),
            Err(m) => text(422, m),
        };
    }
    if raw_path == "/render" {
        return render(site, renderer, query);
    }
    text(404, format!("{raw_path}: no such route"))
}

/// The file a raw (still encoded) path under `/files/` or `/thumb/` names.
fn file_path(site: &Site, raw: &str) -> Result<std::path::PathBuf, Reply> {
    // Each component is decoded on its own, so `%2F` cannot create a separator.
    let mut parts = Vec::new();
    for p in raw.split('/') {
        let d = decode(p, false)?;
        if d.contains('/') {
            return Err(text(403, "encoded slashes are not allowed in paths"));
        }
        parts.push(d);
    }
    site.resolve(&parts.join("/")).map_err(refused)
}

fn content_type(name: &str) -> &'static str {
    if name.ends_with(".gltf") {
        "model/gltf+json"
    } else if name.ends_with(".glb") {
        "model/gltf-binary"
    } else if name.ends_with(".png") {
        "image/png"
    } else {
        "application/octet-stream"
    }
}

/// `/render?src=REL&azim=&elev=&dist=&width=&height=&exposure=&gamma=&temperature=&background=R,G,B&spp=&unclamped=1`.
fn render(site: &Site, renderer: &Renderer, query: &str) -> Reply {
    let mut src = None;
    let mut req = FrameRequest {
        camera: CameraRequest {
            width: 256,
            height: 256,
            ..Default::default()
        },
        ..Default::default()
    };
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        let v = match decode(v, true) {
            Ok(v) => v,
            Err(r) => return r,
        };
        let num = |name: &str| -> Result<f32, Reply> {
            v.trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| text(400, format!("{name}: {v:?} is not a finite number")))
        };
        let int = |name: &str| -> Result<u32, Reply> {
            v.trim()
                .parse::<u32>()
                .map_err(|_| text(400, format!("{name}: {v:?} is not a non-negative integer")))
        };
        let r = match k {
            "src" => {
                src = Some(v.clone());
                Ok(())
            }
            "azim" => num(k).map(|x| req.camera.azim = Some(x)),
            "elev" => num(k).map(|x| req.camera.elev = Some(x)),
            "dist" => num(k).map(|x| req.camera.dist = Some(x)),
            "fov" => num(k).map(|x| req.camera.fov_deg = Some(x)),
            "width" => int(k).map(|x| req.camera.width = x),
            "height" => int(k).map(|x| req.camera.height = x),
            "spp" => int(k).map(|x| req.spp = Some(x)),
            "exposure" => num(k).map(|x| req.exposure = Some(x)),
            "gamma" => num(k).map(|x| req.gamma = Some(x)),
            "temperature" | "color_temperature" => num(k).map(|x| req.color_temperature = Some(x)),
            "unclamped" => {
                req.camera.unclamped = v == "1" || v == "true";
                Ok(())
            }
            "background" => parse_rgb(&v).map(|b| req.background = Some(b)),
            "lookat" => parse_rgb(&v).map(|b| req.camera.lookat = Some(b)),
            _ => Err(text(400, format!("unknown parameter {k:?}"))),
        };
        if let Err(r) = r {
            return r;
        }
    }
    let (w, h) = (req.camera.width, req.camera.height);
    if w == 0
        || h == 0
        || w > crate::MAX_RENDER_SIDE
        || h > crate::MAX_RENDER_SIDE
        || w as u64 * h as u64 > crate::MAX_RENDER_PIXELS
    {
        return text(
            400,
            format!(
                "width x height {w} x {h}: each side in 1..={}, at most {} pixels",
                crate::MAX_RENDER_SIDE,
                crate::MAX_RENDER_PIXELS
            ),
        );
    }
    if req.spp.is_some_and(|s| s > 64) {
        return text(400, "spp: at most 64");
    }
    let Some(src) = src.or_else(|| site.single_file().map(str::to_string)) else {
        return text(400, "src: which asset (a path under the served directory)");
    };
    let rel = src.strip_prefix("/files/").unwrap_or(&src);
    let path = match file_path(site, &encode_path_components(rel)) {
        Ok(p) => p,
        Err(r) => return r,
    };
    match renderer.frame(&path, rel, &req) {
        Ok(png) => reply(200, "image/png", png),
        Err(m) => text(422, m),
    }
}

/// Re-encodes an already-decoded relative path component by component, so that
/// [`file_path`] sees the same form as a path from the URL.
fn encode_path_components(rel: &str) -> String {
    rel.split('/').map(encode).collect::<Vec<_>>().join("/")
}

fn parse_rgb(v: &str) -> Result<[f32; 3], Reply> {
    let parts: Vec<f32> = v
        .split([',', ' '])
        .filter(|p| !p.is_empty())
        .map(|p| p.parse::<f32>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| text(400, format!("{v:?}: expected three finite numbers")))?;
    <[f32; 3]>::try_from(parts).map_err(|_| text(400, format!("{v:?}: expected three numbers")))
}
