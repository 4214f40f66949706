//! `validate_slice` on arbitrary bytes: must never panic, must agree with the loader (a file
//! loads exactly when the report has no error), and every problem is one lower-case line.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nerf_asset_format::{validate_asset, validate_slice, Document};

fuzz_target!(|data: &[u8]| {
    let limits = nerf_asset_fuzz::small_limits();
    let (report, _) = validate_slice(data, &limits);
    for p in &report.problems {
        assert!(!p.message.is_empty() && !p.message.contains('\n'), "{p}");
        assert_eq!(p.severity, p.code.severity(), "{p}");
    }
    match Document::from_slice(data, &limits) {
        Ok(loaded) => {
            assert!(!report.has_errors(), "loaded, but validate says {report:?}");
            // The typed validator agrees with the reader on what loaded.
            for node in &loaded.document.nodes {
                let r = validate_asset(&node.asset, node.node_index);
                assert!(!r.has_errors(), "validate_asset after load: {r:?}");
            }
        }
        Err(e) => assert!(report.has_errors(), "load failed ({e}) without an error"),
    }
});
