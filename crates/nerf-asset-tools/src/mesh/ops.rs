//! The `nerf-asset mesh` and `nerf-asset reconstruct` commands as library calls.
//!
//! `node` arguments are positions in [`Document::nodes`] (the extension nodes in file order),
//! not glTF node indices.

use std::path::Path;

use nerf_asset_core::{Backend, Conventions, Model};
use nerf_asset_format::{Document, Limits};
use serde_json::Value;

use super::export::{export_glb, export_gltf, export_path, MeshFormat};
use super::frame::Up;
use super::reconstruct::{reconstruct, Progress, ReconstructOptions};
use super::tri::TriMesh;
use super::MeshError;

fn node_ref(doc: &Document, node: usize) -> Result<&nerf_asset_format::AssetNode, MeshError> {
    doc.nodes.get(node).ok_or_else(|| {
        MeshError::Option(format!(
            "node {node}: the document has {} extension nodes",
            doc.nodes.len()
        ))
    })
}

/// The stored `mesh_verts`/`mesh_faces` of `doc.nodes[node]`; [`MeshError::NoMesh`] when absent.
pub fn stored_mesh(doc: &Document, node: usize) -> Result<TriMesh, MeshError> {
    let n = node_ref(doc, node)?;
    match &n.asset.mesh {
        Some(m) if !m.faces.is_empty() => TriMesh::from_stored(m),
        _ => Err(MeshError::NoMesh),
    }
}

/// Writes `mesh` (belonging to `doc.nodes[node]`) to `out`, by extension:
/// - `.obj` / `.ply`: the mesh alone, in the `up` frame (default: the asset frame, Z-up);
/// - `.glb` / `.gltf`: the whole document, `mesh` attached as a primitive to that node
///   (SEMANTICS.md section 2 frame; `up` must be absent or `y`). What the node's extension
///   stores is written as `doc` holds it: call [`store_mesh`] first to put `mesh` there too.
pub fn write_output(
    doc: &Document,
    node: usize,
    mesh: &TriMesh,
    out: &Path,
    up: Option<Up>,
) -> Result<MeshFormat, MeshError> {
    let format = MeshFormat::from_path(out)?;
    let io_err = |source| MeshError::Io {
        path: out.display().to_string(),
        source,
    };
    match format {
        MeshFormat::Obj | MeshFormat::Ply => export_path(mesh, up.unwrap_or_default(), out)?,
        MeshFormat::Glb | MeshFormat::Gltf => {
            if up == Some(Up::Z) {
                return Err(MeshError::Option(format!(
                    "{}: glTF is Y-up (SEMANTICS.md section 2); --up z applies to .obj and .ply only",
                    out.display()
                )));
            }
            let index = node_ref(doc, node)?.node_index;
            // The format crate's .gltf JSON: extension payloads encoded, a source BIN chunk
            // (if any) embedded as buffers[0]'s data URI, so attaching ours is safe.
            let json = doc.to_gltf_bytes()?;
            let root: Value =
                serde_json::from_slice(&json).map_err(|e| MeshError::Gltf(e.to_string()))?;
            let bytes = match format {
                MeshFormat::Glb => export_glb(&root, index, mesh)?,
                _ => export_gltf(&root, index, mesh)?,
            };
            std::fs::write(out, bytes).map_err(io_err)?;
        }
    }
    Ok(format)
}

/// Puts `mesh` into the asset's `mesh_verts` (f16) / `mesh_faces` (i32), or removes the mesh
/// fields when it is empty. Fails when it exceeds the default reader [`Limits`], since the
/// file would not load again.
pub fn store_mesh(doc: &mut Document, node: usize, mesh: &TriMesh) -> Result<(), MeshError> {
    node_ref(doc, node)?;
    let limits = Limits::default();
    if mesh.vertex_count() as u64 > limits.max_mesh_vertices
        || mesh.face_count() as u64 > limits.max_mesh_faces
    {
        return Err(MeshError::TooLarge(format!(
            "{} vertices and {} faces exceed the reader limits ({} / {}); use a lower resolution or --target-faces",
            mesh.vertex_count(),
            mesh.face_count(),
            limits.max_mesh_vertices,
            limits.max_mesh_faces
        )));
    }
    let stored = if mesh.face_count() == 0 {
        None
    } else {
        Some(mesh.to_stored()?)
    };
    doc.nodes[node].asset.mesh = stored;
    Ok(())
}

/// Reconstructs the surface of `doc.nodes[node]` on `backend` under `conventions` and stores
/// it in the node's asset ([`store_mesh`]). Returns the mesh for export or reporting.
pub fn reconstruct_node<B: Backend>(
    backend: &B,
    doc: &mut Document,
    node: usize,
    conventions: &Conventions,
    options: &ReconstructOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<TriMesh, MeshError> {
    let asset = &node_ref(doc, node)?.asset;
    let model = Model::new(asset, conventions)?;
    let prepared = backend.prepare(&model)?;
    let mesh = reconstruct(backend, &prepared, &model, options, progress)?;
    drop(prepared);
    store_mesh(doc, node, &mesh)?;
    Ok(mesh)
}
