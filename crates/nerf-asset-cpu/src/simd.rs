//! Runtime CPU feature dispatch: the only module allowed `unsafe`.
//!
//! CI builds for generic x86-64, so the hot loops are written once as `#[inline(always)]`
//! generic code (`FMA = false`: separate multiply and add, SSE2 autovectorized) and
//! instantiated a second time inside a `#[target_feature(enable = "avx2,fma")]` function
//! (`FMA = true`: `mul_add`, AVX2). Calling a target-feature function is `unsafe` only
//! because the CPU must support the features; [`fma_available`] checks that at run time
//! before the single call site in [`dispatch!`]. SEMANTICS.md section 5 allows FMA, and both
//! paths accumulate in the same order.
#![allow(unsafe_code)]

use std::sync::OnceLock;

/// True when the CPU has AVX2 and FMA and `NERF_ASSET_CPU_NO_SIMD` is unset.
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

/// Defines `pub(crate) fn $name(fma: bool, args..)` calling `$generic::<true>` compiled with
/// AVX2 + FMA when `fma` is set (the caller obtained it from [`fma_available`]), else
/// `$generic::<false>`.
macro_rules! dispatch {
    ($(#[$meta:meta])* $name:ident => $generic:ident ( $($arg:ident : $ty:ty),* $(,)? )) => {
        $(#[$meta])*
        pub(crate) fn $name(fma: bool, $($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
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

use crate::batch::{encode_generic, spatial_generic, vdep_generic, Batch};
use crate::prepared::CpuModel;

dispatch!(
    /// Hash-grid encoding of lanes `0..batch.n` (`batch.u` -> `batch.enc`).
    encode => encode_generic(m: &CpuModel, batch: &mut Batch)
);
dispatch!(
    /// Spatial MLP (`batch.enc` -> `batch.s`).
    spatial => spatial_generic(m: &CpuModel, batch: &mut Batch)
);
dispatch!(
    /// View-dependent MLP (`batch.z` -> `batch.v`).
    vdep => vdep_generic(m: &CpuModel, batch: &mut Batch)
);
