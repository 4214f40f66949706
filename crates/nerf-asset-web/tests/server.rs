//! `nerf_asset_web::Server` over real sockets: traversal and malformed requests get 4xx and
//! the server keeps serving; the render endpoint returns the engine's frame as PNG.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};

use nerf_asset::{CameraRequest, Control, Engine, FrameRequest};
use nerf_asset_web::{Config, Server};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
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
    raw(
        server,
        // HTTP/1.0: the response is not chunked, so the body is the bytes after the headers.
        format!("GET {target} HTTP/1.0\r\nHost: x\r\n\r\n").as_bytes(),
    )
}

fn start(path: &Path, cache: &Path) -> Server {
    let mut c = Config::new(path);
    c.port = 0;
    c.cache_dir = cache.to_path_buf();
    Server::start(&c).unwrap()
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
        assert_eq!(status, 403, "a symlink leaving PATH");
    }
    let long = format!("/files/{}", "a".repeat(nerf_asset_web::MAX_URL_BYTES + 10));
    assert_eq!(get(&server, &long).0, 414);
    let (post, _) = raw(
        &server,
        b"POST /files/sphere.gltf HTTP/1.0\r\nHost: x\r\nContent-Length: 3\r\n\r\nabc",
    );
    assert_eq!(post, 405);
    let (body, _) = raw(
        &server,
        b"GET /files/sphere.gltf HTTP/1.0\r\nHost: x\r\nContent-Length: 3\r\n\r\nabc",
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
