//! The render thread: owns the engines and the prepared scene, so that a render never blocks
//! the window and input can cancel it (the engine's [`CancelToken`]).

use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::{Duration, Instant, SystemTime};

use glam::Vec3;
use nerf_asset::{
    AssetFile, BackendChoice, BackendKind, Camera, CameraRanges, CancelToken, Control, Conventions,
    Engine, FrameBuffer, Image, OrbitParams, RenderOptions, Scene,
};

/// What the window asks of the render thread.
pub enum Request {
    /// Open `path` (a reload, a dropped file) and prepare `node` (None: the first) on the
    /// current backend; on failure the old scene stays.
    Open { path: PathBuf, node: Option<usize> },
    /// Prepare the open file's extension node `node` (glTF index).
    Node(usize),
    /// Prepare the open asset on another backend.
    Backend(BackendChoice),
    /// The wgpu backend on the window's device (sent before the first `Open`): wgpu scenes
    /// are prepared on it and render their frames into its buffers.
    UseDevice(Box<Engine>),
    Render {
        id: u64,
        camera: Camera,
        options: RenderOptions,
        token: CancelToken,
    },
}

/// What it answers.
pub enum Reply {
    Opened(Result<Box<Loaded>, String>),
    Rendered {
        id: u64,
        result: Result<Frame, RenderFailure>,
        elapsed: Duration,
    },
}

/// A rendered frame: the CPU's image, or a wgpu frame left on the window's device.
pub enum Frame {
    Host(Image),
    Device(FrameBuffer),
}

impl Frame {
    pub fn size(&self) -> (u32, u32) {
        match self {
            Frame::Host(i) => (i.width, i.height),
            Frame::Device(d) => (d.width(), d.height()),
        }
    }
}

pub enum RenderFailure {
    Cancelled,
    Failed(String),
}

/// A prepared asset as the window needs it.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub path: PathBuf,
    /// The file's modification time when read (for reload on change).
    pub modified: Option<SystemTime>,
    /// glTF node indices of every extension node, and the one shown.
    pub nodes: Vec<usize>,
    pub node: usize,
    pub ranges: CameraRanges,
    pub home: OrbitParams,
    pub options: RenderOptions,
    pub backend: BackendKind,
    /// The backend's name (wgpu: adapter, API and driver).
    pub note: String,
    /// The coarse mesh's edges in the asset frame, when it has one.
    pub edges: Vec<[Vec3; 2]>,
    /// The load's warnings, one line each.
    pub warnings: Vec<String>,
}

/// The most mesh edges drawn as a wireframe (the overlay is a preview, not the mesh).
pub const MAX_EDGES: usize = 50_000;

struct State {
    conventions: Conventions,
    cpu: Engine,
    wgpu: Option<Engine>,
    /// Whether the wgpu engine runs on the window's device (its frames can stay there).
    window_device: bool,
    choice: BackendChoice,
    file: Option<AssetFile>,
    node: Option<usize>,
    scene: Option<Scene>,
}

/// Starts the render thread; `wake` is called after every reply (to wake the event loop).
pub fn spawn(
    conventions: Conventions,
    choice: BackendChoice,
    wake: impl Fn() + Send + 'static,
) -> (Sender<Request>, Receiver<Reply>) {
    let (req_tx, req_rx) = channel::<Request>();
    let (rep_tx, rep_rx) = channel::<Reply>();
    std::thread::Builder::new()
        .name("nerf-asset-view render".into())
        .spawn(move || {
            let mut state = State {
                conventions,
                cpu: Engine::cpu(),
                wgpu: None,
                window_device: false,
                choice,
                file: None,
                node: None,
                scene: None,
            };
            while let Ok(req) = req_rx.recv() {
                let Some(reply) = state.handle(req) else {
                    continue;
                };
                if rep_tx.send(reply).is_err() {
                    break;
                }
                wake();
            }
        })
        .expect("spawning the render thread");
    (req_tx, rep_rx)
}

impl State {
    fn handle(&mut self, req: Request) -> Option<Reply> {
        Some(match req {
            Request::UseDevice(wgpu) => {
                self.window_device = true;
                // `auto` still falls back to the CPU on a device fault.
                let fallback = self.choice == BackendChoice::Auto;
                self.wgpu = Some(Engine::from_backend(wgpu.backend().clone(), fallback));
                return None;
            }
            Request::Open { path, node } => Reply::Opened(self.open(path, node).map(Box::new)),
            Request::Node(n) => {
                let (file, choice) = (self.file.clone(), self.choice);
                Reply::Opened(match file {
                    Some(f) => self.prepare(f, Some(n), choice).map(Box::new),
                    None => Err("no file is open".into()),
                })
            }
            Request::Backend(choice) => {
                let (file, node) = (self.file.clone(), self.node);
                Reply::Opened(match file {
                    Some(f) => self.prepare(f, node, choice).map(Box::new),
                    None => Err("no file is open".into()),
                })
            }
            Request::Render {
                id,
                camera,
                options,
                token,
            } => {
                let t = Instant::now();
                let result = match &mut self.scene {
                    None => Err(RenderFailure::Failed("no asset is prepared".into())),
                    Some(scene) => {
                        let control = Control::new().cancel(&token);
                        // On the window's device the frame stays there (when one binding can
                        // hold it; a larger frame is read back and uploaded instead).
                        let target = match (self.window_device, scene.kind()) {
                            (true, BackendKind::Wgpu) => {
                                scene.frame_buffer(camera.width, camera.height)
                            }
                            _ => None,
                        };
                        let frame = match target {
                            Some(f) => scene
                                .render_to_buffer(&camera, &options, &control, &f)
                                .map(|_| Frame::Device(f)),
                            None => scene.render(&camera, &options, &control).map(Frame::Host),
                        };
                        match frame {
                            Ok(f) => Ok(f),
                            Err(e) if e.is_cancelled() => Err(RenderFailure::Cancelled),
                            Err(e) => Err(RenderFailure::Failed(e.to_string())),
                        }
                    }
                };
                Reply::Rendered {
                    id,
                    result,
                    elapsed: t.elapsed(),
                }
            }
        })
    }

    fn open(&mut self, path: PathBuf, node: Option<usize>) -> Result<Loaded, String> {
        let file = nerf_asset::open(&path).map_err(|e| e.to_string())?;
        let choice = self.choice;
        self.prepare(file, node, choice)
    }

    /// Prepares `node` of `file` on `choice`; only on success does it replace the scene.
    fn prepare(
        &mut self,
        file: AssetFile,
        node: Option<usize>,
        choice: BackendChoice,
    ) -> Result<Loaded, String> {
        let engine = self.engine(choice)?;
        let asset_node = file.node(node).map_err(|e| e.to_string())?;
        let scene = engine
            .prepare(&asset_node.asset, &self.conventions)
            .map_err(|e| {
                format!(
                    "{}: node {}: {e}",
                    file.path.display(),
                    asset_node.node_index
                )
            })?;
        let loaded = Loaded {
            path: file.path.clone(),
            modified: std::fs::metadata(&file.path)
                .and_then(|m| m.modified())
                .ok(),
            nodes: file.document.nodes.iter().map(|n| n.node_index).collect(),
            node: asset_node.node_index,
            ranges: scene.camera_ranges(),
            home: scene.default_orbit(),
            options: scene.default_options(),
            backend: scene.kind(),
            note: scene.name(),
            edges: edges(&asset_node.asset),
            warnings: file
                .warnings()
                .map(|p| format!("{}: {p}", file.path.display()))
                .collect(),
        };
        self.node = Some(asset_node.node_index);
        self.choice = choice;
        self.scene = Some(scene);
        self.file = Some(file);
        Ok(loaded)
    }

    /// The engine for `choice`, created once (device creation is the slow part).
    fn engine(&mut self, choice: BackendChoice) -> Result<Engine, String> {
        match choice {
            BackendChoice::Cpu => Ok(self.cpu.clone()),
            _ => {
                if let Some(e) = &self.wgpu {
                    if choice == BackendChoice::Auto || e.kind() == BackendKind::Wgpu {
                        return Ok(e.clone());
                    }
                }
                let engine = Engine::new(choice).map_err(|e| format!("--backend {choice}: {e}"))?;
                self.wgpu = Some(engine.clone());
                Ok(engine)
            }
        }
    }
}

/// The unique edges of the asset's coarse mesh (at most [`MAX_EDGES`]).
fn edges(asset: &nerf_asset::Asset) -> Vec<[Vec3; 2]> {
    let Some(mesh) = asset.mesh_if_any() else {
        return Vec::new();
    };
    let v = |i: i32| -> Option<Vec3> {
        let i = usize::try_from(i).ok()? * 3;
        let p = mesh.verts.get(i..i + 3)?;
        Some(Vec3::new(p[0].to_f32(), p[1].to_f32(), p[2].to_f32()))
    };
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for f in mesh.faces.chunks_exact(3) {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            if out.len() >= MAX_EDGES {
                return out;
            }
            if seen.insert((a.min(b), a.max(b))) {
                if let (Some(p), Some(q)) = (v(a), v(b)) {
                    out.push([p, q]);
                }
            }
        }
    }
    out
}
