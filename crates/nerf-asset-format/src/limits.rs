//! Resource limits checked against every shape of a file before anything is decoded.
//!
//! SEMANTICS.md section 1. Exceeding one is reported as [`crate::Code::LimitExceeded`],
//! a kind distinct from malformed input, so a caller can raise a limit and retry.

use serde::{Deserialize, Serialize};

/// Upper bounds on what one file may make the reader allocate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Limits {
    /// Hash-grid values `L * T * F` per asset (default 2^28).
    pub max_hash_values: u64,
    /// Voxels per density or distance grid (default 2^30).
    pub max_grid_voxels: u64,
    /// Mesh vertices per asset (default 2^24).
    pub max_mesh_vertices: u64,
    /// Mesh faces per asset (default 2^24).
    pub max_mesh_faces: u64,
    /// Total decoded bytes over every field of every node, counted in stored element sizes
    /// (f16 = 2 bytes, u8 = 1, f32/i32 = 4). Default 4 GiB.
    pub max_total_bytes: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_hash_values: 1 << 28,
            max_grid_voxels: 1 << 30,
            max_mesh_vertices: 1 << 24,
            max_mesh_faces: 1 << 24,
            max_total_bytes: 4 << 30,
        }
    }
}

impl Limits {
    /// No limits at all (for trusted input only).
    pub fn unlimited() -> Self {
        Limits {
            max_hash_values: u64::MAX,
            max_grid_voxels: u64::MAX,
            max_mesh_vertices: u64::MAX,
            max_mesh_faces: u64::MAX,
            max_total_bytes: u64::MAX,
        }
    }
}
