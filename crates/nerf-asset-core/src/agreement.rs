//! SEMANTICS.md section 14 as values: the tolerances two backends agree within, and the one
//! pixel check every image comparison uses (`nerf-asset compare`, the differential and
//! conformance suites, the viewer stage of `cargo xtask test`; the browser stage reads the
//! same numbers, generated into `web/gen/layout.js`).

/// `|diff| <= abs + rel |x|`, `x` the reference value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    pub abs: f32,
    pub rel: f32,
}

impl Tolerance {
    /// Whether `other` is within the tolerance of `reference` (a NaN on either side is not).
    pub fn holds(&self, reference: f32, other: f32) -> bool {
        (reference - other).abs() <= self.abs + self.rel * reference.abs()
    }
}

/// Encoded features: `|diff| <= 1e-5 + 1e-5 |x|`.
pub const ENCODE: Tolerance = Tolerance {
    abs: 1e-5,
    rel: 1e-5,
};
/// MLP outputs: `|diff| <= 1e-4 + 1e-4 |x|`.
pub const MLP: Tolerance = Tolerance {
    abs: 1e-4,
    rel: 1e-4,
};
/// Rendered pixels: a pixel agrees when every compared channel is within 2/255 ...
pub const PIXEL_STEPS: u8 = 2;
/// ... (the same as a fraction of full scale) ...
pub const PIXEL_TOLERANCE: f32 = PIXEL_STEPS as f32 / 255.0;
/// ... on at least 99.9% of the pixels ...
pub const PIXEL_FRACTION: f64 = 0.999;
/// ... and the mean |diff| over every compared channel is at most 0.25/255 ...
pub const PIXEL_MEAN: f64 = PIXEL_MEAN_STEPS / 255.0;
/// ... (the same in 1/255 steps, for 8-bit images).
pub const PIXEL_MEAN_STEPS: f64 = 0.25;
/// Depth, where the reference's alpha is at least 0.5: within this fraction of the bbox
/// diagonal on at least [`PIXEL_FRACTION`] of those pixels.
pub const DEPTH_DIAGONAL: f32 = 1e-3;

/// How two images agree under section 14's pixel rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelAgreement {
    pub pixels: usize,
    /// Pixels whose largest compared channel difference is within [`PIXEL_TOLERANCE`].
    pub within: usize,
    /// Mean |diff| over every compared channel of every pixel (full scale 1).
    pub mean: f64,
    /// The largest channel difference (full scale 1; a NaN counts as infinite) and its pixel.
    pub worst: f32,
    pub worst_pixel: usize,
}

impl PixelAgreement {
    /// Float images (`stride` values per pixel, of which the first `channels` are compared;
    /// RGBA with alpha is `(4, 4)`). Images of different lengths never pass.
    pub fn of(a: &[f32], b: &[f32], stride: usize, channels: usize) -> PixelAgreement {
        let same = a.len() == b.len();
        let n = a.len().min(b.len());
        let mut r = measure(n, stride, channels, 1.0, PIXEL_TOLERANCE, |i| {
            float_diff(a[i], b[i])
        });
        if !same {
            r.mean = f64::INFINITY;
        }
        r
    }

    /// 8-bit images (PNGs, a canvas): differences counted in whole 1/255 steps, so the
    /// 2/255 bound is exact rather than subject to float rounding.
    pub fn of_u8(a: &[u8], b: &[u8], stride: usize, channels: usize) -> PixelAgreement {
        let same = a.len() == b.len();
        let n = a.len().min(b.len());
        let mut r = measure(n, stride, channels, 255.0, PIXEL_STEPS as f32, |i| {
            a[i].abs_diff(b[i]) as f32
        });
        if !same {
            r.mean = f64::INFINITY;
        }
        r
    }

    /// The fraction of pixels within [`PIXEL_TOLERANCE`] (1 for an empty image).
    pub fn fraction_within(&self) -> f64 {
        if self.pixels == 0 {
            1.0
        } else {
            self.within as f64 / self.pixels as f64
        }
    }

    /// Whether the images agree: [`PIXEL_FRACTION`] of the pixels within
    /// [`PIXEL_TOLERANCE`] and a mean of at most [`PIXEL_MEAN`].
    pub fn passes(&self) -> bool {
        self.fraction_within() >= PIXEL_FRACTION && self.mean <= PIXEL_MEAN
    }
}

/// The largest compared channel difference of each pixel (full scale 1, a NaN infinite).
pub fn pixel_errors(a: &[f32], b: &[f32], stride: usize, channels: usize) -> Vec<f32> {
    let stride = stride.max(1);
    (0..a.len().min(b.len()) / stride)
        .map(|p| {
            (0..channels.min(stride))
                .map(|c| float_diff(a[stride * p + c], b[stride * p + c]))
                .fold(0.0, f32::max)
        })
        .collect()
}

/// `|a - b|`, a NaN on either side counted as infinitely far.
fn float_diff(a: f32, b: f32) -> f32 {
    let d = (a - b).abs();
    if d.is_nan() {
        f32::INFINITY
    } else {
        d
    }
}

/// The agreement of `len` values as `stride`-value pixels; `diff(i)` is value `i`'s
/// difference in units of `1 / scale` of full scale, and `bound` the pixel tolerance in
/// those units.
fn measure(
    len: usize,
    stride: usize,
    channels: usize,
    scale: f32,
    bound: f32,
    diff: impl Fn(usize) -> f32,
) -> PixelAgreement {
    let stride = stride.max(1);
    let channels = channels.min(stride);
    let pixels = len / stride;
    let (mut within, mut sum, mut worst, mut worst_pixel) = (0, 0f64, 0f32, 0);
    for p in 0..pixels {
        let mut m = 0f32;
        for c in 0..channels {
            let d = diff(stride * p + c);
            sum += d as f64;
            m = m.max(d);
        }
        if m <= bound {
            within += 1;
        }
        if m > worst {
            (worst, worst_pixel) = (m, p);
        }
    }
    PixelAgreement {
        pixels,
        within,
        mean: sum / (pixels * channels).max(1) as f64 / scale as f64,
        worst: worst / scale,
        worst_pixel,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerances_are_relative_to_the_reference() {
        assert!(MLP.holds(1000.0, 1000.1));
        assert!(!MLP.holds(0.0, 2e-4));
        assert!(!ENCODE.holds(f32::NAN, 0.0));
        assert!(ENCODE.holds(1.0, 1.0 + 1.5e-5));
    }

    #[test]
    fn one_pixel_in_a_thousand_may_be_off() {
        // 1000 RGBA pixels, identical but for one far off in one channel: 99.9% within.
        let a = vec![0.5f32; 4000];
        let mut b = a.clone();
        b[4 * 7 + 1] = 0.7;
        let r = PixelAgreement::of(&a, &b, 4, 4);
        assert_eq!((r.pixels, r.within, r.worst_pixel), (1000, 999, 7));
        assert!((r.worst - 0.2).abs() < 1e-6);
        assert!(r.passes(), "{r:?}");
        b[4 * 8] = 0.5 + 3.0 / 255.0;
        assert!(!PixelAgreement::of(&a, &b, 4, 4).passes(), "two in 1000");
        // Every pixel within 2/255 but off by 1/255 on average: the mean fails.
        let c: Vec<f32> = a.iter().map(|v| v + 1.0 / 255.0).collect();
        let r = PixelAgreement::of(&a, &c, 4, 4);
        assert_eq!(r.within, 1000);
        assert!(!r.passes(), "{r:?}");
    }

    #[test]
    fn eight_bit_steps_are_exact_and_alpha_can_be_skipped() {
        let a = vec![100u8; 4 * 10];
        let mut b = a.clone();
        b[0] = 102;
        b[3] = 0; // alpha, not compared with (4, 3)
        let r = PixelAgreement::of_u8(&a, &b, 4, 3);
        assert_eq!(r.within, 10);
        assert!((r.mean - 2.0 / 30.0 / 255.0).abs() < 1e-12);
        b[0] = 103;
        assert_eq!(PixelAgreement::of_u8(&a, &b, 4, 3).within, 9);
        assert_eq!(PixelAgreement::of_u8(&a, &b, 4, 4).worst, 100.0 / 255.0);
    }

    #[test]
    fn different_sizes_and_nan_never_pass() {
        let a = vec![0.0f32; 8];
        assert!(!PixelAgreement::of(&a, &a[..4], 4, 4).passes());
        let mut b = a.clone();
        b[1] = f32::NAN;
        let r = PixelAgreement::of(&a, &b, 4, 4);
        assert_eq!(r.worst, f32::INFINITY);
        assert!(!r.passes());
        assert_eq!(pixel_errors(&a, &b, 4, 4), vec![f32::INFINITY, 0.0]);
    }
}
