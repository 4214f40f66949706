//! Skip blocks: one coarse occupancy level over the density grid (instant-ngp marches
//! through a multi-scale occupancy bitfield), so that the march of SEMANTICS.md section 9
//! decides most occupancy skips without reading the density grid (8 nodes of a 128 MiB
//! grid at full size, against one bit of 256 KiB). Measured on the full-size sphere the gain
//! is small (about 2%, BENCHMARKS.md): a ray caches its cell and a tile's rays are coherent,
//! so those reads mostly hit the cache there.
//!
//! The density grid's cells (the lower node `lo` of a point's 8 nodes, section 8, `lo` in
//! `[0, N - 1]` per axis) are grouped in blocks of [`BLOCK`]^3, one bit each: a block is
//! *empty* when no node of any of its cells is occupied (`q >= q_tau`). Every point whose
//! cell lies in an empty block is unoccupied, so a backend that finds a step's block empty
//! skips the step exactly as the per-cell test would: samples, images and statistics are
//! bit-identical with and without blocks. A 512^3 grid has 128^3 blocks of 4^3 cells.
//!
//! (Tried and dropped: a second bit for "the distance skip cannot jump anywhere in the
//! block", to cross such blocks without the distance lookup too. On the full-size sphere no
//! block had both bits: a block's distance-grid footprint reaches beyond the band where the
//! distance skip stops jumping.)

use crate::conventions::GridOrder;
use crate::Model;
use nerf_asset_format::Grid;

/// Density cells per block side.
pub const BLOCK: usize = 4;

/// The empty blocks of one prepared model's density grid.
#[derive(Debug, Clone, PartialEq)]
pub struct SkipBlocks {
    /// Blocks per axis, `ceil(N / BLOCK)` of the density grid's shape.
    pub dims: [usize; 3],
    /// Block `(bx, by, bz)` is number `n = (bx * dims[1] + by) * dims[2] + bz`; it is empty
    /// when bit `n % 32` of `words[n / 32]` is set.
    pub words: Vec<u32>,
}

impl SkipBlocks {
    /// The empty blocks of `model`'s density grid under its `q_tau` and `grid_order`.
    pub fn new(model: &Model) -> SkipBlocks {
        SkipBlocks::build(&model.density, model.conventions.grid_order, model.q_tau)
    }

    fn build(grid: &Grid, order: GridOrder, q_tau: u32) -> SkipBlocks {
        let dims = grid.shape.map(|n| n.div_ceil(BLOCK));
        let ranges: [Vec<(usize, usize)>; 3] = std::array::from_fn(|a| node_ranges(grid.shape[a]));
        let occupied = any_at_least(&grid.data, grid.shape, order, &ranges, q_tau);
        let mut words = vec![0u32; occupied.len().div_ceil(32)];
        for (n, &occ) in occupied.iter().enumerate() {
            words[n / 32] |= (!occ as u32) << (n % 32);
        }
        SkipBlocks { dims, words }
    }

    /// Block of density cell `lo`.
    #[inline]
    pub fn block_of(lo: [usize; 3]) -> [usize; 3] {
        lo.map(|v| v / BLOCK)
    }

    /// Whether block `b` is empty.
    #[inline]
    pub fn is_empty(&self, b: [usize; 3]) -> bool {
        let n = (b[0] * self.dims[1] + b[1]) * self.dims[2] + b[2];
        self.words[n / 32] >> (n % 32) & 1 == 1
    }
}

/// Per block along an axis of `n` nodes: the nodes its cells touch,
/// `[b B, min(b B + B, n - 1)]` (a cell's upper node is clamped to `n - 1`).
fn node_ranges(n: usize) -> Vec<(usize, usize)> {
    (0..n.div_ceil(BLOCK))
        .map(|b| (b * BLOCK, (b * BLOCK + BLOCK).min(n - 1)))
        .collect()
}

/// Per block `ranges[0][bx] x ranges[1][by] x ranges[2][bz]` (inclusive node ranges) of a
/// grid of logical `shape` stored in `order`: whether any node holds at least `threshold`.
/// Block order `(bx * ny + by) * nz + bz`. Per block row of the two slower storage axes, the
/// element-wise maximum of its storage rows (vectorized), then one pass along the row;
/// slabs of blocks on the slowest axis run on separate threads.
fn any_at_least(
    data: &[u8],
    shape: [usize; 3],
    order: GridOrder,
    ranges: &[Vec<(usize, usize)>; 3],
    threshold: u32,
) -> Vec<bool> {
    // Storage axes, slowest first, as logical axis numbers.
    let axes = match order {
        GridOrder::C => [0, 1, 2],
        GridOrder::F => [2, 1, 0],
    };
    let [_, s1, s2] = axes.map(|a| shape[a]);
    let [r0, r1, r2] = axes.map(|a| &ranges[a]);
    let nb = [r0.len(), r1.len(), r2.len()];
    let mut hit = vec![false; nb[0] * nb[1] * nb[2]];
    if threshold > 255 {
        return hit;
    }
    let t = threshold as u8;
    // One slab of blocks (a `b0`) at a time; slabs are independent, so a few threads share
    // them (a full-size grid is a 128 MiB pass).
    let slab = nb[1] * nb[2];
    let one_slab = |b0: usize, out: &mut [bool], acc: &mut [u8]| {
        let (lo0, hi0) = r0[b0];
        for (b1, &(lo1, hi1)) in r1.iter().enumerate() {
            acc.fill(0);
            for i0 in lo0..=hi0 {
                for i1 in lo1..=hi1 {
                    let row = &data[(i0 * s1 + i1) * s2..][..s2];
                    for (a, &q) in acc.iter_mut().zip(row) {
                        *a = (*a).max(q);
                    }
                }
            }
            for (o, &(lo, hi)) in out[b1 * nb[2]..][..nb[2]].iter_mut().zip(r2) {
                *o = acc[lo..=hi].iter().any(|&q| q >= t);
            }
        }
    };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(8));
    let per_thread = nb[0].div_ceil(threads).max(1);
    if slab > 0 {
        std::thread::scope(|s| {
            for (part, chunk) in hit.chunks_mut(per_thread * slab).enumerate() {
                s.spawn(move || {
                    let mut acc = vec![0u8; s2];
                    for (k, out) in chunk.chunks_mut(slab).enumerate() {
                        one_slab(part * per_thread + k, out, &mut acc);
                    }
                });
            }
        });
    }
    match order {
        GridOrder::C => hit,
        // Storage blocks are (bz, by, bx): transpose to logical block order.
        GridOrder::F => {
            let [nz, ny, nx] = nb;
            let mut out = vec![false; hit.len()];
            for bz in 0..nz {
                for by in 0..ny {
                    for bx in 0..nx {
                        out[(bx * ny + by) * nz + bz] = hit[(bz * ny + by) * nx + bx];
                    }
                }
            }
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::GridAlign;
    use crate::grid::occupied;
    use crate::grid::tests::geom;
    use glam::Vec3;
    use proptest::prelude::*;

    /// Sparse runs of high values in a zero grid.
    fn sparse_grid(shape: [usize; 3], seed: u64) -> Grid {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut next = move || rng.gen::<u32>() as usize;
        let n: usize = shape.iter().product();
        let mut data = vec![0u8; n];
        for _ in 0..3 {
            let c = next() % n;
            for d in 0..6 {
                if let Some(v) = data.get_mut(c + d) {
                    *v = (150 + next() % 106) as u8;
                }
            }
        }
        Grid {
            shape,
            data,
            max: 10.0,
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// No point whose cell lies in an empty block is occupied (section 8's per-point
        /// test), for any shape, order and alignment, inside and beyond the box.
        #[test]
        fn an_empty_block_holds_no_occupied_point(
            shape in prop::array::uniform3(1usize..23),
            f_order in any::<bool>(),
            cell_align in any::<bool>(),
            q_tau in 140u32..257,
            seed in any::<u64>(),
        ) {
            let order = if f_order { GridOrder::F } else { GridOrder::C };
            let align = if cell_align { GridAlign::Cell } else { GridAlign::Node };
            let grid = sparse_grid(shape, seed);
            let blocks = SkipBlocks::build(&grid, order, q_tau);
            let g = geom(shape, order, align);
            let n = 31;
            let (mut empty, mut points) = (0, 0);
            for i in 0..n * n * n {
                let ijk = Vec3::new((i / (n * n)) as f32, (i / n % n) as f32, (i % n) as f32);
                let p = Vec3::splat(-1.05) + (ijk + Vec3::splat(0.37)) / n as f32 * 2.1;
                let cell = g.cell(g.continuous_index(p));
                points += 1;
                if blocks.is_empty(SkipBlocks::block_of(cell.lo)) {
                    empty += 1;
                    prop_assert!(!occupied(g.max_q(&grid.data, &cell), q_tau), "occupied point {} in an empty block", p);
                }
            }
            // With q_tau = 256 nothing is occupied: every block is empty.
            if q_tau == 256 {
                prop_assert_eq!(empty, points);
            }
        }
    }

    #[test]
    fn exactly_the_blocks_around_an_occupied_node_are_not_empty() {
        // Node 16 of a 32^3 grid touches cells 15 and 16: blocks 3 and 4 on each axis.
        let mut grid = sparse_grid([32; 3], 1);
        grid.data.fill(0);
        grid.data[(16 * 32 + 16) * 32 + 16] = 255;
        let blocks = SkipBlocks::build(&grid, GridOrder::C, 200);
        assert_eq!(blocks.dims, [8, 8, 8]);
        for b in 0..512 {
            let bb = [b / 64, b / 8 % 8, b % 8];
            let near = bb.iter().all(|&v| v == 3 || v == 4);
            assert_eq!(blocks.is_empty(bb), !near, "block {bb:?}");
        }
        // Below the threshold it is empty space.
        let blocks = SkipBlocks::build(&grid, GridOrder::C, 256);
        assert!((0..512).all(|b| blocks.is_empty([b / 64, b / 8 % 8, b % 8])));
        // A node on the last face (31) touches cell 30 and the clamped cell 31: block 7 only.
        grid.data.fill(0);
        grid.data[(31 * 32 + 31) * 32 + 31] = 255;
        let blocks = SkipBlocks::build(&grid, GridOrder::C, 200);
        for b in 0..512 {
            let bb = [b / 64, b / 8 % 8, b % 8];
            assert_eq!(blocks.is_empty(bb), bb != [7, 7, 7], "block {bb:?}");
        }
    }

    #[test]
    fn f_order_gives_the_blocks_of_the_same_logical_grid() {
        let c = sparse_grid([9, 5, 14], 7);
        let (gc, gf) = (
            geom(c.shape, GridOrder::C, GridAlign::Node),
            geom(c.shape, GridOrder::F, GridAlign::Node),
        );
        let mut f = c.clone();
        for idx in 0..c.data.len() {
            f.data[gf.index(gc.unflatten(idx))] = c.data[idx];
        }
        let bc = SkipBlocks::build(&c, GridOrder::C, 150);
        assert_eq!(bc, SkipBlocks::build(&f, GridOrder::F, 150));
        assert!(bc.words.iter().any(|&w| w != 0));
    }
}
