//! The section 9 march of [`W`] rays at once, one ray per SIMD lane.
//!
//! A march step is a long chain of dependent operations (sample point, unit coordinate,
//! continuous index, cell, trilinear distance, jump test, occupancy cell), so one ray at a
//! time is latency bound. Here every step is written as loops over [`W`] lanes of plain
//! arrays, which the compiler vectorizes (AVX2 when the CPU has it, see
//! [`crate::simd::with_avx2`]; SSE2 otherwise). Each lane performs the same IEEE operations in
//! the same order as the scalar [`super::step`] (no fused multiply-add anywhere), so the steps,
//! samples, counters and pixels are bit-identical to it: only the bookkeeping differs. What
//! lanes do rarely (a new grid cell's corner values, a sample, the end of a ray) is scalar,
//! and only for the lanes that do it: the per-lane conditions are bit masks (one compare and
//! one movemask each with AVX, [`crate::simd::lane_mask`]). Written as per-lane `bool`s, the
//! compiler branched on every lane for every condition: the demo torus rendered a fifth slower.
//!
//! Rounds work as in [`super::march_group`]: each live ray is taken to its next sample once
//! per round; a lane whose ray reaches a sample or ends takes the next ray of the round.

use glam::Vec3;
use nerf_asset_core::grid::{occupied, unit_values, GridGeometry};
use nerf_asset_core::{GridAlign, RenderStats, SkipBlocks};

use super::{end_round, evaluate, start_rounds, Job, Ray, Scratch};
use crate::batch::LANES;
use crate::simd::{lane_mask, lane_select, Cmp};

/// Rays marched side by side: one AVX2 register of f32.
const W: usize = 8;
/// A lower node no cell has: the lane must look its cell up.
pub(super) const NO_NODE: f32 = -1.0;

/// What a step needs of one grid, as per-axis constants: `g = u * a - b` before the clamp
/// (`a = N - 1, b = 0` for node alignment, `a = N, b = 0.5` for cell; `x - 0 == x`, so node
/// alignment rounds as `u * (N - 1)` does) and the clamp bound `N - 1`.
struct Axes {
    a: [f32; 3],
    b: f32,
    top: [f32; 3],
    /// Flat-index step per axis under the grid order, and the last node per axis.
    stride: [usize; 3],
    last: [usize; 3],
}

impl Axes {
    fn new(g: &GridGeometry) -> Axes {
        let n = g.shape.map(|v| v as f32);
        let (a, b) = match g.align {
            GridAlign::Node => (n.map(|v| v - 1.0), 0.0),
            GridAlign::Cell => (n, 0.5),
        };
        Axes {
            a,
            b,
            top: n.map(|v| v - 1.0),
            stride: [0, 1, 2].map(|a| g.index(unit_step(a)) - g.index([0; 3])),
            last: g.shape.map(|v| v - 1),
        }
    }

    /// Flat index of lane `l`'s lower node.
    #[inline(always)]
    fn base(&self, lo: &[[f32; W]; 3], l: usize) -> usize {
        (0..3).map(|a| node_of(lo[a][l]) * self.stride[a]).sum()
    }

    /// The q of the 8 nodes of lane `l`'s cell (lower nodes `lo`) in corner order, as
    /// `GridGeometry::corner_qs` reads them (the upper node clamped to N - 1).
    #[inline(always)]
    fn corner_qs(&self, data: &[u8], lo: &[[f32; W]; 3], l: usize) -> [u8; 8] {
        let node = [0, 1, 2].map(|a| node_of(lo[a][l]));
        let base = self.base(lo, l);
        let up = [0, 1, 2].map(|a| {
            if node[a] < self.last[a] {
                self.stride[a]
            } else {
                0
            }
        });
        std::array::from_fn(|b| {
            data[base + (b & 1) * up[0] + (b >> 1 & 1) * up[1] + (b >> 2 & 1) * up[2]]
        })
    }

    /// Lower node per axis (as f32: the truncation of an f32 is exact) and fractional
    /// position of the clamped continuous index of unit coordinates `u`, as
    /// `GridGeometry::continuous_index_of_unit` and `cell` compute them.
    #[inline(always)]
    fn locate<const AVX: bool>(
        &self,
        u: &[[f32; W]; 3],
        lo: &mut [[f32; W]; 3],
        frac: &mut [[f32; W]; 3],
    ) {
        for a in 0..3 {
            for l in 0..W {
                let v = (u[a][l] * self.a[a] - self.b).max(0.0).min(self.top[a]);
                let n = truncate::<AVX>(v);
                lo[a][l] = n;
                frac[a][l] = v - n;
            }
        }
    }
}

/// A lower node held as f32 (a whole number in `[0, N - 1]`) as an index: through `i32`,
/// which x86 converts in one instruction (`as usize` saturates, a dozen; the profile of the
/// demo torus put a twentieth of the render on that line).
#[inline(always)]
fn node_of(v: f32) -> usize {
    v as i32 as usize
}

/// The node one step along axis `a` from the origin.
fn unit_step(a: usize) -> [usize; 3] {
    let mut n = [0; 3];
    n[a] = 1;
    n
}

/// `v as i32 as f32` for `0 <= v < 2^31`: one rounding instruction with AVX (the integer
/// conversion's saturation does not vectorize), the conversion otherwise (SSE2 has no
/// rounding instruction; `trunc` would be a libm call).
#[inline(always)]
fn truncate<const AVX: bool>(v: f32) -> f32 {
    if AVX {
        v.trunc()
    } else {
        v as i32 as f32
    }
}

/// The lanes whose lower node differs on any axis from the one they looked up last.
#[inline(always)]
fn moved_cells<const AVX: bool>(lo: &[[f32; W]; 3], seen: &[[f32; W]; 3]) -> u32 {
    lane_mask::<AVX>(&lo[0], Cmp::Ne, &seen[0])
        | lane_mask::<AVX>(&lo[1], Cmp::Ne, &seen[1])
        | lane_mask::<AVX>(&lo[2], Cmp::Ne, &seen[2])
}

/// `mask` with lane `l`'s bit set to `on`.
#[inline(always)]
fn with_lane(mask: u32, l: usize, on: bool) -> u32 {
    mask & !(1 << l) | (on as u32) << l
}

/// The lowest lane of `mask`, cleared from it.
#[inline(always)]
fn take_lane(mask: &mut u32) -> usize {
    let l = mask.trailing_zeros() as usize;
    *mask &= *mask - 1;
    l
}

/// The rays in the lanes and what each has looked up (a lane's entries mean something only
/// while the march's `live` mask has its bit).
struct Lanes {
    ray: [u32; W],
    o: [[f32; W]; 3],
    d: [[f32; W]; 3],
    t: [f32; W],
    t1: [f32; W],
    /// Lower node of the distance cell last looked up (-1: none).
    dist_lo: [[f32; W]; 3],
    /// Corner values `q / 255` of the lane's distance cell, corner-major.
    dist_units: [[f32; W]; 8],
    occ_lo: [[f32; W]; 3],
    /// Bit `l`: lane `l`'s density cell is occupied.
    occ: u32,
}

impl Lanes {
    fn load(&mut self, l: usize, r: u32, scr: &Scratch) {
        let ray = &scr.rays[r as usize];
        self.ray[l] = r;
        for a in 0..3 {
            self.o[a][l] = ray.o[a];
            self.d[a][l] = ray.d[a];
        }
        self.t[l] = ray.t;
        self.t1[l] = ray.t1;
        // The cells of the ray's last round (-1 before its first), with what they gave.
        for a in 0..3 {
            self.dist_lo[a][l] = ray.lane_lo[0][a];
            self.occ_lo[a][l] = ray.lane_lo[1][a];
        }
        for b in 0..8 {
            self.dist_units[b][l] = ray.dist_units[b];
        }
        self.occ = with_lane(self.occ, l, ray.occ);
    }

    /// Keeps lane `l`'s cells in its ray for the ray's next round.
    fn save(&self, l: usize, ray: &mut Ray) {
        for a in 0..3 {
            ray.lane_lo[0][a] = self.dist_lo[a][l];
            ray.lane_lo[1][a] = self.occ_lo[a][l];
        }
        for b in 0..8 {
            ray.dist_units[b] = self.dist_units[b][l];
        }
        ray.occ = self.occ >> l & 1 == 1;
    }
}

/// Marches rays `0..ng` of the group to completion, [`W`] at a time: the same result as
/// [`super::march_group`], vectorized for AVX2 where the CPU has it.
pub(super) fn march(job: &Job, scr: &mut Scratch, ng: usize, stats: &mut RenderStats) {
    if job.fma && crate::simd::fma_available() {
        crate::simd::with_avx2(Avx2March {
            job,
            scr,
            ng,
            stats,
        });
    } else {
        march_group::<false>(job, scr, ng, stats);
    }
}

/// [`march_group`]`::<true>` as [`crate::simd::Avx2Work`].
struct Avx2March<'a, 'j> {
    job: &'a Job<'j>,
    scr: &'a mut Scratch,
    ng: usize,
    stats: &'a mut RenderStats,
}

impl crate::simd::Avx2Work for Avx2March<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        march_group::<true>(self.job, self.scr, self.ng, self.stats)
    }
}

/// [`march`]'s loop; `AVX` only inside [`crate::simd::with_avx2`] (it picks `trunc`).
#[inline(always)]
pub(super) fn march_group<const AVX: bool>(
    job: &Job,
    scr: &mut Scratch,
    ng: usize,
    stats: &mut RenderStats,
) {
    let m = job.m;
    let c = &m.core;
    let dt = c.dt;
    let half_dt = dt * 0.5;
    let dist_on = job.o.distance_skip;
    let occ_on = job.o.occupancy_skip;
    let dist_axes = Axes::new(&m.distance);
    let occ_axes = Axes::new(&m.density);
    let (lo_box, ext) = (c.bbox_min, c.bbox_max - c.bbox_min);
    let (m_spacing, dist_max) = (c.distance_spacing, c.distance.max);
    let jump_above = m_spacing + dt;

    let mut lanes = Lanes {
        ray: [0; W],
        o: [[0.0; W]; 3],
        d: [[0.0; W]; 3],
        t: [0.0; W],
        t1: [0.0; W],
        dist_lo: [[NO_NODE; W]; 3],
        dist_units: [[0.0; W]; 8],
        occ_lo: [[NO_NODE; W]; 3],
        occ: 0,
    };
    let mut u = [[0.0f32; W]; 3];
    let mut p = [[0.0f32; W]; 3];
    let mut lo = [[0.0f32; W]; 3];
    let mut frac = [[0.0f32; W]; 3];
    let (mut steps, mut jumps, mut skips) = (0u64, 0u64, 0u64);

    start_rounds(scr, ng);
    while !scr.active.is_empty() {
        let mut nl = 0;
        let mut next = 0;
        // Lane masks: bit `l` is lane `l`. `live`: the lane has a ray.
        let mut live = 0u32;
        for l in 0..W {
            if next < scr.active.len() {
                let r = scr.active[next];
                lanes.load(l, r, scr);
                live |= 1 << l;
                next += 1;
            }
        }
        while live != 0 {
            // Also false when either is NaN: such a ray ends too.
            let inside = live & lane_mask::<AVX>(&lanes.t, Cmp::Lt, &lanes.t1);
            // Sample point and unit coordinate (`sample_point`, `GridGeometry::unit`).
            for a in 0..3 {
                for l in 0..W {
                    p[a][l] = lanes.o[a][l] + (lanes.t[l] + half_dt) * lanes.d[a][l];
                    u[a][l] = (p[a][l] - lo_box[a]) / ext[a];
                }
            }
            // Distance skip: the trilinear distance and the jump.
            let mut jump = 0u32;
            let mut t_jump = [0.0f32; W];
            if dist_on {
                dist_axes.locate::<AVX>(&u, &mut lo, &mut frac);
                let mut moved = inside & moved_cells::<AVX>(&lo, &lanes.dist_lo);
                while moved != 0 {
                    let l = take_lane(&mut moved);
                    for a in 0..3 {
                        lanes.dist_lo[a][l] = lo[a][l];
                    }
                    let qs = dist_axes.corner_qs(&c.distance.data, &lo, l);
                    for (b, v) in unit_values(&qs).into_iter().enumerate() {
                        lanes.dist_units[b][l] = v;
                    }
                }
                let mut s = [0.0f32; W];
                for l in 0..W {
                    let (fx, fy, fz) = (frac[0][l], frac[1][l], frac[2][l]);
                    let px = [1.0 - fx, fx];
                    let py = [1.0 - fy, fy];
                    let pz = [1.0 - fz, fz];
                    let mut acc = 0.0f32;
                    for b in 0..8 {
                        acc += px[b & 1] * py[b >> 1 & 1] * pz[b >> 2 & 1] * lanes.dist_units[b][l];
                    }
                    s[l] = dist_max * (acc * acc);
                    t_jump[l] =
                        lanes.t[l] + floor_non_negative::<AVX>((s[l] - m_spacing) / dt) * dt;
                }
                jump = inside & lane_mask::<AVX>(&s, Cmp::Gt, &[jump_above; W]);
            }
            // Occupancy skip, for the lanes that did not jump.
            let mut skip = 0u32;
            if occ_on {
                occ_axes.locate::<AVX>(&u, &mut lo, &mut frac);
                let mut moved = inside & !jump & moved_cells::<AVX>(&lo, &lanes.occ_lo);
                while moved != 0 {
                    let l = take_lane(&mut moved);
                    for a in 0..3 {
                        lanes.occ_lo[a][l] = lo[a][l];
                    }
                    let node = [0, 1, 2].map(|a| node_of(lo[a][l]));
                    let max_q = || {
                        occ_axes
                            .corner_qs(&c.density.data, &lo, l)
                            .into_iter()
                            .max()
                    };
                    let occupied_cell = !job
                        .blocks
                        .is_some_and(|bl| bl.is_empty(SkipBlocks::block_of(node)))
                        && occupied(max_q().unwrap_or(0), c.q_tau);
                    lanes.occ = with_lane(lanes.occ, l, occupied_cell);
                }
                skip = inside & !jump & !lanes.occ;
            }
            // Advance the skipping lanes.
            let mut stepped = [0.0f32; W];
            for l in 0..W {
                stepped[l] = lanes.t[l] + dt;
            }
            let t_next = lane_select::<AVX>(jump, &t_jump, &stepped);
            let skipped = jump | skip;
            // A step too small to change `t` in f32 ends the ray (as `step` does).
            let stuck = skipped & lane_mask::<AVX>(&t_next, Cmp::Le, &lanes.t);
            let advanced = skipped & !stuck;
            lanes.t = lane_select::<AVX>(advanced, &t_next, &lanes.t);
            steps += inside.count_ones() as u64;
            jumps += jump.count_ones() as u64;
            skips += skip.count_ones() as u64;
            // Anything but a skip ends the lane's turn: a sample, or the ray's end.
            let mut event = live & !advanced;
            while event != 0 {
                let l = take_lane(&mut event);
                let r = lanes.ray[l];
                if (inside & !stuck) >> l & 1 == 1 {
                    // A sample to evaluate at this point.
                    let ray = &mut scr.rays[r as usize];
                    ray.t = lanes.t[l];
                    lanes.save(l, ray);
                    scr.pts[nl] = Vec3::new(p[0][l], p[1][l], p[2][l]);
                    scr.lanes[nl] = r;
                    nl += 1;
                    if nl == LANES {
                        evaluate(job, scr, nl, stats);
                        nl = 0;
                    }
                } else {
                    scr.rays[r as usize].done = true;
                }
                // This ray is through for the round: the lane takes the next one.
                live &= !(1 << l);
                if next < scr.active.len() {
                    let r = scr.active[next];
                    lanes.load(l, r, scr);
                    live |= 1 << l;
                    next += 1;
                }
            }
        }
        if nl > 0 {
            evaluate(job, scr, nl, stats);
        }
        end_round(scr);
    }
    stats.steps += steps;
    stats.skipped_distance += jumps;
    stats.skipped_occupancy += skips;
}

/// `nerf_asset_core::ray`'s floor of a jump's step count, in a form that vectorizes: for
/// `0 < x < 2^23` truncation is the floor; an f32 at or above 2^23 is already an integer;
/// anything else (zero, negatives, NaN: never a jump) goes to `floor`.
#[inline(always)]
fn floor_non_negative<const AVX: bool>(x: f32) -> f32 {
    if x > 0.0 && x < 8_388_608.0 {
        truncate::<AVX>(x)
    } else if x >= 8_388_608.0 {
        x
    } else {
        x.floor()
    }
}
