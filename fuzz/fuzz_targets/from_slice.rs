//! `Document::from_slice` on arbitrary bytes: must never panic, and an error always comes
//! with a report of at least one error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nerf_asset_format::{validate_slice, Document, Limits};

fuzz_target!(|data: &[u8]| {
    let limits = nerf_asset_fuzz::small_limits();
    match Document::from_slice(data, &limits) {
        Ok(loaded) => {
            // Whatever loads can be written and read back.
            let bytes = loaded
                .document
                .to_gltf_bytes()
                .expect("a loaded document writes");
            Document::from_slice(&bytes, &Limits::default()).expect("written bytes load");
        }
        Err(e) => {
            let (report, _) = validate_slice(data, &limits);
            assert!(report.has_errors(), "{e}");
        }
    }
});
