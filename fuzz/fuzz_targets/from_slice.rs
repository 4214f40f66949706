//! `Document::from_slice` on arbitrary bytes: must never panic, and an error always comes
//! with a report of at least one error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nerf_asset_format::{validate_slice, Document, Limits};

fuzz_target!(|data: &[u8]| {
    // Small limits keep each execution fast and bounded; the shapes checks are the same.
    let limits = Limits {
        max_hash_values: 1 << 16,
        max_grid_voxels: 1 << 16,
        max_mesh_vertices: 1 << 12,
        max_mesh_faces: 1 << 12,
        max_total_bytes: 1 << 22,
    };
    match Document::from_slice(data, &limits) {
        Ok(loaded) => {
            // Whatever loads can be written and read back.
            let bytes = loaded.document.to_gltf_bytes().expect("a loaded document writes");
            Document::from_slice(&bytes, &Limits::default()).expect("written bytes load");
        }
        Err(e) => {
            let (report, _) = validate_slice(data, &limits);
            assert!(report.has_errors(), "{e}");
        }
    }
});
