//! SEMANTICS.md section 9's march and compositing as the trainer needs them: the sample
//! lattice of a ray (the engine's own slab test and midpoint), the front-to-back compositing
//! with the 1/255 early stop, and its hand-written backward to per-sample `(dL/ds0,
//! dL/dcolour)`.
//!
//! Backward (additive colour path, tone the identity as exported): with `T_i` the
//! transmittance before sample `i`, `w_i = T_i alpha_i`, and `R_i = pixel - sum_{k<=i} w_k c_k`
//! (what the samples behind `i` and the background contribute),
//! `dpixel/dc_i = w_i`, `dpixel/dsigma_i = dt (T_{i+1} c_i - R_i)` (instant-ngp's form, no
//! division by `1 - alpha`), `dsigma/ds0 = sigma` below the clamp at 15, 0 above. A channel
//! clamped to [0, 1] passes no gradient. The early stop is a step, not differentiated.

use glam::Vec3;

use nerf_asset_core::ray::{alpha, sample_point, slab, MIN_TRANSMITTANCE};

use crate::kernels::SampleGrad;

/// `sigma = exp(min(s0, 15))` (SEMANTICS.md section 5).
#[inline]
pub fn sigma_of(s0: f32) -> f32 {
    s0.min(15.0).exp()
}

/// The lattice samples of the ray `o + t d` in the box that `keep` accepts, in march order:
/// `t` from the slab entry, advanced by `dt` in f32, samples at interval midpoints.
pub fn lattice(
    o: Vec3,
    d: Vec3,
    bbox: (Vec3, Vec3),
    dt: f32,
    mut keep: impl FnMut(Vec3) -> bool,
    out: &mut Vec<Vec3>,
) {
    let Some((t0, t1)) = slab(o, d, bbox.0, bbox.1) else {
        return;
    };
    let mut t = t0;
    while t < t1 {
        let p = sample_point(o, d, t, dt);
        if keep(p) {
            out.push(p);
        }
        t += dt;
    }
}

/// The result of compositing one ray's samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Composited {
    /// Before the clamp: `C + Tr * background`.
    pub raw: [f32; 3],
    /// Samples composited before the early stop.
    pub used: usize,
    /// Final transmittance.
    pub tr: f32,
}

impl Composited {
    /// The pixel, clamped to [0, 1] as section 9 step 4.
    pub fn pixel(&self) -> [f32; 3] {
        self.raw.map(|v| v.clamp(0.0, 1.0))
    }
}

/// Front-to-back compositing of `(s0, colour)` samples spaced `dt` over `background`.
pub fn composite(s0: &[f32], colour: &[[f32; 3]], dt: f32, background: [f32; 3]) -> Composited {
    let mut tr = 1.0f32;
    let mut c = [0.0f32; 3];
    let mut used = 0;
    for (&s, col) in s0.iter().zip(colour) {
        let a = alpha(sigma_of(s), dt);
        let w = tr * a;
        for k in 0..3 {
            c[k] += w * col[k];
        }
        tr *= 1.0 - a;
        used += 1;
        if tr < MIN_TRANSMITTANCE {
            break;
        }
    }
    Composited {
        raw: [0, 1, 2].map(|k| c[k] + tr * background[k]),
        used,
        tr,
    }
}

/// The backward of [`composite`]: given `d_pixel` = dL/d(clamped pixel), writes the
/// gradient of each used sample into `out[..fwd.used]` (see the module doc).
pub fn composite_backward(
    s0: &[f32],
    colour: &[[f32; 3]],
    dt: f32,
    fwd: &Composited,
    d_pixel: [f32; 3],
    out: &mut [SampleGrad],
) {
    let g = [0, 1, 2].map(|k| {
        if (0.0..=1.0).contains(&fwd.raw[k]) {
            d_pixel[k]
        } else {
            0.0
        }
    });
    let mut tr = 1.0f32;
    let mut prefix = [0.0f32; 3];
    for i in 0..fwd.used {
        let sigma = sigma_of(s0[i]);
        let a = alpha(sigma, dt);
        let w = tr * a;
        let tr_next = tr * (1.0 - a);
        let col = colour[i];
        let mut d_sigma = 0.0f32;
        for k in 0..3 {
            prefix[k] += w * col[k];
            let rest = fwd.raw[k] - prefix[k];
            d_sigma += g[k] * dt * (tr_next * col[k] - rest);
        }
        out[i] = SampleGrad {
            d_s0: if s0[i] < 15.0 { d_sigma * sigma } else { 0.0 },
            d_rgb: [g[0] * w, g[1] * w, g[2] * w],
        };
        tr = tr_next;
    }
}
