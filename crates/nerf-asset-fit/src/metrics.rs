//! Image quality metrics on the engine's [`Image`]: PSNR and SSIM of the RGB channels, values in
//! [0, 1] (data range 1), alpha ignored (both images are composited over the same background).
//!
//! SSIM is computed as scikit-image's `structural_similarity(..., gaussian_weights=True,
//! sigma=1.5, use_sample_covariance=False, data_range=1, channel_axis=-1)` and torchmetrics'
//! `structural_similarity_index_measure` (kernel 11, sigma 1.5): an 11 x 11 Gaussian window
//! (truncated at 3.5 sigma, normalized), population (co)variances, `C1 = 0.01^2`, `C2 = 0.03^2`,
//! the map averaged over the positions whose window lies wholly inside the image (both
//! libraries pad and then crop that border off), then over the channels. In f64.

use nerf_asset_core::Image;

/// Why two images cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetricError {
    #[error("image sizes differ: {0} x {1} vs {2} x {3}")]
    SizeMismatch(u32, u32, u32, u32),
    #[error("SSIM needs images of at least 11 x 11 pixels, got {0} x {1}")]
    TooSmall(u32, u32),
}

const WIN: usize = 11;
const SIGMA: f64 = 1.5;
const C1: f64 = 0.01 * 0.01;
const C2: f64 = 0.03 * 0.03;

fn check(a: &Image, b: &Image) -> Result<(), MetricError> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(MetricError::SizeMismatch(
            a.width, a.height, b.width, b.height,
        ));
    }
    Ok(())
}

/// Mean squared error over the RGB channels.
pub fn mse(a: &Image, b: &Image) -> Result<f64, MetricError> {
    check(a, b)?;
    let n = a.width as usize * a.height as usize;
    let mut s = 0.0f64;
    for i in 0..n {
        for c in 0..3 {
            let d = a.rgba[i * 4 + c] as f64 - b.rgba[i * 4 + c] as f64;
            s += d * d;
        }
    }
    Ok(if n == 0 { 0.0 } else { s / (3 * n) as f64 })
}

/// `10 log10(1 / MSE)` in dB; infinite for identical images.
pub fn psnr(a: &Image, b: &Image) -> Result<f64, MetricError> {
    Ok(psnr_of_mse(mse(a, b)?))
}

/// PSNR of a mean squared error (data range 1).
pub fn psnr_of_mse(mse: f64) -> f64 {
    if mse <= 0.0 {
        f64::INFINITY
    } else {
        -10.0 * mse.log10()
    }
}

/// The normalized 11-tap Gaussian (sigma 1.5).
pub fn gaussian_window() -> [f64; WIN] {
    let mut w = [0.0; WIN];
    let r = (WIN / 2) as f64;
    for (i, v) in w.iter_mut().enumerate() {
        let x = i as f64 - r;
        *v = (-x * x / (2.0 * SIGMA * SIGMA)).exp();
    }
    let s: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= s);
    w
}

/// Separable "valid" Gaussian filter of a `w x h` plane: `(w - 10) x (h - 10)` out.
fn blur_valid(p: &[f64], w: usize, h: usize, g: &[f64; WIN]) -> Vec<f64> {
    let (ow, oh) = (w - WIN + 1, h - WIN + 1);
    let mut tmp = vec![0.0; ow * h];
    for y in 0..h {
        for x in 0..ow {
            let row = &p[y * w + x..y * w + x + WIN];
            tmp[y * ow + x] = row.iter().zip(g).map(|(a, b)| a * b).sum();
        }
    }
    let mut out = vec![0.0; ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            out[y * ow + x] = (0..WIN).map(|k| tmp[(y + k) * ow + x] * g[k]).sum();
        }
    }
    out
}

/// SSIM of one channel's planes.
fn ssim_plane(x: &[f64], y: &[f64], w: usize, h: usize) -> f64 {
    let g = gaussian_window();
    let prod = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).collect::<Vec<_>>();
    let mx = blur_valid(x, w, h, &g);
    let my = blur_valid(y, w, h, &g);
    let mxx = blur_valid(&prod(x, x), w, h, &g);
    let myy = blur_valid(&prod(y, y), w, h, &g);
    let mxy = blur_valid(&prod(x, y), w, h, &g);
    let mut s = 0.0;
    for i in 0..mx.len() {
        let (ux, uy) = (mx[i], my[i]);
        let vx = mxx[i] - ux * ux;
        let vy = myy[i] - uy * uy;
        let cxy = mxy[i] - ux * uy;
        s +=
            ((2.0 * ux * uy + C1) * (2.0 * cxy + C2)) / ((ux * ux + uy * uy + C1) * (vx + vy + C2));
    }
    s / mx.len() as f64
}

/// Mean SSIM over the RGB channels (see the module doc for the exact definition).
pub fn ssim(a: &Image, b: &Image) -> Result<f64, MetricError> {
    check(a, b)?;
    let (w, h) = (a.width as usize, a.height as usize);
    if w < WIN || h < WIN {
        return Err(MetricError::TooSmall(a.width, a.height));
    }
    let plane = |img: &Image, c: usize| -> Vec<f64> {
        (0..w * h).map(|i| img.rgba[i * 4 + c] as f64).collect()
    };
    let mut s = 0.0;
    for c in 0..3 {
        s += ssim_plane(&plane(a, c), &plane(b, c), w, h);
    }
    Ok(s / 3.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn image(w: u32, h: u32, f: impl Fn(u32, u32, usize) -> f32) -> Image {
        let mut rgba = Vec::new();
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    rgba.push(f(x, y, c));
                }
                rgba.push(1.0);
            }
        }
        Image {
            width: w,
            height: h,
            rgba,
            depth: None,
            stats: Default::default(),
        }
    }

    #[test]
    fn psnr_of_a_uniform_error() {
        let a = image(4, 4, |_, _, _| 0.5);
        let b = image(4, 4, |_, _, _| 0.6);
        // MSE = 0.01 -> 20 dB.
        assert!((psnr(&a, &b).unwrap() - 20.0).abs() < 1e-4);
        assert_eq!(psnr(&a, &a).unwrap(), f64::INFINITY);
        assert_eq!(
            psnr(&a, &image(4, 5, |_, _, _| 0.0)),
            Err(MetricError::SizeMismatch(4, 4, 4, 5))
        );
    }

    #[test]
    fn ssim_of_constant_images_is_the_luminance_term() {
        // No variance: SSIM = (2ab + C1) / (a^2 + b^2 + C1), by hand.
        let (a, b) = (0.2f64, 0.7f64);
        let x = image(16, 12, |_, _, _| a as f32);
        let y = image(16, 12, |_, _, _| b as f32);
        let a = a as f32 as f64;
        let b = b as f32 as f64;
        let want = (2.0 * a * b + C1) / (a * a + b * b + C1);
        assert!((ssim(&x, &y).unwrap() - want).abs() < 1e-9);
        assert!((ssim(&x, &x).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ssim_on_one_window_matches_the_direct_formula() {
        // An 11 x 11 image has one window: weighted means and population (co)variances
        // computed directly in 2D.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let vals: Vec<f32> = (0..2 * 121).map(|_| rng.gen()).collect();
        let x = image(11, 11, |i, j, _| vals[(j * 11 + i) as usize]);
        let y = image(11, 11, |i, j, _| vals[121 + (j * 11 + i) as usize]);
        let g = gaussian_window();
        let (mut ux, mut uy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for j in 0..11 {
            for i in 0..11 {
                let wgt = g[i] * g[j];
                let (p, q) = (vals[j * 11 + i] as f64, vals[121 + j * 11 + i] as f64);
                ux += wgt * p;
                uy += wgt * q;
                sxx += wgt * p * p;
                syy += wgt * q * q;
                sxy += wgt * p * q;
            }
        }
        let (vx, vy, cxy) = (sxx - ux * ux, syy - uy * uy, sxy - ux * uy);
        let want =
            ((2.0 * ux * uy + C1) * (2.0 * cxy + C2)) / ((ux * ux + uy * uy + C1) * (vx + vy + C2));
        assert!((ssim(&x, &y).unwrap() - want).abs() < 1e-12);
        assert!(want < 0.5, "random images should be dissimilar: {want}");
        assert_eq!(
            ssim(&image(10, 11, |_, _, _| 0.0), &image(10, 11, |_, _, _| 0.0)),
            Err(MetricError::TooSmall(10, 11))
        );
    }

    #[test]
    fn ssim_matches_scikit_image() {
        // scikit-image 0.25: structural_similarity(x, y, gaussian_weights=True, sigma=1.5,
        // use_sample_covariance=False, data_range=1.0, channel_axis=-1) on these f32 images
        // (16 x 13 x 3, integer-hash patterns) gives 0.8131248199909545.
        let f = |k: u32, c: u32| ((k * 7919 + c * 104729) % 256) as f32;
        let g = |k: u32, c: u32| ((k * 6007 + c * 3571) % 256) as f32;
        let x = image(16, 13, |i, j, c| f(j * 16 + i, c as u32) / 255.0);
        let y = image(16, 13, |i, j, c| {
            let k = j * 16 + i;
            ((f(k, c as u32) as f64 * 0.7 + g(k, c as u32) as f64 * 0.3) / 255.0) as f32
        });
        assert!((ssim(&x, &y).unwrap() - 0.813_124_819_990_954_5).abs() < 1e-9);
    }

    #[test]
    fn gaussian_window_is_normalized_and_symmetric() {
        let g = gaussian_window();
        assert!((g.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(g[0], g[10]);
        // exp(-25 / 4.5) relative to the centre.
        assert!((g[0] / g[5] - (-25.0f64 / 4.5).exp()).abs() < 1e-15);
    }
}
