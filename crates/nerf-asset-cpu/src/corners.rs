//! The encoder's corner kernel for code outside this backend: the trainer (nerf-asset-fit)
//! gathers from and scatters into its f32 table with the corner indices and weights the CPU
//! encoder computes, so the render and the training share one kernel instead of two copies
//! of SEMANTICS.md section 4.
//!
//! Positions go in batches of up to [`LANES`], one level at a time ([`CornerLanes::compute`]);
//! the results are corner-major, so callers can prefetch every lane's rows ([`prefetch`])
//! before they blend or scatter. The vectorized and generic paths give the same bits.

use glam::Vec3;
use nerf_asset_core::conventions::GridMode;

use crate::prepared::Level;

pub use crate::batch::LANES;

/// One level of a hash grid: its resolution and the constants the corner kernel needs.
#[derive(Debug, Clone, Copy)]
pub struct GridLevel {
    level: Level,
    mode: GridMode,
    table_size: u32,
}

impl GridLevel {
    /// A level of resolution `res` in a table of `table_size` rows of `row_bytes` bytes
    /// (`row_bytes` only decides [`GridLevel::worth_prefetching`]).
    pub fn new(mode: GridMode, res: u32, table_size: u32, row_bytes: u64) -> GridLevel {
        GridLevel {
            level: Level::new(mode, res, table_size, row_bytes),
            mode,
            table_size,
        }
    }

    /// The rows this level can touch exceed what stays in a core's L2: prefetching them
    /// pays (the CPU encoder's rule).
    pub fn worth_prefetching(&self) -> bool {
        self.level.prefetch
    }
}

/// The 8 corner rows (relative to the level's first row) and trilinear weights of up to
/// [`LANES`] positions at one level.
pub struct CornerLanes {
    n: usize,
    idx: Box<[[u32; LANES]; 8]>,
    wts: Box<[[f32; LANES]; 8]>,
}

impl Default for CornerLanes {
    fn default() -> Self {
        CornerLanes::new()
    }
}

impl std::fmt::Debug for CornerLanes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CornerLanes({} lanes)", self.n)
    }
}

impl CornerLanes {
    pub fn new() -> CornerLanes {
        CornerLanes {
            n: 0,
            idx: Box::new([[0; LANES]; 8]),
            wts: Box::new([[0.0; LANES]; 8]),
        }
    }

    /// Corners of `u` (warped positions in [0, 1]^3, at most [`LANES`]) at `level`: the same
    /// values as `reference::vertex_index` and `corner_weight` (tested), computed as the
    /// CPU encoder does (AVX2 when available and `NERF_ASSET_CPU_NO_SIMD` is unset).
    pub fn compute(&mut self, level: &GridLevel, u: &[Vec3]) {
        assert!(u.len() <= LANES, "at most LANES positions a batch");
        self.n = u.len();
        crate::simd::corners(
            crate::simd::fma_available(),
            level.mode,
            level.level,
            level.table_size,
            u,
            &mut self.idx,
            &mut self.wts,
        );
    }

    /// Lanes of the last [`CornerLanes::compute`].
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Row of corner `b` (bit 0 = x, 1 = y, 2 = z) of lane `lane`.
    #[inline(always)]
    pub fn row(&self, lane: usize, b: usize) -> u32 {
        self.idx[b][lane]
    }

    /// Weight of corner `b` of lane `lane`.
    #[inline(always)]
    pub fn weight(&self, lane: usize, b: usize) -> f32 {
        self.wts[b][lane]
    }
}

/// Hints the CPU to fetch the cache line holding `slice[i]` (no effect on results; a no-op
/// when `i` is out of range or off x86-64).
#[inline(always)]
pub fn prefetch<T>(slice: &[T], i: usize) {
    crate::simd::prefetch(slice, i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nerf_asset_core::reference::{corner_vertex, corner_weight, level_coords, vertex_index};

    #[test]
    fn corners_are_the_reference_in_both_modes_and_instruction_sets() {
        let u: Vec<Vec3> = (0..LANES - 3)
            .map(|i| {
                let t = i as f32 / (LANES - 4) as f32;
                Vec3::new(t, (t * 7.3).fract(), (1.0 - t * 3.1).rem_euclid(1.0))
            })
            .collect();
        for mode in [GridMode::UniformHash, GridMode::Tcnn] {
            for (res, t) in [(16, 1 << 14), (40, 1 << 14), (512, 1 << 19), (7, 300)] {
                let level = GridLevel::new(mode, res, t, 8);
                let mut lanes = CornerLanes::new();
                lanes.compute(&level, &u);
                assert_eq!(lanes.len(), u.len());
                // The generic path, whatever the dispatch chose above.
                let mut idx = [[0u32; LANES]; 8];
                let mut wts = [[0.0f32; LANES]; 8];
                let lv = level.level;
                crate::simd::corners(false, mode, lv, t, &u, &mut idx, &mut wts);
                for (s, &us) in u.iter().enumerate() {
                    let (c, w) = level_coords(mode, us, res);
                    for b in 0..8 {
                        let want = vertex_index(mode, corner_vertex(c, b), res, t);
                        assert_eq!(
                            lanes.row(s, b),
                            want,
                            "{mode:?} R {res} lane {s} corner {b}"
                        );
                        assert_eq!(lanes.weight(s, b).to_bits(), corner_weight(w, b).to_bits());
                        assert_eq!(idx[b][s], want);
                        assert_eq!(wts[b][s].to_bits(), corner_weight(w, b).to_bits());
                    }
                }
            }
        }
    }
}
