//! One engine per backend choice for the whole process (creating a wgpu device is the slow
//! part), and the scenes an asset prepares on them.

use std::sync::{Arc, Mutex};

use nerf_asset::{BackendChoice, BackendKind, Engine, Error};

/// Which engine: the backend choice and, for the CPU, a pool of its own (`threads`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EngineKey {
    pub choice: BackendChoice,
    pub threads: Option<usize>,
}

static ENGINES: Mutex<Vec<(BackendChoice, Engine)>> = Mutex::new(Vec::new());

/// The engine for `key`. Without `threads`, the process's one engine per choice, created on
/// first use. With `threads`, a new engine whose CPU backend (when the choice ends on the
/// CPU) has a rayon pool of that many threads of its own: two assets opened with
/// `threads=1` then run side by side instead of queueing for one shared pool.
pub fn engine(key: EngineKey) -> Result<Engine, Error> {
    let shared = |choice| -> Result<Engine, Error> {
        let mut engines = ENGINES.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, e)) = engines.iter().find(|(c, _)| *c == choice) {
            return Ok(e.clone());
        }
        let engine = Engine::new(choice)?;
        engines.push((choice, engine.clone()));
        Ok(engine)
    };
    let engine = shared(key.choice)?;
    match (key.threads, engine.kind()) {
        (Some(n), BackendKind::Cpu) => Engine::cpu_threads(n),
        _ => Ok(engine),
    }
}

/// A prepared scene Python threads compute on concurrently (the facade's fallback included).
pub type SharedScene = Arc<nerf_asset::SharedScene>;

/// An asset's scenes, one per engine key, prepared on first use.
#[derive(Debug, Default)]
pub struct Scenes(Mutex<Vec<(EngineKey, SharedScene)>>);

impl Scenes {
    pub fn get(
        &self,
        key: EngineKey,
        prepare: impl FnOnce(Engine) -> Result<nerf_asset::Scene, Error>,
    ) -> Result<SharedScene, Error> {
        let mut scenes = self.0.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, s)) = scenes.iter().find(|(k, _)| *k == key) {
            return Ok(s.clone());
        }
        let scene = Arc::new(nerf_asset::SharedScene::new(prepare(engine(key)?)?));
        scenes.push((key, scene.clone()));
        Ok(scene)
    }
}
