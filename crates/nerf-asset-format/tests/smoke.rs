//! Quick round trip through .gltf and .glb of small example assets.
use nerf_asset_format::example::{example_asset, ExampleShape};
use nerf_asset_format::{Document, Limits};

#[test]
fn small_round_trip() {
    for all in [false, true] {
        let a = example_asset(&ExampleShape::small(), 7, all);
        let doc = Document::from_asset(a.clone());
        for bytes in [doc.to_gltf_bytes().unwrap(), doc.to_glb_bytes().unwrap()] {
            let loaded = match Document::from_slice(&bytes, &Limits::default()) {
                Ok(l) => l,
                Err(e) => panic!("{e}\n{:#?}", e.report()),
            };
            assert_eq!(loaded.document.nodes.len(), 1);
            assert_eq!(loaded.document.nodes[0].asset, a);
            assert!(loaded.report.is_empty(), "{:?}", loaded.report);
        }
    }
}
