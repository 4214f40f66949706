//! SEMANTICS.md section 11 colour management: the white-balance gain `k` from a colour
//! temperature and the `tone` scale `2^(x / g) * k^(1 / g)`.
//!
//! Computed once per image on the CPU (in f64, rounded to f32 at the end); the GPU receives
//! the three f32 scale factors, so both backends tone identically.

/// Colour temperatures are clamped to this range (kelvin).
pub const TEMPERATURE_RANGE: [f32; 2] = [1000.0, 40000.0];

/// The temperature at which `k = (1, 1, 1)` exactly.
pub const WHITE_POINT_K: f32 = 6500.0;

/// Piecewise Gaussian of the Wyman-Sloan-Shirley fit: `sigma1` left of `mu`, `sigma2` right.
fn lobe(x: f64, mu: f64, sigma1: f64, sigma2: f64) -> f64 {
    let t = (x - mu) / if x < mu { sigma1 } else { sigma2 };
    (-0.5 * t * t).exp()
}

/// CIE 1931 2-degree colour matching functions, multi-lobe fit of Wyman, Sloan and Shirley
/// (JCGT 2013), at wavelength `nm`.
pub fn cie_xyz(nm: f64) -> [f64; 3] {
    let x = 1.056 * lobe(nm, 599.8, 37.9, 31.0) + 0.362 * lobe(nm, 442.0, 16.0, 26.7)
        - 0.065 * lobe(nm, 501.1, 20.4, 26.2);
    let y = 0.821 * lobe(nm, 568.8, 46.9, 40.5) + 0.286 * lobe(nm, 530.9, 16.3, 31.1);
    let z = 1.217 * lobe(nm, 437.0, 11.8, 36.0) + 0.681 * lobe(nm, 459.0, 26.0, 13.8);
    [x, y, z]
}

/// Planck's spectral radiance (arbitrary constant factor) at wavelength `nm`, temperature `t` K.
fn planck(nm: f64, t: f64) -> f64 {
    // c2 = h c / k_B in m K; lambda in metres.
    const C2: f64 = 1.438_776_877e-2;
    let l = nm * 1e-9;
    1.0 / (l.powi(5) * ((C2 / (l * t)).exp_m1()))
}

/// IEC 61966-2-1 XYZ -> linear sRGB.
pub const XYZ_TO_LINEAR_SRGB: [[f64; 3]; 3] = [
    [3.2406, -1.5372, -0.4986],
    [-0.9689, 1.8758, 0.0415],
    [0.0557, -0.2040, 1.0570],
];

/// Rec. 709 / sRGB luminance weights.
pub const LUMINANCE: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Linear-sRGB colour of a black body at `t` K (unnormalized): Planck against the CMFs,
/// 360-830 nm in 1 nm steps.
pub fn blackbody_linear_srgb(t: f64) -> [f64; 3] {
    let mut xyz = [0.0f64; 3];
    for nm in 360..=830 {
        let b = planck(nm as f64, t);
        let cmf = cie_xyz(nm as f64);
        for c in 0..3 {
            xyz[c] += b * cmf[c];
        }
    }
    let m = XYZ_TO_LINEAR_SRGB;
    [0, 1, 2].map(|r| m[r][0] * xyz[0] + m[r][1] * xyz[1] + m[r][2] * xyz[2])
}

/// Below ~1900 K a black body lies outside the sRGB gamut (its linear blue is negative), where
/// `rgb(6500) / rgb(T)` would flip sign. SEMANTICS.md does not cover this; we floor each channel
/// of `rgb(T)` at this fraction of its largest channel, which only acts out of gamut
/// (below ~1920 K) and keeps `k` positive and continuous in T.
pub const OUT_OF_GAMUT_FLOOR: f64 = 1e-3;

/// White-balance gain `k = rgb(6500) / rgb(T)`, divided by its luminance; T clamped to
/// [1000, 40000] K. Exactly `(1, 1, 1)` at 6500 K. See [`OUT_OF_GAMUT_FLOOR`].
pub fn white_balance_gain(temperature: f32) -> [f32; 3] {
    let t = temperature.clamp(TEMPERATURE_RANGE[0], TEMPERATURE_RANGE[1]);
    if t == WHITE_POINT_K {
        return [1.0; 3];
    }
    let w = blackbody_linear_srgb(WHITE_POINT_K as f64);
    let c = blackbody_linear_srgb(t as f64);
    let floor = OUT_OF_GAMUT_FLOOR * c[0].max(c[1]).max(c[2]);
    let c = c.map(|v| v.max(floor));
    let k = [0, 1, 2].map(|i| w[i] / c[i]);
    let lum = LUMINANCE[0] * k[0] + LUMINANCE[1] * k[1] + LUMINANCE[2] * k[2];
    k.map(|v| (v / lum) as f32)
}

/// The per-channel factor of `tone(C) = C * 2^(x / g) * k^(1 / g)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tone {
    pub scale: [f32; 3],
}

impl Tone {
    /// Tone for exposure `x`, gamma `g` (> 0) and colour temperature `t`. The defaults
    /// (0, any g, 6500) give a scale of exactly 1.
    pub fn new(exposure: f32, gamma: f32, temperature: f32) -> Tone {
        let g = gamma as f64;
        let e = (exposure as f64 / g).exp2();
        let k = white_balance_gain(temperature);
        Tone {
            scale: k.map(|kc| (e * (kc as f64).powf(1.0 / g)) as f32),
        }
    }

    /// `tone(C)` for a premultiplied colour.
    #[inline]
    pub fn apply(&self, c: [f32; 3]) -> [f32; 3] {
        [
            c[0] * self.scale[0],
            c[1] * self.scale[1],
            c[2] * self.scale[2],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_is_exactly_one_at_6500() {
        assert_eq!(white_balance_gain(6500.0), [1.0; 3]);
        assert_eq!(Tone::new(0.0, 2.2, 6500.0).scale, [1.0; 3]);
        assert_eq!(
            Tone::new(0.0, 1.0, 6500.0).apply([0.25, 0.5, 1.0]),
            [0.25, 0.5, 1.0]
        );
    }

    #[test]
    fn warm_light_is_corrected_towards_blue_and_cool_towards_red() {
        // A 3000 K light is reddish, so its gain boosts blue over red; 10000 K the other way.
        let warm = white_balance_gain(3000.0);
        assert!(warm[2] > warm[1] && warm[1] > warm[0], "{warm:?}");
        let cool = white_balance_gain(10000.0);
        assert!(cool[0] > cool[1] && cool[1] > cool[2], "{cool:?}");
        // Normalized to unit luminance.
        for k in [
            warm,
            cool,
            white_balance_gain(1000.0),
            white_balance_gain(40000.0),
        ] {
            let lum = 0.2126 * k[0] + 0.7152 * k[1] + 0.0722 * k[2];
            assert!((lum - 1.0).abs() < 1e-5, "{k:?}");
            assert!(k.iter().all(|v| v.is_finite() && *v > 0.0), "{k:?}");
        }
        // Clamped outside [1000, 40000].
        assert_eq!(white_balance_gain(500.0), white_balance_gain(1000.0));
        assert_eq!(white_balance_gain(1e6), white_balance_gain(40000.0));
    }

    #[test]
    fn blackbody_near_6500_is_near_white() {
        // The fit plus Planck at 6500 K is close to D65 white in linear sRGB.
        let c = blackbody_linear_srgb(6500.0);
        let (r, b) = (c[0] / c[1], c[2] / c[1]);
        assert!((r - 1.0).abs() < 0.1 && (b - 1.0).abs() < 0.15, "{c:?}");
    }

    #[test]
    fn exposure_scales_by_two_to_the_x_over_g() {
        let t = Tone::new(2.2, 2.2, 6500.0);
        for s in t.scale {
            assert!((s - 2.0).abs() < 1e-6);
        }
        let t = Tone::new(-1.0, 1.0, 6500.0);
        assert_eq!(t.scale, [0.5; 3]);
        // Gamma 1 with a temperature: the scale is k itself.
        let k = white_balance_gain(3000.0);
        let t = Tone::new(0.0, 1.0, 3000.0);
        for (s, k) in t.scale.iter().zip(k) {
            assert!((s - k).abs() < 1e-6);
        }
    }
}
