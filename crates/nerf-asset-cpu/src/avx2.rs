//! Running a caller's hot loop compiled for AVX2 + FMA + F16C when the CPU has them (and
//! `NERF_ASSET_CPU_NO_SIMD` is unset), else as generic x86-64 code: the dispatch the backend's
//! own lane loops use, for the trainer's MLP chunks and lazy Adam. The code inside must be
//! `#[inline(always)]` down to its loops to be compiled for the features, and it gets the same
//! results either way: nothing fuses a multiply-add that the code does not write as one.

pub use crate::simd::Avx2Work;

/// `work.run()`, inside a function compiled for AVX2 + FMA + F16C when they are available.
#[inline(always)]
pub fn run<W: Avx2Work>(work: W) -> W::Output {
    if crate::simd::fma_available() {
        crate::simd::with_avx2(work)
    } else {
        work.run()
    }
}
