//! Request handling: method, size, Host and Origin checks, then one function per route.

use std::net::TcpStream;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use nerf_asset::{CameraRequest, FrameRequest};
use percent_encoding::{percent_decode_str, utf8_percent_encode, AsciiSet, NON_ALPHANUMERIC};

use crate::http::{Body, Request, Response};
use crate::queue::{Job, RenderError, Work};
use crate::site::Refusal;
use crate::Context;

fn text(status: u16, message: impl std::fmt::Display) -> Response {
    Response::text(status, message)
}

fn refused(r: Refusal) -> Response {
    text(404, r.0)
}

/// Seconds a client is told to wait before retrying a refused render.
const RETRY_AFTER_S: u32 = 2;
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
fn decode(s: &str, plus: bool) -> Result<String, Response> {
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

/// The response to `request` read from `stream`; `None` when the client went away while
/// its render was waiting (nothing is written then).
pub fn handle(ctx: &Context, stream: &TcpStream, request: &Request) -> Option<Response> {
    let host = request.header("Host");
    if let Err(m) = ctx.guard.check_host(host) {
        return Some(text(403, m));
    }
    if let Err(m) = ctx.guard.check_origin(request.header("Origin"), host) {
        return Some(text(403, m));
    }
    if request.method == "OPTIONS" && request.header("Origin").is_some() {
        // A CORS preflight from the allowed origin (check_origin passed).
        return Some(
            Response::bytes(204, "text/plain", Vec::new())
                .with("Access-Control-Allow-Methods", "GET, HEAD")
                .with("Access-Control-Allow-Headers", "Range")
                .with("Access-Control-Max-Age", "600"),
        );
    }
    if !matches!(request.method.as_str(), "GET" | "HEAD") {
        return Some(text(
            405,
            format!(
                "{} is not allowed: this server answers GET and HEAD",
                request.method
            ),
        ));
    }
    let url = request.target.as_str();
    if url.len() > crate::MAX_URL_BYTES {
        return Some(text(
            414,
            format!("request target longer than {} bytes", crate::MAX_URL_BYTES),
        ));
    }
    // GET has no body here: refuse one rather than read it.
    if request.has_body() {
        return Some(text(413, "GET requests must not carry a body"));
    }
    if !url.starts_with('/') {
        return Some(text(400, "the request target must be a path"));
    }
    let (raw_path, query) = url.split_once('?').unwrap_or((url, ""));
    // Route on the raw path, decode only the part naming a file: an encoded `/` or `..` then
    // stays inside one component and is refused there.
    if raw_path == "/" {
        let site = &ctx.site;
        return Some(match site.single_file() {
            Some(_) => text(302, "see the viewer").with("Location", site.start_path()),
            None => Response::bytes(
                200,
                "text/html; charset=utf-8",
                crate::page::index(&site.root().display().to_string(), &site.assets()),
            ),
        });
    }
    if raw_path == "/api/assets" {
        let list = serde_json::json!({
            "assets": ctx.site.assets().iter().map(|a| serde_json::json!({
                "path": a,
                "url": format!("/files/{a}"),
                "viewer": crate::site::viewer_path(a),
                "thumbnail": format!("/thumb/{a}"),
            })).collect::<Vec<_>>(),
        });
        return Some(Response::bytes(200, "application/json", list.to_string()));
    }
    if let Some(rest) = raw_path.strip_prefix("/viewer/") {
        return Some(match crate::page::file(rest) {
            Some((ty, body)) => Response::bytes(200, ty, body),
            None => text(404, format!("/viewer/{rest}: no such page file")),
        });
    }
    if let Some(rest) = raw_path.strip_prefix("/files/") {
        return Some(files(ctx, rest, request.header("Range")));
    }
    if let Some(rest) = raw_path.strip_prefix("/thumb/") {
        return thumbnail(ctx, stream, rest);
    }
    if raw_path == "/render" {
        return render(ctx, stream, query);
    }
    Some(text(404, format!("{raw_path}: no such route")))
}

/// `/files/REL`: the file streamed from disk, whole or the one `Range` asked for.
fn files(ctx: &Context, raw: &str, range: Option<&str>) -> Response {
    let (path, rel) = match decode_path(raw)
        .and_then(|rel| ctx.site.resolve(&rel).map(|p| (p, rel)).map_err(refused))
    {
        Ok(x) => x,
        Err(r) => return r,
    };
    let opened = std::fs::File::open(&path).and_then(|f| f.metadata().map(|m| (f, m.len())));
    let (file, len) = match opened {
        Ok(x) => x,
        Err(e) => return text(500, format!("{rel}: {e}")),
    };
    let ty = content_type(&rel);
    match crate::http::parse_range(range, len) {
        Ok(None) => Response::new(
            200,
            ty,
            Body::File {
                file,
                start: 0,
                len,
            },
        )
        .with("Accept-Ranges", "bytes"),
        Ok(Some((start, n))) => Response::new(
            206,
            ty,
            Body::File {
                file,
                start,
                len: n,
            },
        )
        .with("Accept-Ranges", "bytes")
        .with(
            "Content-Range",
            format!("bytes {start}-{}/{len}", start + n - 1),
        ),
        Err(()) => text(
            416,
            format!("{rel}: range {range:?} outside its {len} bytes"),
        )
        .with("Content-Range", format!("bytes */{len}")),
    }
}

/// `/thumb/REL`: from the cache, else rendered through the queue (and stored).
fn thumbnail(ctx: &Context, stream: &TcpStream, raw: &str) -> Option<Response> {
    let (path, rel) = match decode_path(raw).and_then(|rel| {
        ctx.site
            .resolve_asset(&rel)
            .map(|p| (p, rel))
            .map_err(refused)
    }) {
        Ok(x) => x,
        Err(r) => return Some(r),
    };
    let cache = ctx
        .site
        .cache_dir()
        .and_then(|d| crate::cache::key_path(d, &path));
    if let Some(png) = cache.as_deref().and_then(crate::cache::read) {
        return Some(Response::bytes(200, "image/png", png));
    }
    queued(
        ctx,
        stream,
        Work::Thumbnail {
            path,
            shown: rel,
            cache,
        },
    )
}

/// Queues `work` and waits for it while watching the client: a full queue is a 503 at
/// once, a client that leaves cancels the render, the deadline cancels it and answers 503.
fn queued(ctx: &Context, stream: &TcpStream, work: Work) -> Option<Response> {
    let busy = |m: String| text(503, m).with("Retry-After", RETRY_AFTER_S.to_string());
    let deadline = Instant::now() + ctx.render_deadline;
    let (job, rx) = Job::new(work, deadline);
    let token = job.token.clone();
    if ctx.queue.try_push(job).is_err() {
        ctx.stats.refused.fetch_add(1, Ordering::Relaxed);
        return Some(busy(format!(
            "the render queue is full ({} waiting); retry later",
            ctx.queue_capacity
        )));
    }
    loop {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(Ok(png)) => return Some(Response::bytes(200, "image/png", png)),
            Ok(Err(RenderError::BadRequest(m))) => return Some(text(400, m)),
            Ok(Err(RenderError::BadAsset(m))) => return Some(text(422, m)),
            Ok(Err(RenderError::Internal(m))) => return Some(text(500, m)),
            Ok(Err(RenderError::Stopped)) => return Some(busy("the render was stopped".into())),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Some(busy("the server is stopping".into()))
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if crate::http::peer_gone(stream) {
                    token.cancel();
                    return None;
                }
                if Instant::now() >= deadline {
                    token.cancel();
                    return Some(busy(format!(
                        "the render did not finish within {} s",
                        ctx.render_deadline.as_secs_f32()
                    )));
                }
            }
        }
    }
}

/// A raw (still encoded) path under `/files/` or `/thumb/`, decoded component by
/// component, so `%2F` cannot create a separator.
fn decode_path(raw: &str) -> Result<String, Response> {
    let mut parts = Vec::new();
    for p in raw.split('/') {
        let d = decode(p, false)?;
        if d.contains('/') {
            return Err(text(404, "encoded slashes are not allowed in paths"));
        }
        parts.push(d);
    }
    Ok(parts.join("/"))
}

fn content_type(name: &str) -> &'static str {
    let lower = name.to_ascii_lowercase();
    if lower.ends_with(".gltf") {
        "model/gltf+json"
    } else if lower.ends_with(".glb") {
        "model/gltf-binary"
    } else if lower.ends_with(".png") {
        "image/png"
    } else if lower.ends_with(".jpg") || lower.ends_with(".jpeg") {
        "image/jpeg"
    } else {
        "application/octet-stream"
    }
}

/// `/render?src=REL&azim=&elev=&dist=&width=&height=&exposure=&gamma=&temperature=&background=R,G,B&spp=&unclamped=1`.
/// Every parameter error is a 400 naming the parameter.
fn render(ctx: &Context, stream: &TcpStream, query: &str) -> Option<Response> {
    match render_work(ctx, query) {
        Ok(work) => queued(ctx, stream, work),
        Err(r) => Some(r),
    }
}

fn render_work(ctx: &Context, query: &str) -> Result<Work, Response> {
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
        let v = decode(v, true)?;
        let num = |name: &str| -> Result<f32, Response> {
            v.trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| text(400, format!("{name}: {v:?} is not a finite number")))
        };
        let int = |name: &str| -> Result<u32, Response> {
            v.trim()
                .parse::<u32>()
                .map_err(|_| text(400, format!("{name}: {v:?} is not a non-negative integer")))
        };
        match k {
            "src" => src = Some(v.clone()),
            "azim" => req.camera.azim = Some(num(k)?),
            "elev" => req.camera.elev = Some(num(k)?),
            "dist" => req.camera.dist = Some(num(k)?),
            "fov" => req.camera.fov_deg = Some(num(k)?),
            "width" => req.camera.width = int(k)?,
            "height" => req.camera.height = int(k)?,
            "spp" => req.spp = Some(int(k)?),
            "exposure" => req.exposure = Some(num(k)?),
            "gamma" => req.gamma = Some(num(k)?),
            "temperature" | "color_temperature" => req.color_temperature = Some(num(k)?),
            "unclamped" => req.camera.unclamped = v == "1" || v == "true",
            "background" => req.background = Some(parse_rgb(&v)?),
            "lookat" => req.camera.lookat = Some(parse_rgb(&v)?),
            _ => return Err(text(400, format!("unknown parameter {k:?}"))),
        }
    }
    let (w, h) = (req.camera.width, req.camera.height);
    if w == 0
        || h == 0
        || w > crate::MAX_RENDER_SIDE
        || h > crate::MAX_RENDER_SIDE
        || w as u64 * h as u64 > crate::MAX_RENDER_PIXELS
    {
        return Err(text(
            400,
            format!(
                "width x height {w} x {h}: each side in 1..={}, at most {} pixels",
                crate::MAX_RENDER_SIDE,
                crate::MAX_RENDER_PIXELS
            ),
        ));
    }
    if req.spp.is_some_and(|s| s > 64) {
        return Err(text(400, "spp: at most 64"));
    }
    let Some(src) = src.or_else(|| ctx.site.single_file().map(str::to_string)) else {
        return Err(text(
            400,
            "src: which asset (a path under the served directory)",
        ));
    };
    let rel = src.strip_prefix("/files/").unwrap_or(&src).to_string();
    let path = ctx.site.resolve_asset(&rel).map_err(refused)?;
    Ok(Work::Frame {
        path,
        shown: rel,
        request: Box::new(req),
    })
}

fn parse_rgb(v: &str) -> Result<[f32; 3], Response> {
    let parts: Vec<f32> = v
        .split([',', ' '])
        .filter(|p| !p.is_empty())
        .map(|p| p.parse::<f32>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| text(400, format!("{v:?}: expected three finite numbers")))?;
    <[f32; 3]>::try_from(parts).map_err(|_| text(400, format!("{v:?}: expected three numbers")))
}
