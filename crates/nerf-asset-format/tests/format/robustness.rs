//! Mutated, truncated and type-confused input never panics and always explains itself.

use nerf_asset_format::{validate_slice, Document, Limits};
use nerf_asset_testkit::example::{example_asset, ExampleShape};
use proptest::prelude::*;
use serde_json::{json, Value};
use std::sync::OnceLock;

fn valid() -> &'static (Vec<u8>, Vec<u8>) {
    static V: OnceLock<(Vec<u8>, Vec<u8>)> = OnceLock::new();
    V.get_or_init(|| {
        let mut s = ExampleShape::small();
        s.table_size = 8;
        let doc = Document::from_asset(example_asset(&s, 9, true));
        (doc.to_gltf_bytes().unwrap(), doc.to_glb_bytes().unwrap())
    })
}

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let (report, _) = validate_slice(bytes, &Limits::default());
    match Document::from_slice(bytes, &Limits::default()) {
        Ok(_) => prop_assert!(!report.has_errors()),
        Err(e) => {
            prop_assert!(report.has_errors());
            let line = e.to_string();
            prop_assert!(!line.is_empty() && !line.contains('\n'));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn truncated_bytes_never_panic(glb in any::<bool>(), cut in any::<prop::sample::Index>()) {
        let b = if glb { &valid().1 } else { &valid().0 };
        check(&b[..cut.index(b.len())])?;
    }

    #[test]
    fn mutated_bytes_never_panic(
        glb in any::<bool>(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        let mut b = if glb { valid().1.clone() } else { valid().0.clone() };
        for (i, byte) in edits {
            let i = i.index(b.len());
            b[i] = byte;
        }
        check(&b)?;
    }

    #[test]
    fn type_confused_keys_never_panic(
        key in any::<prop::sample::Index>(),
        value in prop::sample::select(vec![
            json!(null), json!(true), json!(-1), json!(0), json!(1e300), json!(2.5), json!("x"),
            json!(""), json!([]), json!([1]), json!([0, 0, 0]), json!([-1, 2, 3]),
            json!([4294967296u64, 1, 1]), json!({}), json!("data:application/octet-stream;base64,"),
            json!([[1]]), json!(65), json!([1e20, 1, 1]),
        ]),
    ) {
        let mut v: Value = serde_json::from_slice(&valid().0).unwrap();
        let e = v["nodes"][0]["extensions"]["ADOBE_nerf_asset"].as_object_mut().unwrap();
        let keys: Vec<String> = e.keys().cloned().collect();
        let k = &keys[key.index(keys.len())];
        e.insert(k.clone(), value);
        check(&serde_json::to_vec(&v).unwrap())?;
    }
}
