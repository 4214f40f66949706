//! `nerf-asset-web`: nerf-asset in a browser. [`Server`] is what `nerf-asset serve PATH`
//! runs: an HTTP server for the viewer page of `web/` (embedded in the binary), the asset
//! (a file) or an index of assets (a directory, with thumbnails rendered on the CPU backend
//! and cached in the per-user cache directory), and `/render`, PNG frames rendered by the
//! engine for browsers without WebGPU.
//!
//! What it is not: a renderer (the page renders with WebGPU from the project's own WGSL; the
//! server renders through the facade) or a general file server. It binds 127.0.0.1 unless
//! told otherwise and answers GET and HEAD only, to requests whose Host names it (the bound
//! address, `localhost`, `127.0.0.1`, `[::1]`, or `--allow-host` names) and, cross-origin,
//! only from the `--cors` origin. It serves only `.gltf`/`.glb` files under PATH and the
//! resources their JSON references by relative URI inside PATH, never a path with a
//! dot-prefixed component; everything else is a 404. Renders wait in a bounded queue for one
//! render worker, with a deadline and cancellation when the client leaves, so files, the
//! index and the API keep answering while frames render. Request heads, images and the
//! number of connections are bounded.
//!
//! Routes: `/` (the viewer for a file, the index for a directory), `/viewer/...` (the page),
//! `/files/REL` (an asset or a resource it references; `Range` supported), `/thumb/REL` (a
//! thumbnail PNG), `/render?src=REL&...` (a frame as PNG; parameters as the CLI's `render`
//! flags), `/api/assets` (the list, JSON).

mod cache;
mod guard;
mod http;
mod page;
mod queue;
mod refs;
mod render;
mod routes;
mod site;

use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use nerf_asset::CancelToken;

pub use guard::exposure_warning;
pub use site::{Site, SiteError};

/// Most connections handled at once (one thread each); more are answered 503 and closed.
pub const DEFAULT_MAX_CONNECTIONS: usize = 128;

/// Renders waiting for the render worker; more are answered 503 with `Retry-After`.
pub const DEFAULT_RENDER_QUEUE: usize = 8;

/// How long one render may take from being queued to its answer.
pub const DEFAULT_RENDER_DEADLINE: Duration = Duration::from_secs(60);

/// Longest request target accepted (bytes); longer ones get 414.
pub const MAX_URL_BYTES: usize = 4096;

/// Largest image `/render` draws, per side, and in pixels.
pub const MAX_RENDER_SIDE: u32 = 2048;
pub const MAX_RENDER_PIXELS: u64 = 1 << 20;

/// Side of the index thumbnails.
pub const THUMB_SIDE: u32 = 160;

/// How long a connection may take to send its request head.
const HEAD_TIMEOUT: Duration = Duration::from_secs(10);

/// How to serve.
#[derive(Debug, Clone)]
pub struct Config {
    /// A .gltf/.glb file or a directory of them.
    pub path: PathBuf,
    /// Address to bind (default 127.0.0.1).
    pub host: String,
    /// Port (0 = any free port).
    pub port: u16,
    /// Connections handled at once.
    pub max_connections: usize,
    /// Where thumbnails are cached (default: the per-user cache dir's `nerf-asset/thumbs`;
    /// `None`: not cached).
    pub cache_dir: Option<PathBuf>,
    /// Host names accepted besides the bound address and the loopback names (`name` with
    /// the bound port, or `name:port`).
    pub allow_hosts: Vec<String>,
    /// The one origin allowed cross-origin (`Access-Control-Allow-Origin`).
    pub cors: Option<String>,
    /// Renders waiting at most.
    pub render_queue: usize,
    /// Per-render deadline, queueing included.
    pub render_deadline: Duration,
}

impl Config {
    pub fn new(path: impl Into<PathBuf>) -> Config {
        Config {
            path: path.into(),
            host: "127.0.0.1".into(),
            port: 8080,
            max_connections: DEFAULT_MAX_CONNECTIONS,
            cache_dir: cache::default_dir(),
            allow_hosts: Vec::new(),
            cors: None,
            render_queue: DEFAULT_RENDER_QUEUE,
            render_deadline: DEFAULT_RENDER_DEADLINE,
        }
    }
}

/// Errors starting the server.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Site(#[from] SiteError),
    #[error("cannot listen on {addr}: {message}")]
    Bind { addr: String, message: String },
}

/// What every connection thread shares.
struct Context {
    site: Site,
    guard: guard::Guard,
    queue: queue::Queue,
    queue_capacity: usize,
    render_deadline: Duration,
    /// The token of the render in progress (cancelled when the server stops).
    current: Mutex<Option<CancelToken>>,
    stopping: AtomicBool,
    connections: AtomicUsize,
    stats: Counters,
}

#[derive(Debug, Default)]
struct Counters {
    rendered: AtomicUsize,
    cancelled: AtomicUsize,
    refused: AtomicUsize,
}

/// What the render worker has done so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RenderStats {
    /// Renders that ran to an answer (an image or an error about the request or asset).
    pub rendered: usize,
    /// Renders stopped or skipped because the client left or the deadline passed.
    pub cancelled: usize,
    /// Renders refused because the queue was full (503).
    pub refused: usize,
}

/// A running server; [`Server::stop`] (or drop) ends it.
pub struct Server {
    addr: SocketAddr,
    ctx: Arc<Context>,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Server({})", self.url())
    }
}

impl Server {
    /// Binds and starts the accept loop and the render worker.
    pub fn start(config: &Config) -> Result<Server, Error> {
        let site = Site::new(&config.path, config.cache_dir.as_deref())?;
        let addr = format!("{}:{}", config.host, config.port);
        let bind_err = |message: String| Error::Bind {
            addr: addr.clone(),
            message,
        };
        let host = config.host.trim_matches(['[', ']']);
        let listener =
            TcpListener::bind((host, config.port)).map_err(|e| bind_err(e.to_string()))?;
        let bound = listener.local_addr().map_err(|e| bind_err(e.to_string()))?;
        let ctx = Arc::new(Context {
            site,
            guard: guard::Guard::new(bound, &config.allow_hosts, config.cors.as_deref()),
            queue: queue::Queue::new(config.render_queue),
            queue_capacity: config.render_queue.max(1),
            render_deadline: config.render_deadline,
            current: Mutex::new(None),
            stopping: AtomicBool::new(false),
            connections: AtomicUsize::new(0),
            stats: Counters::default(),
        });
        let worker = {
            let ctx = ctx.clone();
            std::thread::spawn(move || render_worker(&ctx))
        };
        let max = config.max_connections.max(1);
        let acceptor = {
            let ctx = ctx.clone();
            std::thread::spawn(move || accept_loop(&ctx, listener, max))
        };
        Ok(Server {
            addr: bound,
            ctx,
            threads: vec![acceptor, worker],
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// `http://ADDR/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// The page a browser should open: the viewer for a file, the index for a directory.
    pub fn start_page(&self) -> String {
        format!(
            "{}{}",
            self.url(),
            self.ctx.site.start_path().trim_start_matches('/')
        )
    }

    /// The render worker's counts so far.
    pub fn render_stats(&self) -> RenderStats {
        let s = &self.ctx.stats;
        RenderStats {
            rendered: s.rendered.load(Ordering::Relaxed),
            cancelled: s.cancelled.load(Ordering::Relaxed),
            refused: s.refused.load(Ordering::Relaxed),
        }
    }

    /// Blocks until the server stops (it runs until [`Server::stop`] from another thread or
    /// the process ends).
    pub fn wait(mut self) {
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }

    /// Stops accepting, cancels the renders, and waits for the accept loop and the worker.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.ctx.stopping.store(true, Ordering::SeqCst);
        self.ctx.queue.close();
        if let Some(t) = self
            .ctx
            .current
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
        {
            t.cancel();
        }
        // Wake the accept loop with a connection of our own.
        let mut wake = self.addr;
        if wake.ip().is_unspecified() {
            wake.set_ip(match wake {
                SocketAddr::V4(_) => std::net::Ipv4Addr::LOCALHOST.into(),
                SocketAddr::V6(_) => std::net::Ipv6Addr::LOCALHOST.into(),
            });
        }
        let _ = TcpStream::connect_timeout(&wake, Duration::from_secs(1));
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if !self.threads.is_empty() {
            self.shutdown();
        }
    }
}

/// Renders queued jobs one at a time until the queue closes.
fn render_worker(ctx: &Context) {
    let mut renderer = render::Renderer::default();
    while let Some(job) = ctx.queue.pop() {
        if job.token.is_cancelled() || std::time::Instant::now() >= job.deadline {
            ctx.stats.cancelled.fetch_add(1, Ordering::Relaxed);
            let _ = job.reply.try_send(Err(queue::RenderError::Stopped));
            continue;
        }
        *ctx.current.lock().unwrap_or_else(|p| p.into_inner()) = Some(job.token.clone());
        let outcome = renderer.run(&job.work, &job.token);
        let counter = match &outcome {
            Err(queue::RenderError::Stopped) => &ctx.stats.cancelled,
            _ => &ctx.stats.rendered,
        };
        counter.fetch_add(1, Ordering::Relaxed);
        *ctx.current.lock().unwrap_or_else(|p| p.into_inner()) = None;
        let _ = job.reply.try_send(outcome);
    }
}

/// Accepts connections, one thread each, at most `max` at once.
fn accept_loop(ctx: &Arc<Context>, listener: TcpListener, max: usize) {
    for stream in listener.incoming() {
        if ctx.stopping.load(Ordering::SeqCst) {
            break;
        }
        let Ok(mut stream) = stream else {
            // Out of descriptors or memory: back off instead of spinning on the error.
            std::thread::sleep(Duration::from_millis(20));
            continue;
        };
        if ctx.connections.fetch_add(1, Ordering::SeqCst) >= max {
            ctx.connections.fetch_sub(1, Ordering::SeqCst);
            let _ = stream.set_write_timeout(Some(Duration::from_secs(1)));
            let _ = http::Response::text(503, "too many connections; retry later")
                .with("Retry-After", "1")
                .write(&mut stream, false);
            continue;
        }
        let conn_ctx = ctx.clone();
        let spawned = std::thread::Builder::new()
            .name("nerf-asset-web-conn".into())
            .spawn(move || {
                connection(&conn_ctx, stream);
                conn_ctx.connections.fetch_sub(1, Ordering::SeqCst);
            });
        if spawned.is_err() {
            // The thread was not started, so its decrement never runs.
            ctx.connections.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// One request and its response, then the connection closes.
fn connection(ctx: &Context, mut stream: TcpStream) {
    let _ = stream.set_read_timeout(Some(HEAD_TIMEOUT));
    let response = match http::read_request(&mut stream) {
        Ok(request) => {
            let Some(mut response) = routes::handle(ctx, &stream, &request) else {
                return;
            };
            if let Some(o) = request.header("Origin") {
                if ctx.guard.allows_cors(o) {
                    response = response
                        .with("Access-Control-Allow-Origin", o)
                        .with(
                            "Access-Control-Expose-Headers",
                            "Content-Range, Content-Length",
                        )
                        .with("Vary", "Origin");
                }
            }
            Some((response, request.method == "HEAD"))
        }
        Err(http::ReadError::Reply(status, m)) => Some((http::Response::text(status, m), false)),
        Err(http::ReadError::Gone) => None,
    };
    if let Some((response, head_only)) = response {
        if response.write(&mut stream, head_only).is_ok() {
            // Close gently: unread request bytes would make the close a reset that can
            // destroy the response before the client reads it.
            let _ = stream.shutdown(Shutdown::Write);
            let _ = stream.set_read_timeout(Some(Duration::from_millis(500)));
            let mut sink = [0u8; 4096];
            let mut drained = 0;
            while drained < 1 << 20 {
                match std::io::Read::read(&mut stream, &mut sink) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => drained += n,
                }
            }
        }
    }
}
