//! `nerf-asset-format`: the glTF/GLB container and the `ADOBE_nerf_asset` schema.
//!
//! What it is for: reading (tolerant, bounded by [`Limits`]), validating (every problem with
//! a JSON path, a stable [`Code`] and a [`Severity`]) and writing (strict, compatible with the
//! reference importer) glTF files whose nodes carry the extension; MLP weight (un)packing.
//! What it is not: it knows nothing of inference, conventions beyond storage, or backends.
//! SEMANTICS.md sections 1, 3 and 12 are the rules implemented here.
//!
//! ```no_run
//! use nerf_asset_format::{Document, Limits};
//! let loaded = Document::from_path("asset.gltf", &Limits::default())?;
//! for node in &loaded.document.nodes {
//!     println!("node {}: {} levels", node.node_index, node.asset.hash_grid.levels());
//! }
//! # Ok::<(), nerf_asset_format::FormatError>(())
//! ```

pub mod asset;
mod document;
mod error;
mod fields;
mod limits;
pub mod mlp;
pub mod payload;
mod problem;
mod read;
mod validate;
mod write;

pub use asset::{defaults, Asset, Grid, HashGrid, Layer, Mesh, Optional, EXTENSION_NAME};
pub use document::{
    validate_path, validate_slice, AssetNode, Document, LoadTimings, Loaded, NodeTransform,
};
pub use error::FormatError;
pub use fields::{field_list, Element, FieldKind, FieldSpec};
pub use limits::Limits;
pub use mlp::WeightLayout;
/// Whether [`Document::write_path`] may replace an existing file (the one publish API's).
pub use nerf_asset_publish::Overwrite;
pub use problem::{json_pointer, Code, Problem, Report, Severity};
pub use validate::validate_asset;
pub use write::GENERATOR;
