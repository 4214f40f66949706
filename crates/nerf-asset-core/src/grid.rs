//! SEMANTICS.md section 8 as scalar reference functions: grid node positions, storage order,
//! continuous index, trilinear sampling of the u8 grids, occupancy and the distance value.
//!
//! The GPU transcribes these; the CPU backend calls them directly. Every formula is written
//! in the operation order of the document, so both backends round the same way.

use glam::Vec3;

use crate::conventions::{GridAlign, GridOrder};
use crate::reference::{corner_weight, grid_index};

/// Where a u8 grid sits: its shape, conventions and the asset-frame bbox it spans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeometry {
    pub shape: [usize; 3],
    pub order: GridOrder,
    pub align: GridAlign,
    pub bbox_min: Vec3,
    pub bbox_max: Vec3,
}

/// The 8 nodes surrounding a point: lower and upper node per axis and the fractional weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCell {
    pub lo: [usize; 3],
    pub hi: [usize; 3],
    pub frac: Vec3,
}

impl GridCell {
    /// Node of corner `b` (bit 0 = x, bit 1 = y, bit 2 = z), as for the hash grid.
    #[inline]
    pub fn corner(&self, b: usize) -> [usize; 3] {
        let pick = |bit: usize, a: usize| {
            if b >> bit & 1 == 1 {
                self.hi[a]
            } else {
                self.lo[a]
            }
        };
        [pick(0, 0), pick(1, 1), pick(2, 2)]
    }
}

impl GridGeometry {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// True for a grid without nodes (never for a prepared model).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Flat storage index of node (i, j, k) under `grid_order`.
    #[inline]
    pub fn index(&self, n: [usize; 3]) -> usize {
        grid_index(self.order, self.shape, n[0], n[1], n[2])
    }

    /// Inverse of [`GridGeometry::index`]: the node stored at flat index `idx`.
    #[inline]
    pub fn unflatten(&self, idx: usize) -> [usize; 3] {
        let [nx, ny, nz] = self.shape;
        match self.order {
            GridOrder::C => [idx / (ny * nz), idx / nz % ny, idx % nz],
            GridOrder::F => [idx % nx, idx / nx % ny, idx / (nx * ny)],
        }
    }

    /// Asset-frame position of node (i, j, k) under `grid_align`:
    /// node: `bbox_min + ijk / (N - 1) * extent` (N = 1 puts the node at bbox_min);
    /// cell: `bbox_min + (ijk + 0.5) / N * extent`.
    #[inline]
    pub fn node_position(&self, n: [usize; 3]) -> Vec3 {
        let extent = self.bbox_max - self.bbox_min;
        let ijk = Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32);
        let u = match self.align {
            GridAlign::Node => ijk / self.shape_minus_one().max(Vec3::ONE),
            GridAlign::Cell => (ijk + Vec3::splat(0.5)) / self.shape_f32(),
        };
        self.bbox_min + u * extent
    }

    fn shape_f32(&self) -> Vec3 {
        Vec3::new(
            self.shape[0] as f32,
            self.shape[1] as f32,
            self.shape[2] as f32,
        )
    }

    fn shape_minus_one(&self) -> Vec3 {
        self.shape_f32() - Vec3::ONE
    }

    /// Continuous index of `p`: `(p - bbox_min) / extent * (N - 1)` (node) or `* N - 0.5`
    /// (cell), clamped to `[0, N - 1]` per axis as `min(max(g, 0), N - 1)`.
    #[inline]
    pub fn continuous_index(&self, p: Vec3) -> Vec3 {
        self.continuous_index_of_unit(self.unit(p))
    }

    /// `(p - bbox_min) / extent`: the first half of [`GridGeometry::continuous_index`], the
    /// same for every grid over one bbox (a marcher computes it once for both grids).
    #[inline]
    pub fn unit(&self, p: Vec3) -> Vec3 {
        (p - self.bbox_min) / (self.bbox_max - self.bbox_min)
    }

    /// The continuous index of the unit coordinate `u` ([`GridGeometry::unit`]).
    #[inline]
    pub fn continuous_index_of_unit(&self, u: Vec3) -> Vec3 {
        let g = match self.align {
            GridAlign::Node => u * self.shape_minus_one(),
            GridAlign::Cell => u * self.shape_f32() - Vec3::splat(0.5),
        };
        g.max(Vec3::ZERO).min(self.shape_minus_one())
    }

    /// The 8 nodes around continuous index `g` (upper index clamped to N - 1).
    #[inline]
    pub fn cell(&self, g: Vec3) -> GridCell {
        // g >= 0 after the clamp, so truncation is floor (and avoids a libm call).
        let lo = [floor_index(g.x), floor_index(g.y), floor_index(g.z)];
        let f = Vec3::new(lo[0] as f32, lo[1] as f32, lo[2] as f32);
        let hi = [
            (lo[0] + 1).min(self.shape[0] - 1),
            (lo[1] + 1).min(self.shape[1] - 1),
            (lo[2] + 1).min(self.shape[2] - 1),
        ];
        GridCell {
            lo,
            hi,
            frac: g - f,
        }
    }

    /// The q of the 8 nodes in corner order.
    #[inline]
    pub fn corner_qs(&self, data: &[u8], cell: &GridCell) -> [u8; 8] {
        std::array::from_fn(|b| data[self.index(cell.corner(b))])
    }

    /// Trilinear blend of `q / 255` over the 8 nodes, corners summed in order 0..7 from 0.
    #[inline]
    pub fn sample_unit(&self, data: &[u8], cell: &GridCell) -> f32 {
        blend_unit(&self.corner_qs(data, cell), cell.frac)
    }

    /// Largest q of the 8 nodes.
    #[inline]
    pub fn max_q(&self, data: &[u8], cell: &GridCell) -> u8 {
        self.corner_qs(data, cell).into_iter().max().unwrap_or(0)
    }
}

/// `v as usize` for the clamped continuous index `0 <= v <= N - 1` through `i32`: x86 has
/// a signed conversion but no unsigned one, so `as usize`'s saturation costs a dozen
/// instructions where this costs a few (the march takes six a step). Equal for
/// `0 <= v < 2^31`; a grid axis is far shorter.
#[inline(always)]
fn floor_index(v: f32) -> usize {
    (v as i32).max(0) as usize
}

/// Trilinear blend of `q / 255` of the 8 corner values (corner order), summed in order from 0.
#[inline]
pub fn blend_unit(qs: &[u8; 8], frac: Vec3) -> f32 {
    blend_units(&unit_values(qs), frac)
}

/// `q / 255` for every q, computed once (a division per corner per cell costs the march
/// more than a load from this 1 KiB table; the values are the same f32 divisions).
static UNIT_OF_Q: [f32; 256] = {
    let mut t = [0.0f32; 256];
    let mut q = 0;
    while q < 256 {
        t[q] = q as f32 / 255.0;
        q += 1;
    }
    t
};

/// `q / 255` of each corner value.
#[inline]
pub fn unit_values(qs: &[u8; 8]) -> [f32; 8] {
    qs.map(|q| UNIT_OF_Q[q as usize])
}

/// [`blend_unit`] of corner values already divided by 255 ([`unit_values`]): the same
/// operations, for a caller that keeps a cell's values across steps.
#[inline]
pub fn blend_units(units: &[f32; 8], frac: Vec3) -> f32 {
    let mut acc = 0.0f32;
    for (b, &u) in units.iter().enumerate() {
        acc += corner_weight(frac, b) * u;
    }
    acc
}

/// Section 8 occupancy of a point whose 8 surrounding density nodes have largest q `max_q`.
#[inline]
pub fn occupied(max_q: u8, q_tau: u32) -> bool {
    max_q as u32 >= q_tau
}

/// Section 8 distance value from the trilinear sample `s` of `q / 255`: `distance_max * (s * s)`.
#[inline]
pub fn distance_value(distance_max: f32, s: f32) -> f32 {
    distance_max * (s * s)
}

/// Section 8 density value from the trilinear sample `s` of `q / 255`: `density_max * s`.
#[inline]
pub fn density_value(density_max: f32, s: f32) -> f32 {
    density_max * s
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A grid over the default box [-1, 1]^3 (also used by the skip blocks' tests).
    pub(crate) fn geom(shape: [usize; 3], order: GridOrder, align: GridAlign) -> GridGeometry {
        GridGeometry {
            shape,
            order,
            align,
            bbox_min: Vec3::splat(-1.0),
            bbox_max: Vec3::splat(1.0),
        }
    }

    #[test]
    fn the_unit_table_is_the_division() {
        for q in 0..=255u8 {
            assert_eq!(
                unit_values(&[q; 8])[3].to_bits(),
                (q as f32 / 255.0).to_bits()
            );
        }
    }

    #[test]
    fn unflatten_inverts_index_for_both_orders() {
        for order in [GridOrder::C, GridOrder::F] {
            let g = geom([2, 3, 5], order, GridAlign::Node);
            for idx in 0..g.len() {
                assert_eq!(g.index(g.unflatten(idx)), idx);
            }
        }
    }

    #[test]
    fn node_positions_and_continuous_index_agree() {
        for align in [GridAlign::Node, GridAlign::Cell] {
            let g = geom([5, 4, 3], GridOrder::C, align);
            for n in [[0, 0, 0], [4, 3, 2], [2, 1, 1]] {
                let p = g.node_position(n);
                let c = g.continuous_index(p);
                for a in 0..3 {
                    assert!((c[a] - n[a] as f32).abs() < 1e-5, "{align:?} {n:?} {c}");
                }
            }
        }
        // Node alignment puts the last node on bbox_max, cell alignment half a cell inside.
        let g = geom([5, 5, 5], GridOrder::C, GridAlign::Node);
        assert_eq!(g.node_position([4, 4, 4]), Vec3::ONE);
        let g = geom([4, 4, 4], GridOrder::C, GridAlign::Cell);
        assert_eq!(g.node_position([0, 0, 0]), Vec3::splat(-0.75));
        // Outside the box the index clamps.
        assert_eq!(g.continuous_index(Vec3::splat(5.0)), Vec3::splat(3.0));
        assert_eq!(g.continuous_index(Vec3::splat(-1.0)), Vec3::ZERO);
    }

    #[test]
    fn trilinear_blend_of_a_hand_grid() {
        // 2x2x2 grid, q = 255 only at node (1, 0, 0): the sample is the x weight times the y, z weights.
        let g = geom([2, 2, 2], GridOrder::C, GridAlign::Node);
        let mut data = vec![0u8; 8];
        data[g.index([1, 0, 0])] = 255;
        let p = Vec3::new(0.5, -0.5, -1.0); // g = (0.75, 0.25, 0)
        let cell = g.cell(g.continuous_index(p));
        let s = g.sample_unit(&data, &cell);
        assert!((s - 0.75 * 0.75 * 1.0).abs() < 1e-6, "{s}");
        assert_eq!(g.max_q(&data, &cell), 255);
        assert!(occupied(255, 255) && !occupied(254, 255) && !occupied(255, 256));
        assert_eq!(distance_value(2.0, 0.5), 0.5);
        assert_eq!(density_value(10.0, 0.5), 5.0);
        // At the upper face the upper index clamps to N - 1 and the point is the node itself.
        let cell = g.cell(g.continuous_index(Vec3::new(1.0, -1.0, -1.0)));
        assert_eq!(cell.lo, [1, 0, 0]);
        assert_eq!(cell.hi, [1, 1, 1]);
        assert_eq!(g.sample_unit(&data, &cell), 1.0);
    }
}
