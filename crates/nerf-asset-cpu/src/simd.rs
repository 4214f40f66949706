//! Runtime CPU feature dispatch: with `huge`, the only modules allowed `unsafe`.
//!
//! CI builds for generic x86-64, so the hot loops are written once as `#[inline(always)]`
//! generic code (`FMA = false`: separate multiply and add, SSE2 autovectorized) and
//! instantiated a second time inside a `#[target_feature(enable = "avx2,fma,f16c")]` function
//! (`FMA = true`: `mul_add`, AVX2). Calling a target-feature function is `unsafe` only
//! because the CPU must support the features (F16C is used for the table decode); [`fma_available`] checks that at run time
//! before the single call site in [`dispatch!`]. SEMANTICS.md section 5 allows FMA, and both
//! paths accumulate in the same order.
#![allow(unsafe_code)]

use std::sync::OnceLock;

use half::f16;

/// True when the CPU has AVX2, FMA and F16C and `NERF_ASSET_CPU_NO_SIMD` is unset.
pub fn fma_available() -> bool {
    static AVAILABLE: OnceLock<bool> = OnceLock::new();
    *AVAILABLE.get_or_init(|| {
        if std::env::var_os("NERF_ASSET_CPU_NO_SIMD").is_some() {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

/// Hints the CPU to fetch the cache line holding `table[i]` (no effect on results; a no-op
/// when `i` is out of range or off x86-64).
#[inline(always)]
pub(crate) fn prefetch<T>(table: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(v) = table.get(i) {
        // SAFETY: prefetching never faults and the pointer comes from a live reference;
        // `_mm_prefetch` needs only SSE, which every x86-64 CPU has.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                (v as *const T).cast(),
            )
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (table, i);
}

/// Decodes 4 consecutive f16 values (exactly). With `F16C` (set only in code instantiated
/// inside a dispatcher's AVX2 + FMA + F16C function) one `vcvtph2ps`; otherwise `half`.
#[inline(always)]
pub(crate) fn load4_f16<const F16C: bool>(e: &[f16]) -> glam::Vec4 {
    let e: &[f16; 4] = e.try_into().expect("4 values");
    #[cfg(target_arch = "x86_64")]
    if F16C {
        use std::arch::x86_64::{__m128, _mm_cvtph_ps, _mm_cvtsi64_si128};
        let bits = e
            .iter()
            .rev()
            .fold(0u64, |acc, h| (acc << 16) | h.to_bits() as u64);
        // SAFETY: `F16C` is true only when this is inlined into a function compiled with
        // F16C, which is called only after `fma_available` detected F16C at run time.
        let v: __m128 = unsafe { _mm_cvtph_ps(_mm_cvtsi64_si128(bits as i64)) };
        return glam::Vec4::from(v);
    }
    glam::Vec4::new(e[0].to_f32(), e[1].to_f32(), e[2].to_f32(), e[3].to_f32())
}

/// `sum_b w[b] * table[idx[b] * 4 .. +4]` over the 8 corners in corner order, starting from
/// zero (the trilinear blend of one 4-feature level). With `FMA` (inlined only into the
/// dispatcher's AVX2 + FMA + F16C function) one `vcvtph2ps` and one 4-wide FMA per corner;
/// otherwise `half` and separate multiply and add. Both round each step like `mul_add` /
/// `mul + add` per component, in the same order as the scalar reference.
#[inline(always)]
pub(crate) fn blend4_f16<const FMA: bool>(table: &[f16], idx: &[u32; 8], w: &[f32; 8]) -> [f32; 4] {
    #[cfg(target_arch = "x86_64")]
    if FMA {
        use std::arch::x86_64::{
            _mm_cvtph_ps, _mm_fmadd_ps, _mm_loadl_epi64, _mm_set1_ps, _mm_setzero_ps, _mm_storeu_ps,
        };
        // SAFETY: `FMA` is true only inside a function compiled with FMA + F16C and called
        // after `fma_available`; each load reads the 8 bytes of a bounds-checked 4-value slice.
        unsafe {
            let mut acc = _mm_setzero_ps();
            for b in 0..8 {
                let i = idx[b] as usize * 4;
                let e = &table[i..i + 4];
                let h = _mm_loadl_epi64(e.as_ptr().cast());
                acc = _mm_fmadd_ps(_mm_set1_ps(w[b]), _mm_cvtph_ps(h), acc);
            }
            let mut out = [0.0f32; 4];
            _mm_storeu_ps(out.as_mut_ptr(), acc);
            return out;
        }
    }
    let mut acc = [0.0f32; 4];
    for b in 0..8 {
        let i = idx[b] as usize * 4;
        let e = load4_f16::<false>(&table[i..i + 4]).to_array();
        for k in 0..4 {
            acc[k] = if FMA {
                w[b].mul_add(e[k], acc[k])
            } else {
                w[b] * e[k] + acc[k]
            };
        }
    }
    acc
}

/// One dense layer over all [`LANES`](crate::batch::LANES) = 64 lanes of SoA rows with FMA:
/// `out[o][s] = act(b[o] + sum_i w[i * n_out + o] * input[i][s])`, accumulated in input order
/// (bit-identical to `mul_add` per lane). Eight 8-wide accumulators live in registers for a
/// whole output row; the generic loop spilled them to the stack every step.
/// `FMA` must be true only when inlined into the dispatcher's AVX2 + FMA function.
#[inline(always)]
pub(crate) fn layer64_fma<const FMA: bool>(
    n_in: usize,
    n_out: usize,
    w: &[f32],
    b: &[f32],
    input: &[f32],
    out: &mut [f32],
    relu: bool,
) -> bool {
    const L: usize = crate::batch::LANES;
    #[cfg(target_arch = "x86_64")]
    if FMA && L == 64 {
        use std::arch::x86_64::{
            __m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_max_ps, _mm256_set1_ps,
            _mm256_setzero_ps, _mm256_storeu_ps,
        };
        assert!(
            input.len() >= n_in * L
                && out.len() >= n_out * L
                && w.len() >= n_in * n_out
                && b.len() >= n_out
        );
        // SAFETY: the assert bounds every offset below; AVX2 + FMA are present because `FMA`
        // is set only inside the dispatcher's target-feature function.
        unsafe {
            for o in 0..n_out {
                let mut acc: [__m256; 8] = [_mm256_set1_ps(*b.get_unchecked(o)); 8];
                for i in 0..n_in {
                    let wv = _mm256_set1_ps(*w.get_unchecked(i * n_out + o));
                    let x = input.as_ptr().add(i * L);
                    for (k, a) in acc.iter_mut().enumerate() {
                        *a = _mm256_fmadd_ps(wv, _mm256_loadu_ps(x.add(8 * k)), *a);
                    }
                }
                let dst = out.as_mut_ptr().add(o * L);
                for (k, a) in acc.iter().enumerate() {
                    // `max(x, 0)` returns 0 for NaN, as `f32::max` does.
                    let v = if relu {
                        _mm256_max_ps(*a, _mm256_setzero_ps())
                    } else {
                        *a
                    };
                    _mm256_storeu_ps(dst.add(8 * k), v);
                }
            }
        }
        return true;
    }
    let _ = (n_in, n_out, w, b, input, out, relu);
    false
}

/// An 8-lane comparison for [`lane_mask`].
#[derive(Clone, Copy)]
pub(crate) enum Cmp {
    Lt,
    Le,
    Gt,
    /// `!=`: true where either side is NaN, as Rust's `!=`.
    Ne,
}

/// Bit `l` set where `a[l] cmp b[l]` holds, with Rust's comparison semantics (`<`, `<=`, `>`
/// false and `!=` true where a side is NaN). With `AVX` (set only in code inlined into
/// [`with_avx2`]'s AVX2 function) one compare and one `vmovmskps`; otherwise a lane loop
/// (the compiler does not turn such loops into a movemask, so a lane march written with
/// per-lane `bool`s branched per lane).
#[inline(always)]
pub(crate) fn lane_mask<const AVX: bool>(a: &[f32; 8], cmp: Cmp, b: &[f32; 8]) -> u32 {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        use std::arch::x86_64::*;
        // SAFETY: `AVX` is true only when this is inlined into `with_avx2`'s function,
        // compiled with AVX2 and called only after `fma_available` detected it; the loads
        // read two 8-float arrays.
        return unsafe {
            let (a, b) = (_mm256_loadu_ps(a.as_ptr()), _mm256_loadu_ps(b.as_ptr()));
            let m = match cmp {
                Cmp::Lt => _mm256_cmp_ps::<_CMP_LT_OQ>(a, b),
                Cmp::Le => _mm256_cmp_ps::<_CMP_LE_OQ>(a, b),
                Cmp::Gt => _mm256_cmp_ps::<_CMP_GT_OQ>(a, b),
                Cmp::Ne => _mm256_cmp_ps::<_CMP_NEQ_UQ>(a, b),
            };
            _mm256_movemask_ps(m) as u32
        };
    }
    let mut m = 0;
    for l in 0..8 {
        let holds = match cmp {
            Cmp::Lt => a[l] < b[l],
            Cmp::Le => a[l] <= b[l],
            Cmp::Gt => a[l] > b[l],
            Cmp::Ne => a[l] != b[l],
        };
        m |= (holds as u32) << l;
    }
    m
}

/// Per lane `l`, `a[l]` where bit `l` of `mask` is set, else `b[l]` (one blend with `AVX`,
/// as [`lane_mask`]).
#[inline(always)]
pub(crate) fn lane_select<const AVX: bool>(mask: u32, a: &[f32; 8], b: &[f32; 8]) -> [f32; 8] {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        use std::arch::x86_64::*;
        let mut out = [0.0f32; 8];
        // SAFETY: as in `lane_mask` (AVX2 for the integer compare); the loads and the store
        // touch three 8-float arrays.
        unsafe {
            let bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            let m =
                _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(mask as i32), bits), bits);
            let v = _mm256_blendv_ps(
                _mm256_loadu_ps(b.as_ptr()),
                _mm256_loadu_ps(a.as_ptr()),
                _mm256_castsi256_ps(m),
            );
            _mm256_storeu_ps(out.as_mut_ptr(), v);
        }
        return out;
    }
    std::array::from_fn(|l| if mask >> l & 1 == 1 { a[l] } else { b[l] })
}

/// Work for [`with_avx2`]: its `run` must be `#[inline(always)]`, so that it (and the
/// `#[inline(always)]` code it calls) is compiled into `with_avx2`'s AVX2 function. A closure
/// would not do: LLVM may decline to inline its `call_once` (it did once the march grew), and
/// the code then runs without AVX2 where it was written for it.
pub trait Avx2Work {
    type Output;
    fn run(self) -> Self::Output;
}

/// Runs `work` inside a function compiled for AVX2 + FMA + F16C; only when [`fma_available`]
/// (the caller checks it first: without AVX2 it must run other code). For lane loops that
/// must not change their results with the instruction set: nothing here fuses a multiply-add
/// that the code does not write as one.
#[inline(always)]
pub(crate) fn with_avx2<W: Avx2Work>(work: W) -> W::Output {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma,f16c")]
        fn inner<W: Avx2Work>(work: W) -> W::Output {
            work.run()
        }
        assert!(fma_available(), "with_avx2 needs AVX2, FMA and F16C");
        // SAFETY: `fma_available` verified at run time that the CPU supports AVX2, FMA and
        // F16C, the features `inner` is compiled for.
        unsafe { inner(work) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    work.run()
}

/// Defines `pub(crate) fn $name(fma: bool, args..)` calling `$generic::<true>` compiled with
/// AVX2 + FMA when `fma` is set (the caller obtained it from [`fma_available`]), else
/// `$generic::<false>`.
macro_rules! dispatch {
    ($(#[$meta:meta])* $name:ident => $generic:ident ( $($arg:ident : $ty:ty),* $(,)? )) => {
        $(#[$meta])*
        pub(crate) fn $name(fma: bool, $($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma,f16c")]
                fn with_fma($($arg: $ty),*) {
                    $generic::<true>($($arg),*)
                }
                if fma && $crate::simd::fma_available() {
                    // SAFETY: `fma_available` verified at run time that the CPU supports
                    // AVX2 and FMA, the features `with_fma` is compiled for.
                    unsafe { with_fma($($arg),*) }
                    return;
                }
            }
            let _ = fma;
            $generic::<false>($($arg),*)
        }
    };
}

use crate::batch::{
    corners_of_lanes, encode_generic, level_indices_generic, spatial_generic, vdep_generic, Batch,
    LANES,
};
use crate::prepared::{CpuModel, Level};
use glam::Vec3;
use nerf_asset_core::conventions::GridMode;

dispatch!(
    /// Hash-grid encoding of lanes `0..batch.n` (`batch.u` -> `batch.enc`).
    encode => encode_generic(m: &CpuModel, batch: &mut Batch)
);
dispatch!(
    /// The encoder's corner indices at one level (`batch.u` -> `out`).
    level_indices => level_indices_generic(m: &CpuModel, batch: &mut Batch, l: usize, out: &mut [[u32; 8]])
);
dispatch!(
    /// Corner indices and weights of up to `LANES` positions at one level (the public
    /// [`crate::corners`] kernel).
    corners => corners_of_lanes(mode: GridMode, lv: Level, t: u32, u: &[Vec3], idx: &mut [[u32; LANES]; 8], wts: &mut [[f32; LANES]; 8])
);
dispatch!(
    /// Spatial MLP (`batch.enc` -> `batch.s`).
    spatial => spatial_generic(m: &CpuModel, batch: &mut Batch)
);
dispatch!(
    /// View-dependent MLP (`batch.z` -> `batch.v`).
    vdep => vdep_generic(m: &CpuModel, batch: &mut Batch)
);

#[cfg(test)]
mod tests {
    use super::*;

    const CMPS: [Cmp; 4] = [Cmp::Lt, Cmp::Le, Cmp::Gt, Cmp::Ne];

    /// Every comparison's mask and a select under each mask, from one instantiation.
    struct Masks {
        a: [f32; 8],
        b: [f32; 8],
    }

    fn masks<const AVX: bool>(a: &[f32; 8], b: &[f32; 8]) -> ([u32; 4], [[u32; 8]; 4]) {
        let m = CMPS.map(|c| lane_mask::<AVX>(a, c, b));
        let sel = m.map(|m| lane_select::<AVX>(m, a, b).map(f32::to_bits));
        (m, sel)
    }

    impl Avx2Work for Masks {
        type Output = ([u32; 4], [[u32; 8]; 4]);
        #[inline(always)]
        fn run(self) -> Self::Output {
            masks::<true>(&self.a, &self.b)
        }
    }

    /// The AVX2 masks and blends are the generic ones, which are Rust's comparisons lane by
    /// lane: NaN on either side, signed zeros and infinities included.
    #[test]
    fn lane_masks_are_rusts_comparisons_on_both_paths() {
        let a = [1.0, f32::NAN, 0.0, -0.0, f32::INFINITY, 2.0, -3.0, f32::NAN];
        let b = [
            2.0,
            1.0,
            -0.0,
            0.0,
            f32::INFINITY,
            f32::NAN,
            -3.0,
            f32::NEG_INFINITY,
        ];
        let (m, sel) = masks::<false>(&a, &b);
        for (c, &mask) in CMPS.iter().zip(&m) {
            for l in 0..8 {
                let holds = match c {
                    Cmp::Lt => a[l] < b[l],
                    Cmp::Le => a[l] <= b[l],
                    Cmp::Gt => a[l] > b[l],
                    Cmp::Ne => a[l] != b[l],
                };
                assert_eq!(mask >> l & 1 == 1, holds, "lane {l}");
            }
        }
        for (mask, sel) in m.iter().zip(&sel) {
            for l in 0..8 {
                let want = if mask >> l & 1 == 1 { a[l] } else { b[l] };
                assert_eq!(sel[l], want.to_bits(), "lane {l}");
            }
        }
        if fma_available() {
            assert_eq!(with_avx2(Masks { a, b }), (m, sel));
        }
    }
}
