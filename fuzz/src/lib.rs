//! Shared by the fuzz targets.

use nerf_asset_format::Limits;

/// Small limits keep each execution fast and bounded; the shape checks are the same code.
pub fn small_limits() -> Limits {
    Limits {
        max_hash_values: 1 << 16,
        max_grid_voxels: 1 << 16,
        max_mesh_vertices: 1 << 12,
        max_mesh_faces: 1 << 12,
        max_total_bytes: 1 << 22,
    }
}
