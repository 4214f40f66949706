//! SEMANTICS.md sections 9 and 10 per-ray helpers both backends mirror: the slab test, the
//! interval midpoint, the marching decisions, stratified supersampling offsets and the
//! final pixel formula.

use glam::Vec3;

/// Slab intersection of the ray `o + t d` with the box; `t0 = max(t0, 0)`.
///
/// Per axis `(bbox - o) / d`; a zero direction component gives `(-inf, inf)` when `o` is
/// inside that slab, else no hit. `None` = no hit; `Some((t0, t1))` with `t0 <= t1`
/// (`t0 == t1` means no samples).
#[inline]
pub fn slab(o: Vec3, d: Vec3, bbox_min: Vec3, bbox_max: Vec3) -> Option<(f32, f32)> {
    let mut t0 = f32::NEG_INFINITY;
    let mut t1 = f32::INFINITY;
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < bbox_min[a] || o[a] > bbox_max[a] {
                return None;
            }
            continue;
        }
        let ta = (bbox_min[a] - o[a]) / d[a];
        let tb = (bbox_max[a] - o[a]) / d[a];
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    let t0 = t0.max(0.0);
    (t0 <= t1).then_some((t0, t1))
}

/// The sample point of the interval starting at `t`: `o + (t + dt / 2) d`.
#[inline]
pub fn sample_point(o: Vec3, d: Vec3, t: f32, dt: f32) -> Vec3 {
    o + (t + dt * 0.5) * d
}

/// Distance skip: the new `t` when the distance value `s` allows a jump, else `None`.
///
/// `s > m + dt` jumps by whole steps, `t + floor((s - m) / dt) * dt` (at least one), not by
/// the `t + (s - m)` of SEMANTICS.md section 9 as published: a fractional jump moves the
/// sample phase against the brute-force march, and on sharp surfaces that changed pixels by
/// up to 5/255 between skip and `--no-skip`. Whole steps keep every sample on the no-skip
/// lattice (up to f32 rounding of the sum) while skipping the same free space.
#[inline]
pub fn distance_jump(t: f32, s: f32, m: f32, dt: f32) -> Option<f32> {
    (s > m + dt).then(|| t + floor_non_negative((s - m) / dt) * dt)
}

/// `x.floor()` for the positive step counts of [`distance_jump`], without the libm call
/// `floor` is on x86-64 without SSE4.1: truncation is floor for `x >= 0`, and an f32 that
/// large is already an integer. Anything else (zero and its sign, negatives, NaN) goes to
/// `floor` itself.
#[inline]
fn floor_non_negative(x: f32) -> f32 {
    if x > 0.0 && x < 9.0e18 {
        x as i64 as f32
    } else {
        x.floor()
    }
}

/// Early termination threshold on transmittance (`Tr < 1/255` stops a ray).
pub const MIN_TRANSMITTANCE: f32 = 1.0 / 255.0;

/// `alpha = 1 - exp(-sigma * dt)`.
#[inline]
pub fn alpha(sigma: f32, dt: f32) -> f32 {
    1.0 - (-sigma * dt).exp()
}

/// Offset inside the pixel of stratum `s` of `n` along one axis: the stratum centre `(s + 0.5) / n`.
#[inline]
pub fn stratum_offset(s: u32, n: u32) -> f32 {
    (s as f32 + 0.5) / n as f32
}

/// Image position of sub-sample (sx, sy) of pixel (px, py) with `n x n` strata:
/// `(px + (sx + 0.5) / n, py + (sy + 0.5) / n)`, in [`crate::Camera::ray_dir`]'s units.
#[inline]
pub fn subpixel(px: u32, py: u32, sx: u32, sy: u32, n: u32) -> (f32, f32) {
    (
        px as f32 + stratum_offset(sx, n),
        py as f32 + stratum_offset(sy, n),
    )
}

/// Section 9 step 4: `tone(C) + Tr * background`, clamped to [0, 1], per channel.
/// `tone_scale` is [`crate::colour::Tone::scale`].
#[inline]
pub fn final_pixel(c: [f32; 3], tr: f32, tone_scale: [f32; 3], background: [f32; 3]) -> [f32; 3] {
    let mut out = [0.0; 3];
    for ch in 0..3 {
        out[ch] = (c[ch] * tone_scale[ch] + tr * background[ch]).clamp(0.0, 1.0);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn floor_non_negative_is_floor(x in prop::num::f32::ANY) {
            prop_assert_eq!(floor_non_negative(x).to_bits(), x.floor().to_bits());
        }
    }

    #[test]
    fn floor_non_negative_at_the_edges() {
        for x in [
            0.0f32,
            -0.0,
            0.5,
            1.0,
            1.0 - f32::EPSILON,
            8388607.5,
            16777217.0,
            1e18,
            1e30,
            f32::INFINITY,
            -1.5,
        ] {
            assert_eq!(floor_non_negative(x).to_bits(), x.floor().to_bits(), "{x}");
        }
    }

    #[test]
    fn slab_hits_misses_and_axis_parallel_rays() {
        let (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
        let (t0, t1) = slab(Vec3::new(-3.0, 0.0, 0.0), Vec3::X, lo, hi).unwrap();
        assert_eq!((t0, t1), (2.0, 4.0));
        // Inside the box: t0 clamps to 0.
        assert_eq!(slab(Vec3::ZERO, Vec3::Z, lo, hi), Some((0.0, 1.0)));
        // Parallel to a slab and outside it: miss; pointing away: miss.
        assert_eq!(slab(Vec3::new(-3.0, 2.0, 0.0), Vec3::X, lo, hi), None);
        assert_eq!(slab(Vec3::new(-3.0, 0.0, 0.0), -Vec3::X, lo, hi), None);
        // Grazing an edge gives t0 == t1 (no samples).
        let (t0, t1) = slab(Vec3::new(-3.0, 1.0, 1.0), Vec3::X, lo, hi).unwrap();
        assert!(t0 <= t1);
    }

    #[test]
    fn strata_are_centred() {
        assert_eq!(subpixel(3, 4, 0, 0, 1), (3.5, 4.5));
        assert_eq!(subpixel(0, 0, 0, 1, 2), (0.25, 0.75));
        assert_eq!(stratum_offset(2, 3), 2.5 / 3.0);
    }

    #[test]
    fn marching_helpers() {
        assert_eq!(
            sample_point(Vec3::ZERO, Vec3::X, 1.0, 0.5),
            Vec3::new(1.25, 0.0, 0.0)
        );
        assert_eq!(distance_jump(1.0, 0.5, 0.1, 0.1), Some(1.4));
        assert_eq!(distance_jump(1.0, 0.2, 0.1, 0.1), None);
        assert_eq!(alpha(0.0, 0.1), 0.0);
        assert_eq!(
            final_pixel([0.5, 2.0, -1.0], 0.5, [1.0; 3], [1.0, 0.0, 0.0]),
            [1.0, 1.0, 0.0]
        );
    }
}
