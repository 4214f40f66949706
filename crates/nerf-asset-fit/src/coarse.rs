//! The coarse mesh a fitted asset carries (`mesh_verts` / `mesh_faces`, SEMANTICS.md section
//! 12): the input mesh in the asset frame, welded at the f16 positions it is stored at (glTF
//! splits vertices at UV seams; welding rejoins them so the simplifier sees one surface), then
//! simplified with the tools' meshoptimizer simplifier (the one `nerf-asset mesh` uses) to at
//! most [`MAX_FACES`] triangles. Collapses only move to existing vertices, so every coarse
//! vertex is an input vertex, on the surface.

use glam::Vec3;
use nerf_asset_tools::mesh::simplify::simplify_at_most;
use nerf_asset_tools::mesh::{MeshError, TriMesh};

/// The most triangles a fitted asset's coarse mesh has.
pub const MAX_FACES: usize = 10_000;

/// The stored coarse mesh of `positions` / `faces` (faces with an index out of range are
/// skipped: the mesh reader has refused such meshes already), at most `max_faces` triangles.
pub fn coarse_mesh(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    max_faces: usize,
) -> Result<nerf_asset_format::Mesh, MeshError> {
    let mut mesh = TriMesh {
        positions: positions.iter().map(|p| p.to_array()).collect(),
        faces: faces
            .iter()
            .copied()
            .filter(|f| f.iter().all(|&v| (v as usize) < positions.len()))
            .collect(),
    };
    mesh.quantize_f16();
    mesh.weld();
    simplify_at_most(&mesh, max_faces)?.to_stored()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::checker_sphere;

    fn vertex(m: &nerf_asset_format::Mesh, i: i32) -> Vec3 {
        let v = &m.verts[i as usize * 3..i as usize * 3 + 3];
        Vec3::new(v[0].to_f32(), v[1].to_f32(), v[2].to_f32())
    }

    #[test]
    fn a_dense_sphere_is_bounded_and_its_vertices_stay_on_it() {
        let m = checker_sphere(0.5, 64, 128);
        let positions: Vec<Vec3> = m.positions.iter().map(|&p| Vec3::from(p)).collect();
        let tris: Vec<[u32; 3]> = m.indices.chunks(3).map(|t| [t[0], t[1], t[2]]).collect();
        assert!(tris.len() > 10_000, "{}", tris.len());
        let outward = |t: [Vec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).dot(t[0] + t[1] + t[2]) > 0.0;
        let input_outward = outward(tris[tris.len() / 2].map(|i| positions[i as usize]));
        let c = coarse_mesh(&positions, &tris, 2000).unwrap();
        let faces = c.faces.len() / 3;
        assert!((200..=2000).contains(&faces), "{faces} faces");
        for i in 0..(c.verts.len() / 3) as i32 {
            let p = vertex(&c, i);
            // f16 keeps 11 bits: 0.5 within 2.5e-4.
            assert!((p.length() - 0.5).abs() < 1e-3, "{p} off the sphere");
        }
        for f in c.faces.chunks(3) {
            assert!(f
                .iter()
                .all(|&i| i >= 0 && (i as usize) < c.verts.len() / 3));
            assert!(f[0] != f[1] && f[1] != f[2] && f[0] != f[2]);
            // Orientation kept: the face normals point the way the input's do.
            let t = [vertex(&c, f[0]), vertex(&c, f[1]), vertex(&c, f[2])];
            assert_eq!(outward(t), input_outward, "{f:?} flipped");
        }
        // Deterministic.
        assert_eq!(c, coarse_mesh(&positions, &tris, 2000).unwrap());
    }

    #[test]
    fn a_small_mesh_is_kept_and_the_field_is_f16_and_i32() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        let f = [[0, 1, 2], [0, 2, 3], [1, 1, 2], [0, 1, 9]];
        let c = coarse_mesh(&p, &f, 100).unwrap();
        assert_eq!(c.faces, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(c.verts.len(), 12);
        assert_eq!(c.verts[3].to_f32(), 1.0);
    }
}
