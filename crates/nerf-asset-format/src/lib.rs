//! `nerf-asset-format`: the glTF/GLB container and the `ADOBE_nerf_asset` schema.
//!
//! What it is for: reading (tolerant, bounded by [`Limits`]), validating (every problem with
//! a JSON path, a stable code and a severity) and writing (strict, compatible with the
//! reference importer) glTF files whose nodes carry the extension; MLP weight (un)packing.
//! What it is not: it knows nothing of inference, conventions beyond storage, or backends.
//! SEMANTICS.md sections 1, 3 and 12 are the rules implemented here.

pub mod asset;
pub mod mlp;

pub use asset::{defaults, Asset, Grid, HashGrid, Layer, Mesh, Optional, EXTENSION_NAME};
pub use mlp::WeightLayout;
