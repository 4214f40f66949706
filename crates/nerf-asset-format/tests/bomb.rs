//! Bounded memory on a gzip bomb: its own test binary, so the process's peak resident size
//! measures this test alone.

use nerf_asset_format::payload::{data_uri, gzip};
use nerf_asset_format::{Code, Document, Limits};
use nerf_asset_testkit::example::{example_asset, ExampleShape};

/// Peak resident set size of this process (VmHWM), in bytes.
fn peak_rss() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

#[test]
fn a_gzip_bomb_is_stopped_at_the_expected_size() {
    // 1 GiB of zeros as 64 concatenated members of 16 MiB each (16 KiB compressed apiece).
    let member = gzip(&vec![0u8; 16 << 20], 9);
    let bomb: Vec<u8> = member
        .iter()
        .copied()
        .cycle()
        .take(member.len() * 64)
        .collect();
    let asset = example_asset(&ExampleShape::small(), 1, false);
    let mut v: serde_json::Value =
        serde_json::from_slice(&Document::from_asset(asset).to_gltf_bytes().unwrap()).unwrap();
    v["nodes"][0]["extensions"]["ADOBE_nerf_asset"]["density"] = data_uri(&bomb).into();
    let bytes = serde_json::to_vec(&v).unwrap();
    drop((member, bomb, v));

    let before = peak_rss();
    let err = Document::from_slice(&bytes, &Limits::default()).unwrap_err();
    let grown = peak_rss().saturating_sub(before);
    let report = err.report().expect("a report");
    assert!(
        report.contains(
            Code::BadCompression,
            "nodes[0].extensions.ADOBE_nerf_asset.density"
        ),
        "{err}"
    );
    // Inflating all of it would take 1 GiB; the reader stops after 512 bytes.
    assert!(grown < 32 << 20, "peak resident size grew by {grown} bytes");
}
