//! `nerf-asset-web`: nerf-asset in a browser. [`Server`] is what `nerf-asset serve PATH`
//! runs: an HTTP server (tiny_http) for the viewer page of `web/` (embedded in the binary),
//! the asset (a file) or an index of assets (a directory, with thumbnails rendered on the CPU
//! backend and cached outside PATH), and `/render`, PNG frames rendered by the engine for
//! browsers without WebGPU.
//!
//! What it is not: a renderer (the page renders with WebGPU from the project's own WGSL; the
//! server renders through the facade) or a general file server: it binds 127.0.0.1 unless
//! told otherwise, answers GET and HEAD only, serves only regular files under PATH (no `..`,
//! no encoded traversal, no symlink leaving PATH), and bounds request sizes, image sizes and
//! the number of requests handled at once.
//!
//! Routes: `/` (the viewer for a file, the index for a directory), `/viewer/...` (the page),
//! `/files/REL` (a file under PATH), `/thumb/REL` (a thumbnail PNG), `/render?src=REL&...`
//! (a frame as PNG; parameters as the CLI's `render` flags), `/api/assets` (the list, JSON).

mod page;
mod render;
mod routes;
mod site;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

pub use site::{Site, SiteError};

/// Most requests handled at once (each worker handles one; tiny_http queues the rest).
pub const DEFAULT_WORKERS: usize = 4;

/// Longest request target accepted (bytes); longer ones get 414.
pub const MAX_URL_BYTES: usize = 4096;

/// Largest image `/render` draws, per side, and in pixels.
pub const MAX_RENDER_SIDE: u32 = 2048;
pub const MAX_RENDER_PIXELS: u64 = 1 << 20;

/// Side of the index thumbnails.
pub const THUMB_SIDE: u32 = 160;

/// How to serve.
#[derive(Debug, Clone)]
pub struct Config {
    /// A .gltf/.glb file or a directory of them.
    pub path: PathBuf,
    /// Address to bind (default 127.0.0.1).
    pub host: String,
    /// Port (0 = any free port).
    pub port: u16,
    /// Requests handled at once.
    pub workers: usize,
    /// Where thumbnails are cached (default: `nerf-asset-thumbs` in the system temp dir).
    pub cache_dir: PathBuf,
}

impl Config {
    pub fn new(path: impl Into<PathBuf>) -> Config {
        Config {
            path: path.into(),
            host: "127.0.0.1".into(),
            port: 8080,
            workers: DEFAULT_WORKERS,
            cache_dir: std::env::temp_dir().join("nerf-asset-thumbs"),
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

/// A running server; [`Server::stop`] (or drop) ends it.
pub struct Server {
    http: Arc<tiny_http::Server>,
    addr: SocketAddr,
    stopping: Arc<AtomicBool>,
    workers: Vec<JoinHandle<()>>,
    site: Arc<Site>,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Server({})", self.url())
    }
}

impl Server {
    /// Binds and starts the workers.
    pub fn start(config: &Config) -> Result<Server, Error> {
        let site = Arc::new(Site::new(&config.path, &config.cache_dir)?);
        let addr = format!("{}:{}", config.host, config.port);
        let http = tiny_http::Server::http(&addr).map_err(|e| Error::Bind {
            addr: addr.clone(),
            message: e.to_string(),
        })?;
        let bound = http.server_addr().to_ip().ok_or_else(|| Error::Bind {
            addr: addr.clone(),
            message: "not an IP address".into(),
        })?;
        let http = Arc::new(http);
        let stopping = Arc::new(AtomicBool::new(false));
        let state = Arc::new(render::Renderer::default());
        let workers = (0..config.workers.max(1))
            .map(|_| {
                let (http, stopping, site, state) =
                    (http.clone(), stopping.clone(), site.clone(), state.clone());
                std::thread::spawn(move || {
                    while !stopping.load(Ordering::SeqCst) {
                        match http.recv() {
                            Ok(request) => routes::handle(&site, &state, request),
                            Err(_) => break,
                        }
                    }
                })
            })
            .collect();
        Ok(Server {
            http,
            addr: bound,
            stopping,
            workers,
            site,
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
            self.site.start_path().trim_start_matches('/')
        )
    }

    /// Blocks until the workers end (they run until [`Server::stop`] from another thread or
    /// the process ends).
    pub fn wait(mut self) {
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }

    /// Stops the workers and waits for them.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stopping.store(true, Ordering::SeqCst);
        for _ in 0..self.workers.len() {
            self.http.unblock();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if !self.workers.is_empty() {
            self.shutdown();
        }
    }
}
