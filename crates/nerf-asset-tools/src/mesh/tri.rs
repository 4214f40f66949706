//! The working triangle mesh (f32 positions, u32 faces) and its conversion to and from the
//! stored `mesh_verts` (f16) / `mesh_faces` (i32) fields.
//!
//! f16 conversion: `half::f16::from_f32` rounds to nearest (ties to even), a relative error of
//! at most 2^-11 (0.00024 at radius 0.5, far below one reconstruction cell at any resolution
//! up to 1024 over a unit bbox). Coordinates beyond the f16 range (|x| > 65504) would become
//! infinite: that is an error, not a silent clamp. Decoding f16 -> f32 is exact.

use std::collections::HashMap;

use half::f16;
use nerf_asset_format::Mesh;

use super::MeshError;

/// A triangle mesh in the asset frame. Faces are counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriMesh {
    pub positions: Vec<[f32; 3]>,
    pub faces: Vec<[u32; 3]>,
}

impl TriMesh {
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// Reads a stored mesh, checking what the writers below rely on: whole triples, finite
    /// vertices and every index in `[0, N)`. The format crate's validation reports the same
    /// problems with JSON paths; this check keeps export safe on a mesh built in memory.
    pub fn from_stored(mesh: &Mesh) -> Result<TriMesh, MeshError> {
        if !mesh.verts.len().is_multiple_of(3) {
            return Err(MeshError::Malformed(format!(
                "mesh_verts: length {} is not a multiple of 3",
                mesh.verts.len()
            )));
        }
        if !mesh.faces.len().is_multiple_of(3) {
            return Err(MeshError::Malformed(format!(
                "mesh_faces: length {} is not a multiple of 3",
                mesh.faces.len()
            )));
        }
        let n = mesh.verts.len() / 3;
        let mut positions = Vec::with_capacity(n);
        for (i, v) in mesh.verts.chunks_exact(3).enumerate() {
            let p = [v[0].to_f32(), v[1].to_f32(), v[2].to_f32()];
            if p.iter().any(|c| !c.is_finite()) {
                return Err(MeshError::Malformed(format!(
                    "mesh_verts[{i}]: non-finite vertex {p:?}"
                )));
            }
            positions.push(p);
        }
        let mut faces = Vec::with_capacity(mesh.faces.len() / 3);
        for (f, tri) in mesh.faces.chunks_exact(3).enumerate() {
            let mut out = [0u32; 3];
            for (o, &i) in out.iter_mut().zip(tri) {
                if i < 0 || i as usize >= n {
                    return Err(MeshError::Malformed(format!(
                        "mesh_faces[{f}]: index {i} outside [0, {n})"
                    )));
                }
                *o = i as u32;
            }
            faces.push(out);
        }
        Ok(TriMesh { positions, faces })
    }

    /// Converts to the stored form: f16 vertices (rounded to nearest), i32 faces.
    pub fn to_stored(&self) -> Result<Mesh, MeshError> {
        if self.positions.len() > i32::MAX as usize {
            return Err(MeshError::TooLarge(format!(
                "{} vertices do not fit i32 indices",
                self.positions.len()
            )));
        }
        let mut verts = Vec::with_capacity(self.positions.len() * 3);
        for (i, p) in self.positions.iter().enumerate() {
            for &c in p {
                let h = f16::from_f32(c);
                if !h.is_finite() {
                    return Err(MeshError::Malformed(format!(
                        "vertex {i}: coordinate {c} is outside the f16 range"
                    )));
                }
                verts.push(h);
            }
        }
        let n = self.positions.len() as u32;
        let mut faces = Vec::with_capacity(self.faces.len() * 3);
        for (f, tri) in self.faces.iter().enumerate() {
            for &i in tri {
                if i >= n {
                    return Err(MeshError::Malformed(format!(
                        "face {f}: index {i} outside [0, {n})"
                    )));
                }
                faces.push(i as i32);
            }
        }
        Ok(Mesh { verts, faces })
    }

    /// Rounds every coordinate to f16 and back, so that welding sees what will be stored.
    pub fn quantize_f16(&mut self) {
        for p in &mut self.positions {
            for c in p.iter_mut() {
                *c = f16::from_f32(*c).to_f32();
            }
        }
    }

    /// Welds vertices with bit-identical positions, drops faces that became degenerate (two
    /// equal indices) and vertices no face uses. Vertex order follows first use by a face, so
    /// the result is deterministic.
    pub fn weld(&mut self) {
        let key = |p: &[f32; 3]| p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
        let mut canonical: HashMap<[u32; 3], u32> = HashMap::with_capacity(self.positions.len());
        let mut remap_old = vec![u32::MAX; self.positions.len()];
        let mut positions = Vec::with_capacity(self.positions.len());
        let mut faces = Vec::with_capacity(self.faces.len());
        for tri in &self.faces {
            let mut out = [0u32; 3];
            for (o, &i) in out.iter_mut().zip(tri) {
                let i = i as usize;
                if remap_old[i] == u32::MAX {
                    let p = self.positions[i];
                    remap_old[i] = *canonical.entry(key(&p)).or_insert_with(|| {
                        positions.push(p);
                        positions.len() as u32 - 1
                    });
                }
                *o = remap_old[i];
            }
            if out[0] != out[1] && out[1] != out[2] && out[0] != out[2] {
                faces.push(out);
            }
        }
        // A face dropped as degenerate may have been the only user of a vertex: compact again.
        let mut used = vec![u32::MAX; positions.len()];
        let mut compact = Vec::with_capacity(positions.len());
        for tri in &mut faces {
            for i in tri.iter_mut() {
                let u = &mut used[*i as usize];
                if *u == u32::MAX {
                    compact.push(positions[*i as usize]);
                    *u = compact.len() as u32 - 1;
                }
                *i = *u;
            }
        }
        self.positions = compact;
        self.faces = faces;
    }

    /// Axis-aligned bounds `(min, max)`; `None` for a mesh without vertices.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(mut lo, mut hi), p| {
                    for a in 0..3 {
                        lo[a] = lo[a].min(p[a]);
                        hi[a] = hi[a].max(p[a]);
                    }
                    (lo, hi)
                }),
        )
    }

    /// Signed volume (positive when faces are counter-clockwise seen from outside).
    pub fn signed_volume(&self) -> f64 {
        self.faces
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize].map(f64::from));
                let cross = [
                    b[1] * c[2] - b[2] * c[1],
                    b[2] * c[0] - b[0] * c[2],
                    b[0] * c[1] - b[1] * c[0],
                ];
                (a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]) / 6.0
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> TriMesh {
        TriMesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn stored_round_trip_is_lossless_for_f16_values() {
        let mut m = tetra();
        m.positions[1] = [0.1, -0.3, 0.7];
        m.quantize_f16();
        let back = TriMesh::from_stored(&m.to_stored().unwrap()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn malformed_stored_meshes_are_errors() {
        let good = tetra().to_stored().unwrap();
        let mut odd = good.clone();
        odd.verts.pop();
        assert!(TriMesh::from_stored(&odd)
            .unwrap_err()
            .to_string()
            .contains("mesh_verts"));
        let mut neg = good.clone();
        neg.faces[4] = -1;
        assert!(TriMesh::from_stored(&neg)
            .unwrap_err()
            .to_string()
            .contains("index -1"));
        let mut big = good.clone();
        big.faces[0] = 4;
        assert!(TriMesh::from_stored(&big).is_err());
        let mut short = good;
        short.faces.pop();
        assert!(TriMesh::from_stored(&short).is_err());
    }

    #[test]
    fn weld_merges_duplicates_and_drops_degenerate_faces() {
        // The tetrahedron as a triangle soup (12 vertices) plus one face that collapses.
        let t = tetra();
        let mut soup = TriMesh::default();
        for f in &t.faces {
            let base = soup.positions.len() as u32;
            soup.positions
                .extend(f.iter().map(|&i| t.positions[i as usize]));
            soup.faces.push([base, base + 1, base + 2]);
        }
        soup.positions.push([0.0, 0.0, 0.0]);
        soup.positions.push([5.0, 5.0, 5.0]);
        let n = soup.positions.len() as u32;
        soup.faces.push([0, n - 2, n - 1]);
        soup.positions.push([-0.0, 0.0, 0.0]);
        soup.weld();
        assert_eq!(soup.vertex_count(), 4);
        assert_eq!(soup.face_count(), 4);
        assert!((soup.signed_volume() - t.signed_volume()).abs() < 1e-12);
        assert!(t.signed_volume() > 0.0);
    }
}
