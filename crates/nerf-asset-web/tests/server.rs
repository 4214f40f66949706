//! `nerf_asset_web::Server` over real sockets: what is served and refused, the Host and
//! Origin checks, Range, the render endpoint (the engine's frame as PNG), and the server under
//! load (`load.rs`).

#[path = "server/load.rs"]
mod load;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};

use nerf_asset::{CameraRequest, Control, Engine, FrameRequest};
use nerf_asset_web::{Config, Server};

pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

/// A response as read off the socket.
#[derive(Debug)]
pub struct Reply {
    pub status: u16,
    pub head: String,
    pub body: Vec<u8>,
}

impl Reply {
    /// The value of header `name` (case-insensitive).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.head.lines().skip(1).find_map(|l| {
            let (n, v) = l.split_once(':')?;
            n.trim().eq_ignore_ascii_case(name).then(|| v.trim())
        })
    }
}

/// Sends raw bytes, returns the whole response.
pub fn exchange(addr: std::net::SocketAddr, request: &[u8]) -> Reply {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(120)))
        .unwrap();
    s.write_all(request).unwrap();
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let split = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .unwrap_or(buf.len());
    let head = String::from_utf8_lossy(&buf[..split]).into_owned();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = buf.get(split + 4..).unwrap_or_default().to_vec();
    Reply { status, head, body }
}

/// A GET with the Host the server answers, and extra header lines.
pub fn get_with(addr: std::net::SocketAddr, target: &str, headers: &str) -> Reply {
    exchange(
        addr,
        format!("GET {target} HTTP/1.1\r\nHost: {addr}\r\n{headers}\r\n").as_bytes(),
    )
}

/// Sends raw bytes, returns (status, body).
fn raw(server: &Server, request: &[u8]) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(120)))
        .unwrap();
    s.write_all(request).unwrap();
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf);
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = match buf.windows(4).position(|w| w == b"\r\n\r\n") {
        Some(i) => buf[i + 4..].to_vec(),
        None => Vec::new(),
    };
    (status, body)
}

fn get(server: &Server, target: &str) -> (u16, Vec<u8>) {
    let r = get_with(server.addr(), target, "");
    (r.status, r.body)
}

pub fn config(path: &Path, cache: &Path) -> Config {
    let mut c = Config::new(path);
    c.port = 0;
    c.cache_dir = Some(cache.to_path_buf());
    c
}

fn start(path: &Path, cache: &Path) -> Server {
    Server::start(&config(path, cache)).unwrap()
}

#[test]
fn traversal_and_malformed_requests_are_refused_and_serving_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("root");
    std::fs::create_dir(&root).unwrap();
    std::fs::copy(
        fixtures().join("valid/sphere.gltf"),
        root.join("sphere.gltf"),
    )
    .unwrap();
    std::fs::write(dir.path().join("secret.txt"), "secret").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(dir.path().join("secret.txt"), root.join("link.txt")).unwrap();
    let server = start(&root, &dir.path().join("cache"));
    let ok = |s: &Server| {
        let (status, body) = get(s, "/files/sphere.gltf");
        assert_eq!(status, 200);
        assert!(
            body == std::fs::read(root.join("sphere.gltf")).unwrap(),
            "/files/sphere.gltf is not the file"
        );
    };
    ok(&server);
    let attempts = [
        "/files/../secret.txt",
        "/files/%2e%2e/secret.txt",
        "/files/%2E%2E%2Fsecret.txt",
        "/files/..%2fsecret.txt",
        "/files//etc/passwd",
        "/files/./sphere.gltf",
        "/files/%00",
        "/files/..%5csecret.txt",
        "/thumb/../secret.txt",
        "/render?src=../secret.txt",
        "/render?src=%2e%2e/secret.txt",
        "/files/%ff%fe",
        "/files/nonexistent.gltf",
        "/nowhere",
        "/render?src=sphere.gltf&width=100000&height=100000",
        "/render?src=sphere.gltf&azim=nan",
        "/render?src=sphere.gltf&bogus=1",
        "/render?src=sphere.gltf&gamma=0",
    ];
    for a in attempts {
        let (status, body) = get(&server, a);
        assert!(
            (400..500).contains(&status),
            "{a}: status {status}, body {}",
            String::from_utf8_lossy(&body)
        );
        assert!(
            !String::from_utf8_lossy(&body).contains("secret\n") && body != b"secret",
            "{a} leaked the file"
        );
    }
    #[cfg(unix)]
    {
        let (status, _) = get(&server, "/files/link.txt");
        assert_eq!(status, 404, "a symlink leaving PATH");
    }
    let long = format!("/files/{}", "a".repeat(nerf_asset_web::MAX_URL_BYTES + 10));
    assert_eq!(get(&server, &long).0, 414);
    let addr = server.addr();
    let (post, _) = raw(
        &server,
        format!("POST /files/sphere.gltf HTTP/1.0\r\nHost: {addr}\r\nContent-Length: 3\r\n\r\nabc")
            .as_bytes(),
    );
    assert_eq!(post, 405);
    let (body, _) = raw(
        &server,
        format!("GET /files/sphere.gltf HTTP/1.0\r\nHost: {addr}\r\nContent-Length: 3\r\n\r\nabc")
            .as_bytes(),
    );
    assert_eq!(body, 413);
    let (garbage, _) = raw(&server, b"\x00\x01 nonsense\r\n\r\n");
    assert!((400..500).contains(&garbage) || garbage == 0, "{garbage}");
    ok(&server);
    server.stop();
}

#[test]
fn render_endpoint_is_the_engines_frame_and_the_index_lists_thumbnails() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures().join("valid");
    let cache = dir.path().join("cache");
    let server = start(&root, &cache);
    let (status, png) = get(
        &server,
        "/render?src=two-spheres.gltf&azim=30&elev=-100&dist=2.5&width=24&height=16",
    );
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&png));
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!((info.width, info.height), (24, 16));
    // The same request through the facade: identical bytes (elev clamped the same way).
    let file = nerf_asset::open(root.join("two-spheres.gltf")).unwrap();
    let req = FrameRequest {
        camera: CameraRequest {
            azim: Some(30.0),
            elev: Some(-100.0),
            dist: Some(2.5),
            width: 24,
            height: 16,
            ..Default::default()
        },
        ..Default::default()
    };
    let frame = req.resolve(file.asset()).unwrap();
    assert_eq!(frame.warnings.len(), 1, "{:?}", frame.warnings);
    let mut scene = Engine::cpu()
        .prepare(file.asset(), &Default::default())
        .unwrap();
    let image = scene
        .render(&frame.camera, &frame.options, &Control::NONE)
        .unwrap();
    let expected: Vec<u8> = image
        .rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    assert_eq!(&pixels[..info.buffer_size()], &expected[..]);

    let (status, index) = get(&server, "/");
    let index = String::from_utf8_lossy(&index);
    assert_eq!(status, 200);
    assert!(index.contains("/thumb/two-spheres.gltf"), "{index}");
    let (status, thumb) = get(&server, "/thumb/sphere.gltf");
    assert_eq!(status, 200);
    assert_eq!(&thumb[1..4], b"PNG");
    let cached: Vec<_> = std::fs::read_dir(&cache).unwrap().flatten().collect();
    assert_eq!(
        cached.len(),
        1,
        "one cached thumbnail, outside the served tree"
    );
    assert!(
        get(&server, "/thumb/sphere.gltf").1 == thumb,
        "the cached thumbnail differs"
    );
    let (status, page) = get(&server, "/viewer/index.html");
    assert_eq!(status, 200);
    assert!(String::from_utf8_lossy(&page).contains("nerf-asset-viewer"));
    assert_eq!(get(&server, "/viewer/gen/layout.js").0, 200);
    server.stop();
}

#[test]
fn a_hostile_asset_is_a_422_naming_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(&fixtures().join("invalid"), dir.path());
    let (status, body) = get(&server, "/render?src=gzip_bomb.gltf&width=8&height=8");
    let body = String::from_utf8_lossy(&body);
    assert_eq!(status, 422, "{body}");
    assert!(
        body.contains("gzip_bomb.gltf") && body.contains("ADOBE_nerf_asset"),
        "{body}"
    );
    assert!(
        !body.contains(&*fixtures().to_string_lossy()),
        "the server's own path leaked: {body}"
    );
    server.stop();
}

#[test]
fn a_single_file_redirects_to_the_viewer_and_serves_only_itself() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(&fixtures().join("valid/sphere.gltf"), dir.path());
    let (status, _) = get(&server, "/");
    assert_eq!(status, 302);
    assert!(server.start_page().contains("/viewer/index.html?src="));
    assert_eq!(get(&server, "/files/sphere.gltf").0, 200);
    assert_eq!(get(&server, "/files/two-spheres.gltf").0, 404);
    server.stop();
}

/// A tree with assets, the resources they reference, and files nobody should get.
fn asset_tree(root: &Path) {
    let w = |rel: &str, bytes: &[u8]| {
        let p = root.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    };
    w(
        "scene/a.gltf",
        br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"data/blob.bin","byteLength":4},
            {"uri":"data:application/octet-stream;base64,AAAA","byteLength":3},
            {"uri":"../../outside.bin","byteLength":1},{"uri":"../.git/config","byteLength":1}],
            "images":[{"uri":"../shared/tex%20a.png"}]}"#,
    );
    w("scene/data/blob.bin", b"blob");
    w("scene/data/unreferenced.bin", b"nope");
    w("shared/tex a.png", b"\x89PNG fake");
    w(".git/config", b"[core] secret");
    w(".env", b"TOKEN=secret");
    w("id_rsa", b"PRIVATE KEY secret");
    w("notes.txt", b"secret notes");
    w(".hidden/b.gltf", br#"{"asset":{"version":"2.0"}}"#);
    std::fs::copy(
        fixtures().join("valid/sphere.gltf"),
        root.join("sphere.gltf"),
    )
    .unwrap();
}

#[test]
fn only_assets_and_the_resources_they_reference_are_served() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("root");
    asset_tree(&root);
    std::fs::write(dir.path().join("outside.bin"), b"outside secret").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(root.join(".hidden/b.gltf"), root.join("link.gltf")).unwrap();
    let server = start(&root, &dir.path().join("cache"));
    let addr = server.addr();
    for (target, expected) in [
        (
            "/files/sphere.gltf",
            std::fs::read(root.join("sphere.gltf")).unwrap(),
        ),
        ("/files/scene/data/blob.bin", b"blob".to_vec()),
        ("/files/shared/tex%20a.png", b"\x89PNG fake".to_vec()),
    ] {
        let r = get_with(addr, target, "");
        assert_eq!(
            r.status,
            200,
            "{target}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert_eq!(r.body, expected, "{target}");
        assert_eq!(
            r.header("Content-Length"),
            Some(expected.len().to_string().as_str())
        );
    }
    for target in [
        "/files/.git/config",
        "/files/.env",
        "/files/id_rsa",
        "/files/notes.txt",
        "/files/scene/data/unreferenced.bin",
        "/files/.hidden/b.gltf",
        "/files/link.gltf",
        "/files/scene/.git/config",
        "/files/scene/%2e%2e/.git/config",
        "/files/outside.bin",
        "/files/../outside.bin",
        "/thumb/notes.txt",
        "/thumb/scene/data/blob.bin",
        "/render?src=scene/data/blob.bin&width=8&height=8",
        "/render?src=.hidden/b.gltf&width=8&height=8",
    ] {
        let r = get_with(addr, target, "");
        assert_eq!(
            r.status,
            404,
            "{target}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert!(
            !String::from_utf8_lossy(&r.body).contains("secret"),
            "{target}"
        );
    }
    let (status, list) = get(&server, "/api/assets");
    assert_eq!(status, 200);
    let list = String::from_utf8_lossy(&list);
    assert!(
        list.contains("scene/a.gltf") && !list.contains(".hidden"),
        "{list}"
    );
    server.stop();

    // Single-file mode: that file and its resources only.
    let server = start(&root.join("scene/a.gltf"), &dir.path().join("cache"));
    let addr = server.addr();
    assert_eq!(get_with(addr, "/files/a.gltf", "").status, 200);
    assert_eq!(get_with(addr, "/files/data/blob.bin", "").body, b"blob");
    for target in [
        "/files/data/unreferenced.bin",
        "/files/sphere.gltf",
        "/files/../sphere.gltf",
    ] {
        assert_eq!(get_with(addr, target, "").status, 404, "{target}");
    }
    server.stop();
}

#[test]
fn a_foreign_host_or_origin_is_refused_and_cors_names_one_origin() {
    let dir = tempfile::tempdir().unwrap();
    let root = fixtures().join("valid");
    let mut c = config(&root, dir.path());
    c.allow_hosts = vec!["assets.lan".into()];
    c.cors = Some("http://app.example:5173".into());
    let server = Server::start(&c).unwrap();
    let addr = server.addr();
    let port = addr.port();
    let req = |host: &str, extra: &str| {
        exchange(
            addr,
            format!("GET /api/assets HTTP/1.1\r\nHost: {host}\r\n{extra}\r\n").as_bytes(),
        )
    };
    for host in [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("[::1]:{port}"),
        format!("assets.lan:{port}"),
    ] {
        assert_eq!(req(&host, "").status, 200, "{host}");
    }
    for host in [
        "evil.example".to_string(),
        format!("evil.example:{port}"),
        format!("localhost:{}", port.wrapping_add(1)),
    ] {
        let r = req(&host, "");
        assert_eq!(r.status, 403, "{host}");
        let body = String::from_utf8_lossy(&r.body);
        assert_eq!(body.trim_end().lines().count(), 1, "one line: {body}");
        assert!(
            body.contains("--allow-host") && !body.contains("sphere"),
            "{body}"
        );
    }
    let none = exchange(addr, b"GET /api/assets HTTP/1.0\r\n\r\n");
    assert_eq!(none.status, 403, "no Host header");

    let host = format!("localhost:{port}");
    let foreign = req(&host, "Origin: http://evil.example\r\n");
    assert_eq!(foreign.status, 403);
    assert!(String::from_utf8_lossy(&foreign.body).contains("--cors"));
    let same = req(&host, &format!("Origin: http://{host}\r\n"));
    assert_eq!(same.status, 200);
    assert_eq!(same.header("Access-Control-Allow-Origin"), None);
    let allowed = req(&host, "Origin: http://app.example:5173\r\n");
    assert_eq!(allowed.status, 200);
    assert_eq!(
        allowed.header("Access-Control-Allow-Origin"),
        Some("http://app.example:5173")
    );
    let preflight = exchange(
        addr,
        format!("OPTIONS /files/sphere.gltf HTTP/1.1\r\nHost: {host}\r\nOrigin: http://app.example:5173\r\nAccess-Control-Request-Method: GET\r\n\r\n").as_bytes(),
    );
    assert_eq!(preflight.status, 204);
    assert!(preflight.header("Access-Control-Allow-Methods").is_some());
    server.stop();
}

#[test]
fn large_files_stream_with_content_length_and_answer_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("root");
    std::fs::create_dir(&root).unwrap();
    // 12 MiB of a pattern with no period that divides a range's offset.
    let big: Vec<u8> = (0..12u32 << 20).map(|i| (i % 251) as u8).collect();
    std::fs::write(root.join("big.glb"), &big).unwrap();
    let server = start(&root, &dir.path().join("cache"));
    let addr = server.addr();
    let whole = get_with(addr, "/files/big.glb", "");
    assert_eq!(whole.status, 200);
    assert_eq!(whole.header("Content-Length"), Some("12582912"));
    assert_eq!(whole.header("Accept-Ranges"), Some("bytes"));
    assert!(whole.body == big, "the whole file");
    let part = get_with(addr, "/files/big.glb", "Range: bytes=5000000-5000999\r\n");
    assert_eq!(part.status, 206);
    assert_eq!(
        part.header("Content-Range"),
        Some("bytes 5000000-5000999/12582912")
    );
    assert_eq!(part.header("Content-Length"), Some("1000"));
    assert!(part.body == big[5_000_000..5_001_000]);
    let tail = get_with(addr, "/files/big.glb", "Range: bytes=-10\r\n");
    assert_eq!(tail.status, 206);
    assert!(tail.body == big[big.len() - 10..]);
    let beyond = get_with(addr, "/files/big.glb", "Range: bytes=99999999-\r\n");
    assert_eq!(beyond.status, 416);
    assert_eq!(beyond.header("Content-Range"), Some("bytes */12582912"));
    let head = exchange(
        addr,
        format!("HEAD /files/big.glb HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes(),
    );
    assert_eq!(head.status, 200);
    assert_eq!(head.header("Content-Length"), Some("12582912"));
    assert!(head.body.is_empty());
    server.stop();
}

#[test]
fn bad_render_parameters_are_400_not_422() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(&fixtures().join("valid"), dir.path());
    for q in [
        "width=100000&height=100000",
        "azim=nan",
        "bogus=1",
        "gamma=0",
        "spp=1000",
        "background=1,2",
        "width=-3",
    ] {
        let (status, body) = get(&server, &format!("/render?src=sphere.gltf&{q}"));
        assert_eq!(status, 400, "{q}: {}", String::from_utf8_lossy(&body));
    }
    server.stop();
}

#[test]
fn thumbnails_are_cached_per_user_and_a_planted_symlink_is_not_followed() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache/nerf-asset/thumbs");
    let server = start(&fixtures().join("valid"), &cache);
    let (status, thumb) = get(&server, "/thumb/sphere.gltf");
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&thumb));
    let files: Vec<_> = std::fs::read_dir(&cache).unwrap().flatten().collect();
    assert_eq!(files.len(), 1, "one thumbnail, no temporary left behind");
    let cached = files[0].path();
    assert!(std::fs::read(&cached).unwrap() == thumb);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&cache).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700, "{mode:o}");
        // Another user plants a symlink where the next thumbnail goes.
        std::fs::remove_file(&cached).unwrap();
        let victim = dir.path().join("victim.txt");
        std::fs::write(&victim, "keep me").unwrap();
        std::os::unix::fs::symlink(&victim, &cached).unwrap();
        let (status, again) = get(&server, "/thumb/sphere.gltf");
        assert_eq!(status, 200);
        assert!(again == thumb, "rendered again, not read through the link");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
        assert!(std::fs::symlink_metadata(&cached).unwrap().is_file());
    }
    server.stop();
}
