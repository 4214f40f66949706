//! Topology of a triangle mesh: edge sharing, components, Euler characteristic. Used by the
//! tests (closed sphere: one component, every edge in exactly 2 faces, V - E + F = 2) and by
//! the CLI to report what a reconstruction produced.

use std::collections::HashMap;

use super::tri::TriMesh;

/// Counts describing a mesh's topology.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Topology {
    pub vertices: usize,
    pub faces: usize,
    /// Distinct undirected edges.
    pub edges: usize,
    /// Edges used by exactly one face (holes).
    pub boundary_edges: usize,
    /// Edges used by more than two faces.
    pub nonmanifold_edges: usize,
    /// Edges used twice in the same direction (inconsistent orientation).
    pub misoriented_edges: usize,
    /// Face-connected components (vertices no face uses do not count).
    pub components: usize,
    /// `V - E + F` over the vertices faces use.
    pub euler: i64,
}

impl Topology {
    /// Every edge in exactly two faces with opposite directions: a closed, oriented 2-manifold
    /// along edges.
    pub fn is_closed_manifold(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.misoriented_edges == 0
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[parent[i as usize] as usize];
        parent[i as usize] = p;
        i = p;
    }
    i
}

/// Computes [`Topology`] of `mesh` (indices must be in range, as [`TriMesh`] guarantees).
pub fn topology(mesh: &TriMesh) -> Topology {
    // Per undirected edge: (uses as a -> b with a < b, uses as b -> a).
    let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::with_capacity(mesh.faces.len() * 2);
    let mut parent: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    let mut used = vec![false; mesh.positions.len()];
    for tri in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            used[a as usize] = true;
            let e = edges.entry((a.min(b), a.max(b))).or_default();
            if a < b {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        }
    }
    let vertices = used.iter().filter(|&&u| u).count();
    let components = (0..mesh.positions.len() as u32)
        .filter(|&i| used[i as usize] && find(&mut parent, i) == i)
        .count();
    let (mut boundary_edges, mut nonmanifold_edges, mut misoriented_edges) = (0, 0, 0);
    for &(fwd, back) in edges.values() {
        match fwd + back {
            1 => boundary_edges += 1,
            2 if fwd != 1 => misoriented_edges += 1,
            2 => {}
            _ => nonmanifold_edges += 1,
        }
    }
    Topology {
        vertices,
        faces: mesh.faces.len(),
        edges: edges.len(),
        boundary_edges,
        nonmanifold_edges,
        misoriented_edges,
        components,
        euler: vertices as i64 - edges.len() as i64 + mesh.faces.len() as i64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_and_open_triangle() {
        let tetra = TriMesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let t = topology(&tetra);
        assert_eq!((t.vertices, t.edges, t.faces, t.euler), (4, 6, 4, 2));
        assert_eq!(t.components, 1);
        assert!(t.is_closed_manifold());

        let mut flipped = tetra.clone();
        flipped.faces[0] = [0, 1, 2];
        let t = topology(&flipped);
        assert_eq!(t.misoriented_edges, 3);
        assert!(!t.is_closed_manifold());

        let mut open = tetra;
        open.faces.pop();
        let t = topology(&open);
        assert_eq!(t.boundary_edges, 3);
        assert_eq!(t.euler, 1);
    }
}
