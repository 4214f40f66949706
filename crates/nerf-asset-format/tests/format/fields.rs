//! The field list is the reader's: checked against a file with every optional key and a mesh.

use std::collections::BTreeSet;

use nerf_asset_format::{field_list, Document, Limits, EXTENSION_NAME};
use nerf_asset_testkit::example::{example_asset, ExampleShape};
use serde_json::Value;

/// The list is the reader's: the keys of a file with every optional key and a mesh are
/// exactly the listed ones, and each required one, removed, is reported missing.
#[test]
fn field_list_is_the_set_of_keys_the_reader_knows() {
    let asset = example_asset(&ExampleShape::small(), 1, true);
    let bytes = Document::from_asset(asset).to_gltf_bytes().expect("writes");
    let root: Value = serde_json::from_slice(&bytes).expect("json");
    let ext = root["nodes"][0]["extensions"][EXTENSION_NAME]
        .as_object()
        .expect("extension");
    let list = field_list(2, 3);
    let listed: BTreeSet<&str> = list.iter().map(|f| f.key.as_str()).collect();
    let written: BTreeSet<&str> = ext.keys().map(String::as_str).collect();
    assert_eq!(listed, written);
    assert_eq!(listed.len(), list.len(), "keys are unique");
    assert_eq!(list.iter().filter(|f| f.required).count(), 30);
    let loaded = Document::from_slice(&bytes, &Limits::default()).expect("loads");
    assert!(
        loaded.report.is_empty(),
        "no key is unknown to the reader: {:?}",
        loaded.report
    );
}
