//! [`Engine`]: the backend chosen once, where its notes go, and the `auto` device-fault
//! fallback for every operation run on it.

use std::fmt;
use std::sync::Arc;

use nerf_asset_core::{Asset, Backend, BackendError, Conventions};
use nerf_asset_cpu::Cpu;

use crate::any::{AnyBackend, BackendKind};
use crate::choice::{one_line, select, BackendChoice};
use crate::fault::DeviceFault;
use crate::scene::Scene;
use crate::Error;

/// Where the engine's one-line notes go (which backend `auto` chose, a fallback).
pub(crate) type NoteSink = Arc<dyn Fn(&str) + Send + Sync>;

/// A backend chosen once (device creation is the slow part), shared by every asset prepared
/// on it. Cheap to clone: clones share the device.
///
/// Under [`BackendChoice::Auto`], a device fault on wgpu (device lost, out of device memory,
/// a device limit) moves the work to the CPU with one note, in [`Engine::run`] and in every
/// [`Scene`] operation; `cpu` and `wgpu` choices are never moved.
#[derive(Clone)]
pub struct Engine {
    backend: AnyBackend,
    fallback: bool,
    note: String,
    notes: NoteSink,
}

impl fmt::Debug for Engine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Engine")
            .field("backend", &self.backend.name())
            .field("note", &self.note)
            .finish()
    }
}

impl Engine {
    /// Creates the backend `choice` asks for. `Wgpu` without an adapter is an error
    /// ([`BackendError::NoAdapter`]); `Auto` then takes the CPU and [`Engine::note`] says why.
    pub fn new(choice: BackendChoice) -> Result<Engine, Error> {
        let (backend, note) = select(choice)?;
        Ok(Engine {
            backend,
            fallback: choice == BackendChoice::Auto,
            note,
            notes: Arc::new(|_| {}),
        })
    }

    /// The CPU backend.
    pub fn cpu() -> Engine {
        Engine::from_backend(AnyBackend::Cpu(Cpu::new()), false)
    }

    /// The CPU backend on a rayon pool of `threads` threads of its own (not the global
    /// pool), so engines made this way run side by side instead of queueing for one pool.
    pub fn cpu_threads(threads: usize) -> Result<Engine, Error> {
        Ok(Engine::from_backend(
            AnyBackend::Cpu(Cpu::with_threads(threads)?),
            false,
        ))
    }

    /// An engine on an already created backend; `fallback` makes device faults move work
    /// to the CPU, as `auto` does.
    pub fn from_backend(backend: AnyBackend, fallback: bool) -> Engine {
        let note = format!("{} backend given", backend.kind());
        Engine {
            backend,
            fallback,
            note,
            notes: Arc::new(|_| {}),
        }
    }

    /// Sends the engine's notes (a fallback, as it happens) to `sink`, e.g. stderr in a CLI.
    /// The note of the choice itself is [`Engine::note`]; it is not sent.
    pub fn on_note(mut self, sink: impl Fn(&str) + Send + Sync + 'static) -> Engine {
        self.notes = Arc::new(sink);
        self
    }

    /// Why this backend runs, e.g. `auto: using the cpu backend: no GPU adapter found: ...`.
    pub fn note(&self) -> &str {
        &self.note
    }

    /// The backend's name (wgpu: adapter, API and driver).
    pub fn name(&self) -> String {
        self.backend.name()
    }

    pub fn kind(&self) -> BackendKind {
        self.backend.kind()
    }

    /// The backend itself, for [`Backend`] calls and generic code.
    pub fn backend(&self) -> &AnyBackend {
        &self.backend
    }

    /// Whether a device fault moves work to the CPU (the `auto` choice).
    pub fn falls_back(&self) -> bool {
        self.fallback
    }

    /// Prepares `asset` under `conventions` on this engine's backend. Under `auto`, a device
    /// fault while preparing continues on the CPU with one note.
    pub fn prepare(&self, asset: &Asset, conventions: &Conventions) -> Result<Scene, Error> {
        Scene::prepare(self.clone(), asset, conventions)
    }

    /// [`Engine::prepare`] taking the asset: its hash table and grids move into the scene
    /// instead of being copied (about 160 MiB of copying at full size).
    pub fn prepare_owned(&self, asset: Asset, conventions: &Conventions) -> Result<Scene, Error> {
        Scene::prepare_owned(self.clone(), asset, conventions)
    }

    /// Runs `work` on the backend and returns its result. Under `auto`, a device fault on
    /// wgpu ([`DeviceFault`]) sends one note and runs `work` again on the CPU, which then
    /// stays this engine's backend; `work` must therefore not have published outputs yet.
    pub fn run<T, E: DeviceFault>(
        &mut self,
        mut work: impl FnMut(&AnyBackend) -> Result<T, E>,
    ) -> Result<T, E> {
        match work(&self.backend) {
            Err(e) => match e.device_fault() {
                Some(fault) if self.fall_back(fault) => work(&self.backend),
                _ => Err(e),
            },
            ok => ok,
        }
    }

    /// Moves this engine to the CPU after `fault` when it falls back and is on wgpu; returns
    /// whether it did (and sent the note).
    pub fn fall_back(&mut self, fault: &BackendError) -> bool {
        let adapter = self.backend.name_line();
        if !self.fall_back_silently(fault) {
            return false;
        }
        (self.notes)(&fallback_note(&adapter, fault));
        true
    }

    /// [`Engine::fall_back`] without sending the note (the caller sends it once its own
    /// re-preparation succeeded).
    pub(crate) fn fall_back_silently(&mut self, fault: &BackendError) -> bool {
        if !self.fallback || self.kind() != BackendKind::Wgpu || !fault.is_device_fault() {
            return false;
        }
        let adapter = self.backend.name_line();
        self.backend = AnyBackend::Cpu(Cpu::new());
        self.note = fallback_note(&adapter, fault);
        true
    }

    pub(crate) fn send_note(&self, note: &str) {
        (self.notes)(note)
    }
}

/// The one-line note of a fallback, naming the adapter and the reason.
pub(crate) fn fallback_note(adapter: &str, fault: &BackendError) -> String {
    format!(
        "auto: wgpu on {adapter} failed ({}); continuing on the cpu backend",
        one_line(&fault.to_string())
    )
}
