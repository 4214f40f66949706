//! [`SharedScene`]: one [`Scene`] that many threads compute on at once (a Python program's
//! threads on one asset), with the `auto` device-fault fallback taken once, under a write
//! lock, by whichever thread meets the fault first.

use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

use glam::Vec3;
use nerf_asset_core::{
    Backend, BackendError, Camera, Control, Image, Model, QueryOutput, RenderOptions,
};

use crate::any::{AnyBackend, AnyModel, BackendKind};
use crate::scene::Scene;
use crate::Error;

/// A [`Scene`] behind a read-write lock. Computations take the read lock, so threads run side
/// by side; a device fault under `auto` takes the write lock, moves the scene to the CPU
/// ([`Scene::fall_back`]) unless another thread already did, and runs the work again there.
#[derive(Debug)]
pub struct SharedScene(RwLock<Scene>);

impl SharedScene {
    pub fn new(scene: Scene) -> SharedScene {
        SharedScene(RwLock::new(scene))
    }

    /// The scene for reading (its model, camera defaults, kind). A panic in another thread
    /// while it held the lock does not poison the scene: its state changes only in
    /// [`Scene::fall_back`], which leaves it whole.
    pub fn read(&self) -> RwLockReadGuard<'_, Scene> {
        self.0.read().unwrap_or_else(|p| p.into_inner())
    }

    /// The scene itself, for work that needs `&mut Scene` (a turntable); other threads wait.
    pub fn write(&self) -> RwLockWriteGuard<'_, Scene> {
        self.0.write().unwrap_or_else(|p| p.into_inner())
    }

    /// The backend the scene runs on now (after a fallback: the CPU).
    pub fn kind(&self) -> BackendKind {
        self.read().kind()
    }

    /// [`Scene::render`] under the read lock.
    pub fn render(
        &self,
        camera: &Camera,
        options: &RenderOptions,
        control: &Control,
    ) -> Result<Image, Error> {
        self.run(|b, m, _| b.render_controlled(m, camera, options, control))
    }

    /// [`Scene::query`] under the read lock.
    pub fn query(&self, pts: &[Vec3], dirs: Option<&[Vec3]>) -> Result<QueryOutput, Error> {
        self.run(|b, m, model| b.query(m, model, pts, dirs))
    }

    fn run<T>(
        &self,
        work: impl Fn(&AnyBackend, &AnyModel, &Model) -> Result<T, BackendError>,
    ) -> Result<T, Error> {
        let (result, kind) = {
            let s = self.read();
            (s.attempt(&work), s.kind())
        };
        match result {
            Err(e) if e.is_device_fault() => {
                let mut s = self.write();
                // Another thread may have moved the scene while this one waited.
                if s.kind() != kind || s.fall_back(&e)? {
                    Ok(s.attempt(&work)?)
                } else {
                    Err(e.into())
                }
            }
            r => Ok(r?),
        }
    }
}
