//! SEMANTICS.md section 14 comparisons. Each returns `Err(report)` naming the worst cases
//! (index, the caller's description of the input, both outputs, difference).

use nerf_asset_core::agreement::{self, PixelAgreement, PIXEL_FRACTION};
use nerf_asset_core::Image;

pub use nerf_asset_core::agreement::PIXEL_MEAN;

/// Section 14: encoded features `|diff| <= 1e-5 + 1e-5 |x|` (as `(abs, rel)`).
pub const ENCODE_TOL: (f32, f32) = (agreement::ENCODE.abs, agreement::ENCODE.rel);
/// Section 14: MLP outputs `|diff| <= 1e-4 + 1e-4 |x|`.
pub const MLP_TOL: (f32, f32) = (agreement::MLP.abs, agreement::MLP.rel);

/// How many worst cases a report lists.
const WORST: usize = 6;

/// `|a - b| <= abs + rel |a|` element-wise (`a` is the reference); `stride` groups elements
/// into items for `describe(item)`.
pub fn close(
    what: &str,
    a: &[f32],
    b: &[f32],
    (abs, rel): (f32, f32),
    stride: usize,
    describe: impl Fn(usize) -> String,
) -> Result<(), String> {
    if a.len() != b.len() {
        return Err(format!(
            "{what}: lengths differ: reference {} vs {}",
            a.len(),
            b.len()
        ));
    }
    let mut bad: Vec<(f32, usize)> = a
        .iter()
        .zip(b)
        .enumerate()
        .filter_map(|(i, (&x, &y))| {
            let d = (x - y).abs();
            let ok = d <= abs + rel * x.abs();
            (!ok || d.is_nan()).then_some((if d.is_nan() { f32::INFINITY } else { d }, i))
        })
        .collect();
    if bad.is_empty() {
        return Ok(());
    }
    bad.sort_by(|p, q| q.0.total_cmp(&p.0));
    let mut msg = format!(
        "{what}: {} of {} values outside |diff| <= {abs:e} + {rel:e}|x| (SEMANTICS.md 14); worst:\n",
        bad.len(),
        a.len()
    );
    for &(d, i) in bad.iter().take(WORST) {
        let item = i / stride.max(1);
        msg += &format!(
            "  item {item} [{}]: reference {} vs {} (diff {d:e}); input {}\n",
            i % stride.max(1),
            a[i],
            b[i],
            describe(item)
        );
    }
    Err(msg)
}

/// Exact equality of two sequences, reporting the first mismatches.
pub fn identical<T: PartialEq + std::fmt::Debug>(
    what: &str,
    a: &[T],
    b: &[T],
    describe: impl Fn(usize) -> String,
) -> Result<(), String> {
    if a.len() != b.len() {
        return Err(format!(
            "{what}: lengths differ: reference {} vs {}",
            a.len(),
            b.len()
        ));
    }
    let bad: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
    if bad.is_empty() {
        return Ok(());
    }
    let mut msg = format!("{what}: {} of {} differ; first:\n", bad.len(), a.len());
    for &i in bad.iter().take(WORST) {
        msg += &format!(
            "  item {i}: reference {:?} vs {:?}; input {}\n",
            a[i],
            b[i],
            describe(i)
        );
    }
    Err(msg)
}

/// Section 14 pixel agreement; on failure writes actual/expected/difference PNGs under
/// `target/test-output/` and names them in the report.
pub fn pixels_agree(case: &str, expected: &Image, actual: &Image) -> Result<(), String> {
    if (expected.width, expected.height) != (actual.width, actual.height) {
        return Err(format!("{case}: image sizes differ"));
    }
    let r = PixelAgreement::of(&expected.rgba, &actual.rgba, 4, 4);
    if r.passes() {
        return Ok(());
    }
    let (frac, mean, worst, at) = (r.fraction_within(), r.mean, r.worst, r.worst_pixel);
    let dir = write_images(case, expected, actual);
    let w = expected.width as usize;
    Err(format!(
        "{case}: {:.4}% of pixels within 2/255 (need 99.9%), mean |diff| {:.3}/255 (need <= 0.25/255); \
         worst pixel ({}, {}) diff {:.4}: reference {:?} vs {:?}; images in {dir}",
        frac * 100.0,
        mean * 255.0,
        at % w,
        at / w,
        worst,
        &expected.rgba[4 * at..4 * at + 4],
        &actual.rgba[4 * at..4 * at + 4],
    ))
}

fn to_png(img: &Image, f: impl Fn(usize) -> [f32; 3]) -> image::RgbImage {
    image::RgbImage::from_fn(img.width, img.height, |x, y| {
        let c = f((y * img.width + x) as usize);
        image::Rgb(c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
    })
}

/// Writes `<case>-expected.png`, `<case>-actual.png`, `<case>-difference.png` (x16).
pub fn write_images(case: &str, expected: &Image, actual: &Image) -> String {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/test-output");
    let _ = std::fs::create_dir_all(&dir);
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
    for (img, which) in [(expected, "expected"), (actual, "actual")] {
        let _ = to_png(img, |p| {
            [img.rgba[4 * p], img.rgba[4 * p + 1], img.rgba[4 * p + 2]]
        })
        .save(dir.join(format!("{name}-{which}.png")));
    }
    let _ = to_png(expected, |p| {
        [0, 1, 2].map(|c| (expected.rgba[4 * p + c] - actual.rgba[4 * p + c]).abs() * 16.0)
    })
    .save(dir.join(format!("{name}-difference.png")));
    dir.display().to_string()
}

/// Section 14 depth: where the reference's alpha (`sum w`) is at least 0.5, `|diff| <= 1e-3`
/// of the bbox diagonal on at least 99.9% of those pixels. Both images must carry depth or
/// neither.
pub const DEPTH_TOL_DIAGONAL: f32 = agreement::DEPTH_DIAGONAL;

pub fn depth_agree(
    case: &str,
    expected: &Image,
    actual: &Image,
    diagonal: f32,
) -> Result<(), String> {
    let (a, b) = match (&expected.depth, &actual.depth) {
        (None, None) => return Ok(()),
        (Some(a), Some(b)) if a.len() == b.len() => (a, b),
        _ => return Err(format!("{case}: one backend returned depth, the other not")),
    };
    let tol = DEPTH_TOL_DIAGONAL * diagonal;
    let hit: Vec<usize> = (0..a.len())
        .filter(|&p| expected.rgba[4 * p + 3] >= 0.5)
        .collect();
    let bad: Vec<usize> = hit
        .iter()
        .copied()
        // NaN differences count as bad.
        .filter(|&p| {
            !matches!(
                (a[p] - b[p]).abs().partial_cmp(&tol),
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            )
        })
        .collect();
    if (bad.len() as f64) <= (1.0 - PIXEL_FRACTION) * hit.len() as f64 {
        return Ok(());
    }
    let w = expected.width as usize;
    let worst = bad
        .iter()
        .copied()
        .max_by(|&p, &q| (a[p] - b[p]).abs().total_cmp(&(a[q] - b[q]).abs()))
        .unwrap_or(0);
    Err(format!(
        "{case}: depth differs by more than {tol:e} (1e-3 of the bbox diagonal) on {} of {} \
         pixels with alpha >= 0.5 (allowed 0.1%); worst ({}, {}): reference {} vs {}",
        bad.len(),
        hit.len(),
        worst % w,
        worst / w,
        a[worst],
        b[worst]
    ))
}

/// Section 14 render statistics: rays identical; steps, samples evaluated, distance jumps
/// and occupancy skips each within 0.1% of the reference's total. A tiny frame has totals
/// under 1000, where 0.1% is less than one: there a count may differ by one, the least a
/// single flipped step decision (a float position on a cell boundary) changes.
pub fn stats_agree(
    case: &str,
    a: &nerf_asset_core::RenderStats,
    b: &nerf_asset_core::RenderStats,
) -> Result<(), String> {
    if a.rays != b.rays {
        return Err(format!("{case}: ray counts differ: {a:?} vs {b:?}"));
    }
    for (what, x, y) in [
        ("steps", a.steps, b.steps),
        (
            "samples evaluated",
            a.samples_evaluated,
            b.samples_evaluated,
        ),
        ("distance jumps", a.skipped_distance, b.skipped_distance),
        ("occupancy skips", a.skipped_occupancy, b.skipped_occupancy),
    ] {
        let allowed = (x / 1000).max(1);
        if x.abs_diff(y) > allowed {
            return Err(format!(
                "{case}: render statistics: {what} {x} vs {y} (allowed +-{allowed}, 0.1%); \
                 reference {a:?} vs {b:?}"
            ));
        }
    }
    Ok(())
}

/// Fraction of pixels the render drew something on (alpha above 1/255): a frame of only
/// background agrees with any other such frame, so a case that is not about empty space
/// must show content.
pub fn content_fraction(img: &Image) -> f64 {
    let n = img.rgba.len() / 4;
    let drawn = (0..n)
        .filter(|&p| img.rgba[4 * p + 3] > 1.0 / 255.0)
        .count();
    drawn as f64 / n.max(1) as f64
}
