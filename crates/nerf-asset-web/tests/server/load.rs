//! The server under load, on loopback: slow renders and clients that leave mid-render never
//! hold up files, the index or the API; a full render queue answers 503 with Retry-After; a
//! client that disconnects cancels its render. Bounded: a 2 s render deadline, every client
//! with a read timeout, a fixed number of requests.

use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use nerf_asset_web::Server;

use super::{config, fixtures, get_with};

/// A render that takes far longer than the test's deadline on any machine.
const SLOW: &str = "/render?src=sphere.gltf&width=1000&height=1000&spp=16";

/// The two tests here render on every core: one at a time, so neither measures the other.
static HEAVY: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Resident memory of this process (Linux), bytes.
fn rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb = s
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .split_whitespace()
        .next()?
        .parse::<u64>()
        .ok()?;
    Some(kb * 1024)
}

/// Sends `target` and closes the socket after `after`, without reading an answer.
fn leave_after(addr: SocketAddr, target: &str, after: Duration) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.write_all(format!("GET {target} HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
        .unwrap();
    std::thread::sleep(after);
}

/// 200 concurrent file, index and API requests, each checked and timed: (worst, median).
fn mixed_round(addr: SocketAddr, big_len: usize) -> (Duration, Duration) {
    let targets = [
        "/files/sphere.gltf",
        "/api/assets",
        "/",
        "/viewer/index.html",
        "/files/big.glb",
    ];
    let gate = Arc::new(Barrier::new(200));
    let mixed: Vec<_> = (0..200)
        .map(|i| {
            let gate = gate.clone();
            let target = targets[i % targets.len()];
            let range = i % 10 == 4;
            std::thread::spawn(move || {
                gate.wait();
                let t = Instant::now();
                let r = get_with(
                    addr,
                    target,
                    if range {
                        "Range: bytes=1000-1999\r\n"
                    } else {
                        ""
                    },
                );
                (target, range, r.status, r.body.len(), t.elapsed())
            })
        })
        .collect();
    let mut all = Vec::new();
    for m in mixed {
        let (target, range, status, len, took) = m.join().unwrap();
        assert_eq!(status, if range { 206 } else { 200 }, "{target}");
        if target == "/files/big.glb" {
            assert_eq!(len, if range { 1000 } else { big_len }, "{target}");
        }
        all.push(took);
    }
    all.sort();
    (all[all.len() - 1], all[all.len() / 2])
}

#[test]
fn renders_never_block_files_index_or_api_and_a_full_queue_is_503() {
    let _one = HEAVY.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("root");
    std::fs::create_dir(&root).unwrap();
    std::fs::copy(
        fixtures().join("valid/sphere.gltf"),
        root.join("sphere.gltf"),
    )
    .unwrap();
    let big: Vec<u8> = (0..1u32 << 20).map(|i| (i % 253) as u8).collect();
    std::fs::write(root.join("big.glb"), &big).unwrap();
    let mut c = config(&root, &dir.path().join("cache"));
    c.render_queue = 4;
    c.render_deadline = Duration::from_secs(2);
    c.max_connections = 400;
    let server = Server::start(&c).unwrap();
    let addr = server.addr();
    // Warm the scene cache so the slow renders start rendering at once.
    assert_eq!(
        get_with(addr, "/render?src=sphere.gltf&width=4&height=4", "").status,
        200
    );
    // The same 200 requests without renders: what this machine takes anyway.
    let (base_worst, base_median) = mixed_round(addr, big.len());
    let before = rss();
    let started = Instant::now();

    // 8 slow renders and 10 clients that leave mid-render.
    let slow: Vec<_> = (0..8)
        .map(|_| std::thread::spawn(move || get_with(addr, SLOW, "")))
        .collect();
    let leavers: Vec<_> = (0..10)
        .map(|i| {
            std::thread::spawn(move || leave_after(addr, SLOW, Duration::from_millis(100 + 30 * i)))
        })
        .collect();
    std::thread::sleep(Duration::from_millis(150));

    let (worst, median) = mixed_round(addr, big.len());
    eprintln!(
        "file/API latency with renders in flight: median {median:?}, worst {worst:?} \
         (without renders: median {base_median:?}, worst {base_worst:?})"
    );
    // The bound is a second; on a shared machine whatever the same requests take
    // without renders comes on top. A request held behind a render would wait for the
    // render's 2 s deadline at least.
    assert!(
        worst < Duration::from_secs(1) + base_worst,
        "a file or API request took {worst:?} with renders in flight ({base_worst:?} without)"
    );
    for l in leavers {
        l.join().unwrap();
    }
    let mut busy = 0;
    for s in slow {
        let r = s.join().unwrap();
        assert!(
            r.status == 200 || r.status == 503,
            "slow render: {} {}",
            r.status,
            String::from_utf8_lossy(&r.body)
        );
        if r.status == 503 {
            busy += 1;
            assert_eq!(r.header("Retry-After"), Some("2"));
        }
    }
    assert!(
        busy >= 4,
        "a queue of 4 took 8 slow renders: {busy} refused"
    );
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "the load took {:?}",
        started.elapsed()
    );
    if let (Some(a), Some(b)) = (before, rss()) {
        assert!(
            b < a + (256 << 20),
            "resident memory grew from {a} to {b} bytes"
        );
    }
    // Still serving: a file at once, and a small render once the worker has stopped the
    // abandoned ones (a client that honours Retry-After).
    assert_eq!(get_with(addr, "/files/sphere.gltf", "").status, 200);
    let mut small = get_with(addr, "/render?src=sphere.gltf&width=8&height=8", "");
    let retry_until = Instant::now() + Duration::from_secs(30);
    while small.status == 503 && Instant::now() < retry_until {
        std::thread::sleep(Duration::from_millis(500));
        small = get_with(addr, "/render?src=sphere.gltf&width=8&height=8", "");
    }
    assert_eq!(
        small.status,
        200,
        "{}",
        String::from_utf8_lossy(&small.body)
    );
    server.stop();
}

#[test]
fn a_client_that_leaves_cancels_its_render() {
    let _one = HEAVY.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(&fixtures().join("valid"), dir.path());
    // A deadline far away: only the disconnect can free the worker in time.
    c.render_deadline = Duration::from_secs(300);
    let server = Server::start(&c).unwrap();
    let addr = server.addr();
    assert_eq!(
        get_with(addr, "/render?src=sphere.gltf&width=4&height=4", "").status,
        200
    );
    leave_after(addr, SLOW, Duration::from_millis(300));
    // The CPU backend polls the token once per tile, so the stop lands when the tiles in
    // progress end.
    let r = get_with(addr, "/render?src=sphere.gltf&width=8&height=8", "");
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let stats = server.render_stats();
    assert_eq!(
        (stats.rendered, stats.cancelled),
        (2, 1),
        "the abandoned render was not cancelled: {stats:?}"
    );
    server.stop();
}
