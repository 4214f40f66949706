//! Coarse meshes: export of the stored `mesh_verts`/`mesh_faces` (OBJ, PLY, GLB) and
//! reconstruction of a mesh from the density field (SEMANTICS.md sections 2, 8 and 12).
//!
//! What it is for: the `nerf-asset mesh` and `nerf-asset reconstruct` commands and their
//! tests. What it is not: it does not read or validate files (the format crate does), and it
//! evaluates the model only through [`nerf_asset_core::Backend`], so it runs on any backend.
//!
//! Pieces: [`tri::TriMesh`] (the working f32 mesh, f16/i32 conversion, welding),
//! [`reconstruct`] (sampling + surface nets), [`simplify`] (meshoptimizer),
//! [`export`] (OBJ / PLY / GLB / glTF writers), [`topology`] (edge/component/Euler checks),
//! [`frame`] (Z-up asset frame vs Y-up) and [`ops`] (the two commands on a `Document`).

pub mod export;
pub mod frame;
pub mod ops;
pub mod reconstruct;
pub mod simplify;
pub mod topology;
pub mod tri;

#[cfg(test)]
mod tests;

pub use export::{export_glb, export_gltf, export_obj, export_path, export_ply, MeshFormat};
pub use frame::{asset_to_gltf, Up};
pub use ops::{reconstruct_node, store_mesh, stored_mesh, write_output};
pub use reconstruct::{
    reconstruct, reconstruct_field, Progress, ReconstructOptions, Stage, MAX_RESOLUTION,
};
pub use topology::{topology, Topology};
pub use tri::TriMesh;

use thiserror::Error;

/// Errors of mesh export and reconstruction.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum MeshError {
    #[error("malformed mesh: {0}")]
    Malformed(String),
    #[error("mesh too large: {0}")]
    TooLarge(String),
    #[error("the asset has no mesh (mesh_verts/mesh_faces absent or empty)")]
    NoMesh,
    #[error("invalid option: {0}")]
    Option(String),
    /// The backend failed while sampling the field (typed, so `auto` can fall back).
    #[error("backend failure while sampling the field: {0}")]
    Backend(#[from] nerf_asset_core::BackendError),
    #[error(transparent)]
    Core(#[from] nerf_asset_core::CoreError),
    /// The backend answered with the wrong number of values (a backend bug).
    #[error("backend failure while sampling the field: {0}")]
    Field(String),
    #[error("simplification failed: {0}")]
    Simplify(String),
    #[error("cannot build the glTF document: {0}")]
    Gltf(String),
    #[error(transparent)]
    Format(#[from] nerf_asset_format::FormatError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

impl nerf_asset::DeviceFault for MeshError {
    fn device_fault(&self) -> Option<&nerf_asset_core::BackendError> {
        match self {
            MeshError::Backend(b) => b.device_fault(),
            _ => None,
        }
    }
}
