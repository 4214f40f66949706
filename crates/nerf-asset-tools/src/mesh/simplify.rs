//! Simplification to a target face count with meshoptimizer's edge-collapse simplifier
//! (`meshopt` crate): quadric error metric, collapses only, no new vertex positions (so the
//! f16-rounded positions stay exact), and it refuses collapses that would flip triangles or
//! change the topology of a closed manifold.

use super::tri::TriMesh;
use super::MeshError;

/// Returns `mesh` reduced to at most `target_faces` faces where meshoptimizer can get there
/// without breaking topology (it stops early otherwise); unused vertices are dropped.
pub fn simplify(mesh: &TriMesh, target_faces: usize) -> Result<TriMesh, MeshError> {
    if mesh.face_count() <= target_faces {
        return Ok(mesh.clone());
    }
    let indices: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    let bytes: &[u8] = bytemuck::cast_slice(&mesh.positions);
    let adapter = meshopt::VertexDataAdapter::new(bytes, std::mem::size_of::<[f32; 3]>(), 0)
        .map_err(|e| MeshError::Simplify(e.to_string()))?;
    // An error bound of 1 (relative to the mesh extent) lets the face count decide.
    let out = meshopt::simplify(
        &indices,
        &adapter,
        target_faces * 3,
        1.0,
        meshopt::SimplifyOptions::None,
        None,
    );
    let mut result = TriMesh {
        positions: mesh.positions.clone(),
        faces: out.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    };
    // Welding also compacts away the vertices the collapses left unused.
    result.weld();
    Ok(result)
}

/// Returns `mesh` with at most `max_faces` faces, always: [`simplify`] first (topology kept),
/// then, where that stops above the bound (borders, seams, thin parts), meshoptimizer's sloppy
/// simplifier, which clusters vertices on a grid and reaches any count at the price of the
/// topology. For a coarse mesh that must fit a budget (a fitted asset's proxy), not for export.
pub fn simplify_at_most(mesh: &TriMesh, max_faces: usize) -> Result<TriMesh, MeshError> {
    let simplified = simplify(mesh, max_faces)?;
    if simplified.face_count() <= max_faces {
        return Ok(simplified);
    }
    let indices: Vec<u32> = simplified.faces.iter().flatten().copied().collect();
    let bytes: &[u8] = bytemuck::cast_slice(&simplified.positions);
    let adapter = meshopt::VertexDataAdapter::new(bytes, std::mem::size_of::<[f32; 3]>(), 0)
        .map_err(|e| MeshError::Simplify(e.to_string()))?;
    let out = meshopt::simplify_sloppy(&indices, &adapter, max_faces * 3, 1.0, None);
    let mut result = TriMesh {
        positions: simplified.positions.clone(),
        faces: out.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    };
    result.weld();
    // The sloppy target is a goal, not a promise: drop the excess (never seen in the tests).
    result.faces.truncate(max_faces);
    result.weld();
    Ok(result)
}
