//! The viewer's state and event loop: input to the controller, the scheduler's jobs to the
//! render thread, finished frames to the screen, the script, the panel and the stats.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

use nerf_asset::{
    resolve_orbit, BackendChoice, BackendKind, CancelToken, Image, OrbitParams, Overwrite,
    RenderOptions,
};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, EventLoopProxy};
use winit::window::WindowId;

use crate::controller::Controller;
use crate::gfx::Gfx;
use crate::keys::Key;
use crate::scheduler::{Job, Scheduler, Stage};
use crate::script::{Event, Script, Settings, Wait};
use crate::stats::{self, Stats};
use crate::worker::{self, Frame, Loaded, RenderFailure, Reply, Request};
use crate::{ViewError, ViewOptions};

mod panel;

/// How often the open file's modification time is checked.
const WATCH_EVERY: Duration = Duration::from_millis(300);

/// The render thread has a reply.
#[derive(Debug, Clone, Copy)]
pub struct Wake;

/// Why a file is being opened: decides what happens to the camera and the options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Opening {
    /// The file given on the command line: camera and options from the flags.
    Start,
    /// The same file changed on disk: keep the camera and the options.
    Reload,
    /// Another file (dropped) or another node: its own camera and colour settings.
    Replace,
    /// Another backend: keep everything.
    Backend,
}

struct InFlight {
    id: u64,
    job: Job,
    token: CancelToken,
    orbit: OrbitParams,
    options: RenderOptions,
}

/// The frame on screen and what it was rendered from.
struct Shown {
    frame: Frame,
    job: Job,
    orbit: OrbitParams,
    options: RenderOptions,
}

pub fn run(opts: ViewOptions) -> Result<(), ViewError> {
    // Open the file before any window: a bad file fails at once, as `render` does.
    let file = nerf_asset::open(&opts.file)?;
    for w in file.warnings() {
        eprintln!("warning: {}: {w}", file.path.display());
    }
    let node = file.node(opts.node)?;
    let (start, warnings) = resolve_orbit(&node.asset, &opts.camera);
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let mut options = RenderOptions::from_asset(&node.asset);
    options.spp = opts.spp;
    options.distance_skip = opts.skips;
    options.occupancy_skip = opts.skips;
    options.background = opts.background.unwrap_or(options.background);
    options.exposure = opts.exposure.unwrap_or(options.exposure);
    options.gamma = opts.gamma.unwrap_or(options.gamma);
    options.color_temperature = opts.color_temperature.unwrap_or(options.color_temperature);
    let script = match &opts.script {
        Some(p) => Some(Script::read(p)?),
        None => None,
    };

    let event_loop = EventLoop::<Wake>::with_user_event()
        .build()
        .map_err(|e| ViewError::Window(format!("cannot open a window: {e}")))?;
    let proxy = event_loop.create_proxy();
    let (tx, rx) = worker::spawn(opts.conventions, opts.backend, move || {
        let _ = proxy.send_event(Wake);
    });
    // The file is opened once the window's device exists (App::resumed), so a wgpu scene is
    // prepared on that device.
    let mut app = App::new(
        opts,
        start,
        options,
        script,
        tx,
        rx,
        event_loop.create_proxy(),
    );
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewError::Window(e.to_string()))?;
    app.finish()
}

struct App {
    opts: ViewOptions,
    tx: Sender<Request>,
    rx: Receiver<Reply>,
    _proxy: EventLoopProxy<Wake>,
    gfx: Option<Gfx>,
    texture: Option<egui::TextureHandle>,
    /// The last wgpu frame, drawn from the device (then `texture` is None).
    device_frame: Option<nerf_asset::FrameBuffer>,
    /// A window capture asked for by the script, written at the next paint.
    window_capture: Option<PathBuf>,
    /// The settings panel's rect in physical pixels, as last painted.
    panel_rect: [u32; 4],
    start_orbit: OrbitParams,
    options: RenderOptions,
    loaded: Option<Loaded>,
    controller: Option<Controller>,
    sched: Scheduler,
    opening: Option<Opening>,
    in_flight: Option<InFlight>,
    next_id: u64,
    render_failed: bool,
    shown: Option<Shown>,
    overlay: bool,
    wireframe: bool,
    error: Option<String>,
    message: Option<String>,
    script: Option<VecDeque<Event>>,
    /// Reload attempts finished (a script's `wait: reload` waits for the next one).
    reloads: u64,
    reloads_waited: u64,
    screenshots: Vec<PathBuf>,
    watched: Option<(PathBuf, Option<SystemTime>)>,
    last_watch: Instant,
    stats: Stats,
    started: Instant,
    last_input: Instant,
    full_reported: bool,
    converged_reported: bool,
    failure: Option<ViewError>,
}

impl App {
    #[allow(clippy::too_many_arguments)]
    fn new(
        opts: ViewOptions,
        start_orbit: OrbitParams,
        options: RenderOptions,
        script: Option<Script>,
        tx: Sender<Request>,
        rx: Receiver<Reply>,
        proxy: EventLoopProxy<Wake>,
    ) -> App {
        let now = Instant::now();
        App {
            sched: Scheduler::new(opts.target, options.spp),
            opts,
            tx,
            rx,
            _proxy: proxy,
            gfx: None,
            texture: None,
            device_frame: None,
            window_capture: None,
            panel_rect: [0; 4],
            start_orbit,
            options,
            loaded: None,
            controller: None,
            opening: Some(Opening::Start),
            in_flight: None,
            next_id: 0,
            render_failed: false,
            shown: None,
            overlay: false,
            wireframe: false,
            error: None,
            message: None,
            script: script.map(|s| s.events.into()),
            reloads: 0,
            reloads_waited: 0,
            screenshots: Vec::new(),
            watched: None,
            last_watch: now,
            stats: Stats::default(),
            started: now,
            last_input: now,
            full_reported: false,
            converged_reported: false,
            failure: None,
        }
    }

    fn finish(mut self) -> Result<(), ViewError> {
        if let Some(path) = self.opts.stats.clone() {
            self.stats.finish();
            self.stats.write(&path, self.opts.overwrite)?;
        }
        match self.failure {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    fn view_size(&self) -> (u32, u32) {
        self.gfx.as_ref().map_or((1, 1), Gfx::size)
    }

    /// The camera, the options or the view changed: cancel a refinement in flight and start over.
    fn input(&mut self) {
        self.last_input = Instant::now();
        self.full_reported = false;
        self.converged_reported = false;
        self.render_failed = false;
        if self.sched.input(self.in_flight.as_ref().map(|f| &f.job)) {
            if let Some(f) = &self.in_flight {
                f.token.cancel();
            }
        }
    }

    fn send(&mut self, req: Request) {
        if self.tx.send(req).is_err() {
            self.fail(ViewError::Window("the render thread stopped".into()));
        }
    }

    fn fail(&mut self, e: ViewError) {
        if self.failure.is_none() {
            self.failure = Some(e);
        }
        self.script = Some(VecDeque::from([Event::Key("q".into())]));
    }

    fn show_error(&mut self, message: String) {
        eprintln!("error: {message}");
        self.stats.errors.push(message.clone());
        self.error = Some(message);
    }

    fn open(&mut self, path: PathBuf, how: Opening) {
        self.opening = Some(how);
        self.input();
        self.send(Request::Open { path, node: None });
    }

    /// Hands the scheduler's next job to the render thread when it is idle.
    fn pump(&mut self) {
        if self.opening.is_some() || self.in_flight.is_some() || self.render_failed {
            return;
        }
        let Some(controller) = &self.controller else {
            return;
        };
        let (w, h) = self.view_size();
        let Some(job) = self.sched.next(w, h) else {
            return;
        };
        let orbit = controller.orbit();
        let mut options = self.options.clone();
        options.spp = job.spp;
        let token = CancelToken::new();
        self.next_id += 1;
        let req = Request::Render {
            id: self.next_id,
            camera: nerf_asset::Camera::orbit(&orbit, job.width, job.height),
            options: options.clone(),
            token: token.clone(),
        };
        self.in_flight = Some(InFlight {
            id: self.next_id,
            job,
            token,
            orbit,
            options,
        });
        self.send(req);
    }

    fn on_reply(&mut self, reply: Reply) {
        match reply {
            Reply::Opened(result) => self.on_opened(result),
            Reply::Rendered {
                id,
                result,
                elapsed,
            } => {
                let Some(flight) = self.in_flight.take_if(|f| f.id == id) else {
                    return;
                };
                match result {
                    Ok(frame) => self.on_frame(flight, frame, elapsed),
                    Err(RenderFailure::Cancelled) => self.stats.cancelled += 1,
                    Err(RenderFailure::Failed(m)) => {
                        self.render_failed = true;
                        self.show_error(format!("render failed: {m}"));
                    }
                }
            }
        }
    }

    fn on_opened(&mut self, result: Result<Box<Loaded>, String>) {
        let how = self.opening.take().unwrap_or(Opening::Replace);
        if how == Opening::Reload {
            self.reloads += 1;
        }
        self.input();
        let loaded = match result {
            Ok(l) => *l,
            Err(m) => {
                if how == Opening::Start {
                    self.fail(ViewError::Window(m));
                } else {
                    // The old view stays; the panel shows why the new one did not load.
                    self.show_error(m);
                }
                return;
            }
        };
        self.error = None;
        for w in &loaded.warnings {
            eprintln!("warning: {w}");
        }
        let spp = self.options.spp;
        let skips = (self.options.distance_skip, self.options.occupancy_skip);
        let unclamped = self.opts.camera.unclamped;
        self.controller = Some(match (how, &self.controller) {
            (Opening::Start, _) | (_, None) => {
                Controller::new(loaded.ranges, unclamped, loaded.home, self.start_orbit)
            }
            (Opening::Replace, _) => {
                self.options = RenderOptions {
                    spp,
                    distance_skip: skips.0,
                    occupancy_skip: skips.1,
                    ..loaded.options.clone()
                };
                Controller::new(loaded.ranges, unclamped, loaded.home, loaded.home)
            }
            (Opening::Reload | Opening::Backend, Some(c)) => {
                Controller::new(loaded.ranges, unclamped, loaded.home, c.orbit())
            }
        });
        if how == Opening::Backend || how == Opening::Start {
            self.sched.forget_rate();
        }
        self.message = Some(format!("{}: {}", loaded.backend, loaded.note));
        self.watched = Some((loaded.path.clone(), loaded.modified));
        self.loaded = Some(loaded);
    }

    fn on_frame(&mut self, flight: InFlight, frame: Frame, elapsed: Duration) {
        let (w, h) = self.view_size();
        self.sched.finished(&flight.job, elapsed, w, h);
        let now = Instant::now();
        self.stats.frames.push(stats::Frame {
            at_s: (now - self.started).as_secs_f64(),
            render_ms: stats::ms(elapsed),
            width: flight.job.width,
            height: flight.job.height,
            spp: flight.job.spp,
            stage: stats::stage_name(flight.job.stage),
            backend: self
                .loaded
                .as_ref()
                .map_or(String::new(), |l| l.backend.to_string()),
            on_device: matches!(frame, Frame::Device(_)),
            rss_bytes: stats::rss_bytes(),
        });
        let full = flight.job.width == w && flight.job.height == h;
        if full && !self.full_reported && self.sched.stage() != Stage::Moving {
            self.full_reported = true;
            self.stats
                .full_resolution_s
                .push((now - self.last_input).as_secs_f64());
        }
        if self.sched.converged() && !self.converged_reported {
            self.converged_reported = true;
            self.stats
                .convergence_s
                .push((now - self.last_input).as_secs_f64());
        }
        match &frame {
            Frame::Host(image) => {
                self.upload(image);
                self.device_frame = None;
            }
            Frame::Device(d) => {
                self.device_frame = Some(d.clone());
                self.texture = None;
            }
        }
        self.shown = Some(Shown {
            frame,
            job: flight.job,
            orbit: flight.orbit,
            options: flight.options,
        });
        if self.converged() {
            for path in std::mem::take(&mut self.screenshots) {
                self.write_screenshot(&path, false);
            }
        }
    }

    fn upload(&mut self, image: &Image) {
        let Some(gfx) = &self.gfx else { return };
        let bytes: Vec<u8> = image
            .rgba
            .chunks_exact(4)
            .flat_map(|p| {
                [
                    nerf_asset::quantize8(p[0]),
                    nerf_asset::quantize8(p[1]),
                    nerf_asset::quantize8(p[2]),
                    255,
                ]
            })
            .collect();
        let color = egui::ColorImage::from_rgba_unmultiplied(
            [image.width as usize, image.height as usize],
            &bytes,
        );
        let opts = egui::TextureOptions::LINEAR;
        match &mut self.texture {
            Some(t) => t.set(color, opts),
            None => self.texture = Some(gfx.egui.load_texture("view", color, opts)),
        }
    }

    /// The view shows the current camera and options at full size and the chosen spp.
    fn converged(&self) -> bool {
        self.sched.converged()
            && self.in_flight.is_none()
            && self.opening.is_none()
            && self.shown.as_ref().is_some_and(|s| {
                let (w, h) = self.view_size();
                s.job.width == w && s.job.height == h
            })
    }

    /// Writes the converged view as `render` writes a PNG (8-bit RGB, sRGB chunk).
    fn write_screenshot(&mut self, path: &Path, record: bool) {
        let Some(shown) = &self.shown else { return };
        let (width, height) = shown.frame.size();
        // A device frame is read back here, once, for the file.
        let rgba = match &shown.frame {
            Frame::Host(image) => Ok(image.rgba.clone()),
            Frame::Device(d) => d.read_pixels(),
        };
        let result = rgba.and_then(|rgba| {
            let rgb: Vec<f32> = rgba
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect();
            // A script's capture replaces a file only under --force; S takes a free name and
            // never replaces one that appeared meanwhile.
            let overwrite = if record {
                self.opts.overwrite
            } else {
                Overwrite::Never
            };
            publish_rgb_png(path, width, height, &rgb, overwrite)
        });
        let capture = stats::Capture {
            path: path.to_path_buf(),
            dist: shown.orbit.dist,
            elev: shown.orbit.elev,
            azim: shown.orbit.azim,
            lookat: shown.orbit.lookat,
            fov: shown.orbit.fov_deg,
            width,
            height,
            spp: shown.options.spp,
            skips: shown.options.distance_skip,
            background: shown.options.background,
            exposure: shown.options.exposure,
            gamma: shown.options.gamma,
            color_temperature: shown.options.color_temperature,
            backend: self
                .loaded
                .as_ref()
                .map_or(String::new(), |l| l.backend.to_string()),
            node: self.loaded.as_ref().map_or(0, |l| l.node),
        };
        match result {
            Ok(()) => {
                self.message = Some(format!("wrote {}", path.display()));
                self.stats.captures.push(capture);
            }
            Err(e) => {
                let e = format!("{}: {e}", path.display());
                if record {
                    self.fail(ViewError::Failed(e));
                } else {
                    self.show_error(e);
                }
            }
        }
    }

    /// Writes a window capture (8-bit RGB PNG); a failure ends the script.
    fn write_window_capture(&mut self, path: &Path, pixels: Result<Vec<u8>, String>) {
        let (w, h) = self.view_size();
        let result = pixels.and_then(|rgb| {
            let data: Vec<f32> = rgb.iter().map(|&v| v as f32 / 255.0).collect();
            publish_rgb_png(path, w, h, &data, self.opts.overwrite)
        });
        match result {
            Ok(()) => self.stats.window_captures.push(stats::WindowCapture {
                path: path.to_path_buf(),
                panel: self.panel_rect,
            }),
            Err(e) => self.fail(ViewError::Failed(format!("{}: {e}", path.display()))),
        }
    }

    /// S: the next free `nerf-asset-view-N.png` in the current folder (never overwrites).
    fn screenshot_path() -> PathBuf {
        (1..)
            .map(|n| PathBuf::from(format!("nerf-asset-view-{n}.png")))
            .find(|p| !p.exists())
            .unwrap_or_else(|| PathBuf::from("nerf-asset-view.png"))
    }

    fn key(&mut self, key: Key, event_loop: &ActiveEventLoop) {
        match key {
            Key::Reset => {
                if self.controller.as_mut().is_some_and(Controller::reset) {
                    self.input();
                }
            }
            Key::Screenshot => {
                let path = Self::screenshot_path();
                if self.converged() {
                    self.write_screenshot(&path, false);
                } else {
                    self.screenshots.push(path);
                }
            }
            Key::Overlay => self.overlay = !self.overlay,
            Key::Quit => event_loop.exit(),
        }
    }

    /// Applies panel values; returns whether anything changed.
    fn apply(&mut self, s: &Settings) {
        let mut changed = false;
        let o = &mut self.options;
        let mut set = |slot: &mut f32, v: Option<f32>| {
            if let Some(v) = v {
                changed |= *slot != v;
                *slot = v;
            }
        };
        set(&mut o.exposure, s.exposure);
        set(&mut o.gamma, s.gamma);
        set(&mut o.color_temperature, s.color_temperature);
        if let Some(b) = s.background {
            changed |= o.background != b;
            o.background = b;
        }
        if let Some(k) = s.skips {
            changed |= o.distance_skip != k || o.occupancy_skip != k;
            o.distance_skip = k;
            o.occupancy_skip = k;
        }
        if let Some(spp) = s.spp {
            changed |= o.spp != spp;
            o.spp = spp;
            self.sched.set_spp(spp);
        }
        if let Some(w) = s.wireframe {
            self.wireframe = w;
        }
        if let Some(c) = &mut self.controller {
            let p = c.orbit();
            changed |= c.set(OrbitParams {
                dist: s.dist.unwrap_or(p.dist),
                elev: s.elev.unwrap_or(p.elev),
                azim: s.azim.unwrap_or(p.azim),
                lookat: s.lookat.unwrap_or(p.lookat),
                fov_deg: s.fov.unwrap_or(p.fov_deg),
            });
        }
        if changed {
            self.input();
        }
        if let Some(b) = &s.backend {
            let choice = if b == "wgpu" {
                BackendChoice::Wgpu
            } else {
                BackendChoice::Cpu
            };
            if self.loaded.as_ref().map(|l| l.backend) != Some(kind_of(choice)) {
                self.opening = Some(Opening::Backend);
                self.input();
                self.send(Request::Backend(choice));
            }
        }
        if let Some(n) = s.node {
            if self.loaded.as_ref().is_some_and(|l| l.node != n) {
                self.opening = Some(Opening::Replace);
                self.input();
                self.send(Request::Node(n));
            }
        }
    }

    /// Runs script events until one has to wait (for a frame, convergence or a reload).
    fn step_script(&mut self, event_loop: &ActiveEventLoop) {
        loop {
            // Each event waits for the frame of the one before, so that every drag is seen,
            // and a window capture for the paint that takes it.
            if self.opening.is_some() || self.in_flight.is_some() || self.window_capture.is_some() {
                return;
            }
            let Some(script) = &mut self.script else {
                return;
            };
            let Some(event) = script.front().cloned() else {
                self.script = None;
                event_loop.exit();
                return;
            };
            let (_, h) = self.view_size();
            match &event {
                Event::Wait(Wait::Converged) | Event::Capture(_) | Event::CaptureWindow(_)
                    if !self.converged() =>
                {
                    if self.render_failed {
                        self.fail(ViewError::Failed(
                            "the view cannot converge: a render failed".into(),
                        ));
                    }
                    return;
                }
                Event::Wait(Wait::Reload) if self.reloads <= self.reloads_waited => return,
                _ => {}
            }
            self.script.as_mut().map(VecDeque::pop_front);
            match event {
                Event::Drag([dx, dy]) => {
                    if self.controller.as_mut().is_some_and(|c| c.drag(dx, dy)) {
                        self.input();
                    }
                }
                Event::Pan([dx, dy]) => {
                    if self.controller.as_mut().is_some_and(|c| c.pan(dx, dy, h)) {
                        self.input();
                    }
                }
                Event::Scroll(s) => {
                    if self.controller.as_mut().is_some_and(|c| c.zoom(s)) {
                        self.input();
                    }
                }
                Event::Key(k) => match Key::parse(&k) {
                    Some(key) => self.key(key, event_loop),
                    None => self.fail(ViewError::Failed(format!("unknown key {k:?}"))),
                },
                Event::Set(s) => self.apply(&s),
                Event::Wait(Wait::Converged) => {}
                Event::Wait(Wait::Reload) => self.reloads_waited = self.reloads,
                Event::Capture(path) => self.write_screenshot(&path, true),
                Event::CaptureWindow(path) => {
                    self.window_capture = Some(path);
                    if let Some(g) = &self.gfx {
                        g.window.request_redraw();
                    }
                }
                Event::Drop(path) => self.open(path, Opening::Replace),
            }
            // Start the frame this event asked for; the next event waits for it.
            self.pump();
        }
    }

    /// Reloads the open file when its modification time changed.
    fn watch(&mut self) {
        if self.last_watch.elapsed() < WATCH_EVERY || self.opening.is_some() {
            return;
        }
        self.last_watch = Instant::now();
        let Some((path, seen)) = &self.watched else {
            return;
        };
        let now = std::fs::metadata(path).and_then(|m| m.modified()).ok();
        if now.is_some() && now != *seen {
            let path = path.clone();
            self.watched = Some((path.clone(), now));
            self.open(path, Opening::Reload);
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui) -> Option<Key> {
        panel::ui(self, ui)
    }
}

fn kind_of(choice: BackendChoice) -> BackendKind {
    match choice {
        BackendChoice::Cpu => BackendKind::Cpu,
        _ => BackendKind::Wgpu,
    }
}

impl ApplicationHandler<Wake> for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_some() {
            return;
        }
        let (w, h) = (
            self.opts.camera.width.max(1),
            self.opts.camera.height.max(1),
        );
        let title = format!("nerf-asset view: {}", self.opts.file.display());
        let attrs = winit::window::Window::default_attributes()
            .with_title(title)
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h));
        let window = match event_loop.create_window(attrs) {
            Ok(w) => Arc::new(w),
            Err(e) => {
                self.failure = Some(ViewError::Window(format!("cannot open a window: {e}")));
                event_loop.exit();
                return;
            }
        };
        match Gfx::new(window) {
            Ok(g) => self.gfx = Some(g),
            Err(e) => {
                self.failure = Some(e);
                event_loop.exit();
                return;
            }
        }
        // The wgpu backend on the window's device; without it wgpu frames are read back.
        match self.gfx.as_ref().map(Gfx::backend) {
            Some(Ok(wgpu)) => self.send(Request::UseDevice(Box::new(wgpu))),
            Some(Err(e)) => eprintln!("warning: the window's device cannot run the wgpu backend ({e}); wgpu frames are read back"),
            None => {}
        }
        let (path, node) = (self.opts.file.clone(), self.opts.node);
        self.send(Request::Open { path, node });
        let (w, h) = self.view_size();
        self.stats.window = [w, h];
        self.pump();
    }

    fn user_event(&mut self, event_loop: &ActiveEventLoop, _: Wake) {
        while let Ok(reply) = self.rx.try_recv() {
            self.on_reply(reply);
        }
        self.after(event_loop);
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        if self
            .opts
            .quit
            .as_ref()
            .is_some_and(CancelToken::is_cancelled)
        {
            event_loop.exit();
            return;
        }
        self.watch();
        self.after(event_loop);
        event_loop.set_control_flow(ControlFlow::WaitUntil(Instant::now() + WATCH_EVERY));
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        let Some(gfx) = &mut self.gfx else { return };
        let response = gfx.state.on_window_event(&gfx.window, &event);
        // egui asks to repaint after every redraw too; that one is decided by its output.
        if response.repaint && event != WindowEvent::RedrawRequested {
            gfx.window.request_redraw();
        }
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                gfx.resize(size.width, size.height);
                self.stats.window = [size.width, size.height];
                self.input();
            }
            WindowEvent::DroppedFile(path) => self.open(path, Opening::Replace),
            WindowEvent::RedrawRequested => {
                let gfx = self.gfx.as_mut().expect("checked above");
                let input = gfx.state.take_egui_input(&gfx.window);
                let ctx = gfx.egui.clone();
                let mut key = None;
                let output = ctx.run_ui(input, |ui| key = key.or(self.ui(ui)));
                let gfx = self.gfx.as_mut().expect("checked above");
                let again = output
                    .viewport_output
                    .get(&egui::ViewportId::ROOT)
                    .is_some_and(|v| v.repaint_delay.is_zero());
                if again {
                    gfx.window.request_redraw();
                }
                let capture = self.window_capture.is_some();
                let (shown, captured) = gfx.paint(output, capture);
                if shown {
                    self.stats.presented += 1;
                }
                if let (Some(pixels), Some(path)) = (captured, self.window_capture.take()) {
                    self.write_window_capture(&path, pixels);
                }
                if let Some(k) = key {
                    self.key(k, event_loop);
                }
            }
            _ => {}
        }
        self.after(event_loop);
    }
}

impl App {
    /// After every event: the script's next steps, then the next job.
    fn after(&mut self, event_loop: &ActiveEventLoop) {
        self.step_script(event_loop);
        self.pump();
    }
}

/// Encodes `rgb` (row-major, values in [0, 1]) as an 8-bit RGB PNG with an sRGB chunk, as
/// `render` writes one, and publishes it at `path` (the one publish API: atomic, replacing a
/// file only under [`Overwrite::Force`]).
fn publish_rgb_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[f32],
    overwrite: Overwrite,
) -> Result<(), String> {
    let image = nerf_asset::FloatImage {
        width,
        height,
        channels: 3,
        data: rgb,
    };
    let bytes =
        nerf_asset::encode_png(image, nerf_asset::BitDepth::Eight).map_err(|e| e.to_string())?;
    nerf_asset_publish::publish_bytes(path, &bytes, overwrite).map_err(|e| e.to_string())
}
