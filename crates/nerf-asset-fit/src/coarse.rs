//! The coarse mesh a fitted asset carries (`mesh_verts` / `mesh_faces`, SEMANTICS.md section
//! 12): the input mesh simplified by vertex clustering, in the asset frame.
//!
//! Vertex clustering (Rossignac-Borrel): the bounds are cut into a cubic lattice, every cell's
//! vertices merge into one, triangles that collapse are dropped, duplicates kept once. Each
//! cell's representative is the input vertex nearest the cell's mean, so every coarse vertex
//! lies on the input surface. The lattice is coarsened until the triangle count is at most the
//! bound. Deterministic: clusters are numbered in vertex order (no hash iteration order
//! reaches the output).

use std::collections::{HashMap, HashSet};

use glam::Vec3;
use half::f16;

/// The most triangles a fitted asset's coarse mesh has.
pub const MAX_FACES: usize = 10_000;

/// A triangle mesh: positions and index triples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The format's field: f16 positions, i32 indices.
    pub fn to_field(&self) -> nerf_asset_format::Mesh {
        nerf_asset_format::Mesh {
            verts: self
                .positions
                .iter()
                .flat_map(|p| p.to_array())
                .map(f16::from_f32)
                .collect(),
            faces: self.faces.iter().flatten().map(|&i| i as i32).collect(),
        }
    }
}

/// Merges vertices by `key` (a cluster id per vertex, or None to keep a vertex apart); keeps
/// the non-degenerate, distinct faces and the vertices they use, in order of first use.
fn collapse(positions: &[Vec3], faces: &[[u32; 3]], cluster_of: &[u32], rep: &[u32]) -> TriMesh {
    let mut seen = HashSet::new();
    let mut index: HashMap<u32, u32> = HashMap::new();
    let mut out = TriMesh::default();
    for f in faces {
        let c = f.map(|v| cluster_of[v as usize]);
        if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
            continue;
        }
        let mut key = c;
        key.sort_unstable();
        if !seen.insert(key) {
            continue;
        }
        let tri = c.map(|k| {
            *index.entry(k).or_insert_with(|| {
                out.positions.push(positions[rep[k as usize] as usize]);
                (out.positions.len() - 1) as u32
            })
        });
        out.faces.push(tri);
    }
    out
}

/// Clusters on a lattice of `n` cells along the largest extent.
fn cluster(positions: &[Vec3], faces: &[[u32; 3]], lo: Vec3, extent: f32, n: u32) -> TriMesh {
    let cell = extent / n as f32;
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut cluster_of = Vec::with_capacity(positions.len());
    let mut sums: Vec<(Vec3, u32)> = Vec::new();
    for p in positions {
        let c = ((*p - lo) / cell)
            .floor()
            .max(Vec3::ZERO)
            .as_uvec3()
            .min(glam::UVec3::splat(n));
        let id = *ids.entry(c.to_array()).or_insert_with(|| {
            sums.push((Vec3::ZERO, 0));
            (sums.len() - 1) as u32
        });
        sums[id as usize].0 += *p;
        sums[id as usize].1 += 1;
        cluster_of.push(id);
    }
    let means: Vec<Vec3> = sums.iter().map(|(s, k)| *s / *k as f32).collect();
    let mut rep = vec![u32::MAX; sums.len()];
    let mut best = vec![f32::INFINITY; sums.len()];
    for (v, (&c, p)) in cluster_of.iter().zip(positions).enumerate() {
        let d = p.distance_squared(means[c as usize]);
        if d < best[c as usize] {
            best[c as usize] = d;
            rep[c as usize] = v as u32;
        }
    }
    collapse(positions, faces, &cluster_of, &rep)
}

/// `positions` / `faces` with at most `max_faces` triangles: unchanged (unused vertices
/// dropped, duplicate faces kept once) when already small enough, else vertex-clustered.
pub fn simplify(positions: &[Vec3], faces: &[[u32; 3]], max_faces: usize) -> TriMesh {
    let faces: Vec<[u32; 3]> = faces
        .iter()
        .copied()
        .filter(|f| f.iter().all(|&v| (v as usize) < positions.len()))
        .collect();
    let identity: Vec<u32> = (0..positions.len() as u32).collect();
    let exact = collapse(positions, &faces, &identity, &identity);
    if exact.faces.len() <= max_faces {
        return exact;
    }
    let (lo, hi) = positions
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), p| {
            (a.min(*p), b.max(*p))
        });
    let extent = (hi - lo).max_element().max(f32::MIN_POSITIVE);
    // A closed surface on an n^3 lattice keeps about 4 n^2 triangles: start there and
    // coarsen by a fifth until under the bound.
    let mut n = ((max_faces as f32 / 4.0).sqrt().ceil() as u32).max(2);
    loop {
        let m = cluster(positions, &faces, lo, extent, n);
        if m.faces.len() <= max_faces || n <= 1 {
            return m;
        }
        n = (n * 4 / 5).min(n - 1).max(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::checker_sphere;

    #[test]
    fn a_dense_sphere_is_bounded_and_its_vertices_stay_on_it() {
        let m = checker_sphere(0.5, 64, 128);
        let positions: Vec<Vec3> = m.positions.iter().map(|&p| Vec3::from(p)).collect();
        let tris: Vec<[u32; 3]> = m.indices.chunks(3).map(|t| [t[0], t[1], t[2]]).collect();
        assert!(tris.len() > 10_000, "{}", tris.len());
        let sign = |f: [u32; 3], p: &[Vec3]| {
            let [a, b, d] = f.map(|i| p[i as usize]);
            (b - a).cross(d - a).dot(a + b + d) > 0.0
        };
        let outward = sign(tris[tris.len() / 2], &positions);
        let c = simplify(&positions, &tris, 2000);
        assert!(
            (200..=2000).contains(&c.faces.len()),
            "{} faces",
            c.faces.len()
        );
        for p in &c.positions {
            assert!((p.length() - 0.5).abs() < 1e-3, "{p} off the sphere");
        }
        for f in &c.faces {
            assert!(f.iter().all(|&i| (i as usize) < c.positions.len()));
            assert!(f[0] != f[1] && f[1] != f[2] && f[0] != f[2]);
            // Orientation kept: the face normals point the way the input's do.
            assert_eq!(sign(*f, &c.positions), outward, "{f:?} flipped");
        }
        // Deterministic.
        assert_eq!(c, simplify(&positions, &tris, 2000));
    }

    #[test]
    fn a_small_mesh_is_kept_and_the_field_is_f16_and_i32() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        let f = [[0, 1, 2], [0, 1, 2], [0, 2, 3], [1, 1, 2], [0, 1, 9]];
        let c = simplify(&p, &f, 100);
        assert_eq!(c.faces, vec![[0, 1, 2], [0, 2, 3]]);
        let field = c.to_field();
        assert_eq!(field.faces, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(field.verts.len(), 12);
        assert_eq!(field.verts[3].to_f32(), 1.0);
    }
}
