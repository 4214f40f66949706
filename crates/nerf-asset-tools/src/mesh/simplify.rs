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
