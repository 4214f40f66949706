//! The reference exporter's full shapes (8 x 524288 x 4, 512^3 density, 128^3 distance)
//! round-trip through .gltf.

use nerf_asset_format::{Document, Limits};
use nerf_asset_testkit::example::{example_asset, ExampleShape};
use std::time::Instant;

#[test]
fn full_size_asset_round_trips() {
    let t = Instant::now();
    let a = example_asset(&ExampleShape::full(), 11, true);
    let made = t.elapsed();
    let doc = Document::from_asset(a);
    let bytes = doc.to_gltf_bytes().unwrap();
    let written = t.elapsed();
    let loaded = Document::from_slice(&bytes, &Limits::default()).unwrap();
    eprintln!(
        "full size: made {made:?}, written {:?} ({} MiB), loaded {:?}",
        written - made,
        bytes.len() >> 20,
        loaded.timings
    );
    assert!(loaded.document.nodes[0].asset == doc.nodes[0].asset);
}
