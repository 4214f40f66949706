//! Scalar reference functions that every backend mirrors (the WGSL kernels transcribe these).
//!
//! Each is the literal SEMANTICS.md formula; the CPU backend calls them directly.

use glam::{UVec3, Vec3};

use crate::conventions::{ColorMode, DirEncoding, FeatureActivation, GridMode, GridOrder, Warp};

/// Hash primes of SEMANTICS.md section 4 (x, y, z).
pub const HASH_PRIMES: [u32; 3] = [1, 2_654_435_761, 805_459_861];

/// `((v.x * 1) ^ (v.y * 2654435761) ^ (v.z * 805459861)) mod T`, wrapping u32 multiplication.
#[inline]
pub fn hash_vertex(v: UVec3, table_size: u32) -> u32 {
    let h = v.x.wrapping_mul(HASH_PRIMES[0])
        ^ v.y.wrapping_mul(HASH_PRIMES[1])
        ^ v.z.wrapping_mul(HASH_PRIMES[2]);
    if table_size.is_power_of_two() {
        h & (table_size - 1)
    } else {
        h % table_size
    }
}

/// SEMANTICS.md section 4 position warp into the unit cube, then clamped to [0, 1]:
/// bound: `(p / warp_bound + 1) / 2`; bbox: `(p - bbox_min) / (bbox_max - bbox_min)`.
#[inline]
pub fn warp(mode: Warp, p: Vec3, warp_bound: f32, bbox_min: Vec3, bbox_max: Vec3) -> Vec3 {
    let u = match mode {
        Warp::Bound => (p / warp_bound + Vec3::ONE) / 2.0,
        Warp::Bbox => (p - bbox_min) / (bbox_max - bbox_min),
    };
    u.max(Vec3::ZERO).min(Vec3::ONE)
}

/// SEMANTICS.md section 5 `feature_activation` applied to one raw feature.
#[inline]
pub fn activate_feature(mode: FeatureActivation, f: f32) -> f32 {
    match mode {
        FeatureActivation::None => f,
        FeatureActivation::Sigmoid => sigmoid(f),
    }
}

/// SEMANTICS.md section 7 per-sample colour from the raw diffuse logits `s[1..4]` and the raw
/// vdep logits `v[0..3]`. Without `split_diffuse_vdep` it is `sigmoid(v)` whatever the mode.
/// `Deferred` composites per pixel instead (see [`deferred_pixel`]); for a single sample on
/// its own it returns the additive value, which is what one full-weight sample would give.
#[inline]
pub fn sample_color(mode: ColorMode, split: bool, s_rgb: [f32; 3], v_rgb: [f32; 3]) -> [f32; 3] {
    let spec = v_rgb.map(sigmoid);
    if !split {
        return spec;
    }
    match mode {
        ColorMode::Additive | ColorMode::Deferred => {
            [0, 1, 2].map(|c| (sigmoid(s_rgb[c]) + spec[c]).min(1.0))
        }
        ColorMode::LogitSum => [0, 1, 2].map(|c| sigmoid(s_rgb[c] + v_rgb[c])),
    }
}

/// [`sample_color`] given `diffuse = s_rgb.map(sigmoid)` already computed (a query returns
/// both): the same values without evaluating those three sigmoids again.
#[inline]
pub fn sample_color_with_diffuse(
    mode: ColorMode,
    split: bool,
    diffuse: [f32; 3],
    s_rgb: [f32; 3],
    v_rgb: [f32; 3],
) -> [f32; 3] {
    if split && mode == ColorMode::LogitSum {
        return sample_color(mode, split, s_rgb, v_rgb);
    }
    let spec = v_rgb.map(sigmoid);
    if !split {
        return spec;
    }
    [0, 1, 2].map(|c| (diffuse[c] + spec[c]).min(1.0))
}

/// SEMANTICS.md section 7 `deferred` pixel colour (premultiplied): `min(Cd + A * spec, A)`
/// with `spec = sigmoid(v[0..3])` of the vdep run once on `[Fs / A, enc(d)]`.
#[inline]
pub fn deferred_pixel(a: f32, cd: [f32; 3], v_rgb: [f32; 3]) -> [f32; 3] {
    [0, 1, 2].map(|c| (cd[c] + a * sigmoid(v_rgb[c])).min(a))
}

/// Whether a level is dense (indexed without hashing): only under `tcnn`, when `R^3 <= T`.
#[inline]
pub fn level_is_dense(mode: GridMode, res: u32, table_size: u32) -> bool {
    // A file may state resolutions up to 2^24, whose cube overflows u64: never dense.
    mode == GridMode::Tcnn
        && (res as u64)
            .checked_pow(3)
            .is_some_and(|cube| cube <= table_size as u64)
}

/// Table index of vertex `v` at a level of resolution `res`.
#[inline]
pub fn vertex_index(mode: GridMode, v: UVec3, res: u32, table_size: u32) -> u32 {
    if level_is_dense(mode, res, table_size) {
        // R^3 <= T <= u32::MAX, but the vertex reaches R, so compute in u64.
        let r = res as u64;
        ((v.x as u64 + v.y as u64 * r + v.z as u64 * r * r) % table_size as u64) as u32
    } else {
        hash_vertex(v, table_size)
    }
}

/// Scaled position at a level: returns the base vertex `c` and the fractional weights `w`.
#[inline]
pub fn level_coords(mode: GridMode, u: Vec3, res: u32) -> (UVec3, Vec3) {
    let r = res as f32;
    let x = match mode {
        GridMode::UniformHash => u * r,
        GridMode::Tcnn => u * (r - 1.0) + Vec3::splat(0.5),
    };
    // x >= 0 (u is clamped to [0, 1]), so truncation is floor; it avoids a libm call on
    // targets without SSE4.1.
    let c = x.as_uvec3();
    (c, x - c.as_vec3())
}

/// Trilinear corner weight of corner `b` (bit 0 = x, bit 1 = y, bit 2 = z).
#[inline]
pub fn corner_weight(w: Vec3, b: usize) -> f32 {
    let pick = |bit: usize, wd: f32| if b >> bit & 1 == 1 { wd } else { 1.0 - wd };
    pick(0, w.x) * pick(1, w.y) * pick(2, w.z)
}

/// Corner vertex `c + bits(b)`.
#[inline]
pub fn corner_vertex(c: UVec3, b: usize) -> UVec3 {
    c + UVec3::new((b & 1) as u32, (b >> 1 & 1) as u32, (b >> 2 & 1) as u32)
}

/// Logistic sigmoid.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// SEMANTICS.md section 5: `sigma = exp(min(s0, 15))`.
#[inline]
pub fn density_from_raw(s0: f32) -> f32 {
    s0.min(15.0).exp()
}

/// SEMANTICS.md section 6 direction encoding of a unit direction, `6 * freqs` values into `out`.
pub fn encode_direction(d: Vec3, freqs: usize, encoding: DirEncoding, pi: bool, out: &mut [f32]) {
    let scale0 = if pi { std::f32::consts::PI } else { 1.0 };
    for k in 0..freqs {
        let s = scale0 * (1u64 << k.min(63)) as f32;
        let a = [d.x * s, d.y * s, d.z * s];
        let o = &mut out[6 * k..6 * k + 6];
        match encoding {
            DirEncoding::Sin3cos3 => {
                for j in 0..3 {
                    o[j] = a[j].sin();
                    o[3 + j] = a[j].cos();
                }
            }
            DirEncoding::Interleaved => {
                for j in 0..3 {
                    o[2 * j] = a[j].sin();
                    o[2 * j + 1] = a[j].cos();
                }
            }
        }
    }
}

/// Flat storage index of grid node (i, j, k) under `grid_order`.
#[inline]
pub fn grid_index(order: GridOrder, shape: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    match order {
        GridOrder::C => (i * shape[1] + j) * shape[2] + k,
        GridOrder::F => (k * shape[1] + j) * shape[0] + i,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_with_precomputed_diffuse_is_sample_color() {
        let s = [-2.5f32, 0.3, 4.0];
        let v = [1.5f32, -0.7, 0.01];
        for mode in [
            ColorMode::Additive,
            ColorMode::LogitSum,
            ColorMode::Deferred,
        ] {
            for split in [true, false] {
                let want = sample_color(mode, split, s, v).map(f32::to_bits);
                let got = sample_color_with_diffuse(mode, split, s.map(sigmoid), s, v);
                assert_eq!(got.map(f32::to_bits), want, "{mode:?} split {split}");
            }
        }
    }

    #[test]
    fn hash_of_hand_computed_vertices() {
        // (1, 1, 1): 1 ^ 2654435761 ^ 805459861 = 0x9E3779B1 ^ 0x30025795 ^ 1 = 0xAE352E25
        assert_eq!(1u32 ^ 2_654_435_761 ^ 805_459_861, 0xAE35_2E25);
        assert_eq!(
            hash_vertex(UVec3::new(1, 1, 1), 524_288),
            0xAE35_2E25 & (524_288 - 1)
        );
        assert_eq!(hash_vertex(UVec3::new(3, 0, 0), 524_288), 3);
        // Non power-of-two table uses %.
        assert_eq!(hash_vertex(UVec3::new(1, 1, 1), 1000), 0xAE35_2E25 % 1000);
        // y * prime wraps: 2 * 2654435761 = 5308871522 = 0x1_3C6E_F362 -> 0x3C6E_F362.
        assert_eq!(hash_vertex(UVec3::new(0, 2, 0), 1 << 31), 0x3C6E_F362);
    }

    #[test]
    fn dense_levels_only_under_tcnn() {
        assert!(level_is_dense(GridMode::Tcnn, 80, 524_288));
        assert!(!level_is_dense(GridMode::Tcnn, 81, 524_288));
        assert!(!level_is_dense(GridMode::UniformHash, 8, 524_288));
        // The largest resolution the format allows: its cube does not fit in u64.
        assert!(!level_is_dense(GridMode::Tcnn, 1 << 24, u32::MAX));
        assert!(level_is_dense(GridMode::Tcnn, 1625, u32::MAX));
        assert_eq!(
            vertex_index(GridMode::Tcnn, UVec3::new(2, 3, 4), 10, 4096),
            2 + 30 + 400
        );
    }

    #[test]
    fn direction_encodings() {
        let d = Vec3::new(0.0, 1.0, 0.0);
        let mut a = [0.0; 12];
        encode_direction(d, 2, DirEncoding::Sin3cos3, false, &mut a);
        assert_eq!(&a[..6], &[0.0, 1f32.sin(), 0.0, 1.0, 1f32.cos(), 1.0]);
        assert_eq!(&a[6..], &[0.0, 2f32.sin(), 0.0, 1.0, 2f32.cos(), 1.0]);
        let mut b = [0.0; 6];
        encode_direction(d, 1, DirEncoding::Interleaved, false, &mut b);
        assert_eq!(b, [0.0, 1.0, 1f32.sin(), 1f32.cos(), 0.0, 1.0]);
        encode_direction(d, 1, DirEncoding::Interleaved, true, &mut b);
        assert!((b[2] - std::f32::consts::PI.sin()).abs() < 1e-6);
    }

    #[test]
    fn warps() {
        let (lo, hi) = (Vec3::new(-2.0, 0.0, 0.0), Vec3::new(2.0, 1.0, 4.0));
        let p = Vec3::new(0.5, 0.25, -3.0);
        assert_eq!(
            warp(Warp::Bound, p, 1.0, lo, hi),
            Vec3::new(0.75, 0.625, 0.0)
        );
        assert_eq!(
            warp(Warp::Bound, p, 2.0, lo, hi),
            Vec3::new(0.625, 0.5625, 0.0)
        );
        assert_eq!(
            warp(Warp::Bbox, p, 1.0, lo, hi),
            Vec3::new(0.625, 0.25, 0.0)
        );
        assert_eq!(activate_feature(FeatureActivation::Sigmoid, 0.0), 0.5);
        assert_eq!(activate_feature(FeatureActivation::None, -3.0), -3.0);
    }

    #[test]
    fn sample_colours_per_mode() {
        let (s, v) = ([0.0, 10.0, -10.0], [0.0, 0.0, 50.0]);
        let add = sample_color(ColorMode::Additive, true, s, v);
        assert_eq!(add, [1.0, 1.0, (sigmoid(-10.0) + 1.0).min(1.0)]);
        assert_eq!(sample_color(ColorMode::Deferred, true, s, v), add);
        let logit = sample_color(ColorMode::LogitSum, true, s, v);
        assert_eq!(logit, [0.5, sigmoid(10.0), sigmoid(40.0)]);
        assert_eq!(
            sample_color(ColorMode::LogitSum, false, s, v),
            v.map(sigmoid)
        );
        assert_eq!(
            deferred_pixel(0.5, [0.1, 0.4, 0.0], [0.0; 3]),
            [0.35, 0.5, 0.25]
        );
    }

    #[test]
    fn grid_orders() {
        let s = [2, 3, 4];
        assert_eq!(grid_index(GridOrder::C, s, 1, 2, 3), 23);
        assert_eq!(grid_index(GridOrder::F, s, 1, 2, 3), (3 * 3 + 2) * 2 + 1);
    }
}
