//! SEMANTICS.md section 14 comparisons for the suites. The checks are
//! `nerf_asset_tools::tolerance`'s, the ones `compare` reports with; each returns
//! `Err(report)` naming the worst cases (index, the caller's description of the input, both
//! outputs, difference). A failed pixel comparison also writes the images.

use nerf_asset_core::Image;
use nerf_asset_tools::images::{write_comparison, FloatImage};
use nerf_asset_tools::tolerance::check_pixels;
pub use nerf_asset_tools::tolerance::{close, identical, ENCODE_TOL, MLP_TOL};

/// Section 14 pixel agreement; on failure writes actual/expected/difference PNGs under
/// `target/test-output/` and names them in the report.
pub fn pixels_agree(case: &str, expected: &Image, actual: &Image) -> Result<(), String> {
    let check = check_pixels(expected, actual);
    check.report(case).map_err(|e| {
        if check.same_size() {
            format!("{e}; images in {}", write_images(case, expected, actual))
        } else {
            e
        }
    })
}

/// Writes `<case>-expected.png`, `<case>-actual.png` and `<case>-difference.png` (a heatmap,
/// white at 8/255) under `target/test-output/`; returns the directory, or why not.
pub fn write_images(case: &str, expected: &Image, actual: &Image) -> String {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/test-output");
    let name: String = case
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    match write_comparison(&dir, &name, rgba(actual), rgba(expected), 8.0 / 255.0) {
        Ok(_) => dir.display().to_string(),
        Err(e) => format!("(none written: {e})"),
    }
}

fn rgba(i: &Image) -> FloatImage<'_> {
    FloatImage {
        width: i.width,
        height: i.height,
        channels: 4,
        data: &i.rgba,
    }
}
