//! `nerf-asset-core`: what every nerf-asset backend shares.
//!
//! What it is for: [`Conventions`] (SEMANTICS.md's open choices as one serializable value),
//! the prepared backend-independent [`Model`], the orbit [`Camera`], [`RenderOptions`] and
//! [`Image`], the [`Backend`] trait, cancellation and progress ([`Control`]), the scalar reference functions ([`reference`]) that
//! both backends mirror, SEMANTICS.md section 14's tolerances and pixel check ([`agreement`]),
//! and the skip blocks ([`SkipBlocks`]) both marchers consult. What it is not: it contains no backend (no rayon, no GPU code) and
//! does no file I/O; the format crate reads files.

pub mod agreement;
pub mod backend;
pub mod blocks;
pub mod camera;
pub mod colour;
pub mod control;
pub mod conventions;
pub mod error;
pub mod grid;
pub mod model;
pub mod query;
pub mod ray;
pub mod reference;
pub mod render;

pub use agreement::{PixelAgreement, Tolerance};
pub use backend::Backend;
pub use blocks::SkipBlocks;
pub use camera::{resolve_orbit, Camera, CameraRequest, OrbitParams};
pub use colour::{white_balance_gain, Tone};
pub use control::{CancelToken, Control, ProgressFn};
pub use conventions::*;
pub use error::{BackendError, CoreError};
pub use glam::{UVec3, Vec3};
pub use grid::{GridCell, GridGeometry};
pub use model::{DenseLayer, Model};
pub use nerf_asset_format::Asset;
pub use query::QueryOutput;
pub use render::{Frame, Image, RenderOptions, RenderStats};
