//! The ray-marching renderer (SEMANTICS.md sections 9-11), parallel over bands of tiles.
//!
//! Rays of a tile are marched together: each round, every live ray advances (skips are
//! scalar) to its next sample to evaluate; those samples are evaluated in SoA batches and
//! composited in ray order. A ray's samples are still taken strictly in sequence, so the
//! result is the per-ray definition exactly, independent of batching and thread count.
//! Memory: per-thread scratch for one group of rays plus the output image.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use nerf_asset_core::grid::{blend_units, distance_value, occupied, unit_values, GridCell};
use nerf_asset_core::ray::{
    alpha, distance_jump, final_pixel, sample_point, slab, subpixel, MIN_TRANSMITTANCE,
};
use nerf_asset_core::reference::{
    activate_feature, deferred_pixel, density_from_raw, sample_color,
};
use nerf_asset_core::{
    BackendError, Camera, ColorMode, Control, CoreError, Image, RenderOptions, RenderStats,
    SkipBlocks, Tone,
};
use rayon::prelude::*;

use crate::batch::{Batch, LANES};
use crate::prepared::CpuModel;
use crate::simd;
use crate::stages::encode_dir;

/// Tile side in pixels; progress is reported per tile (in pixels).
pub const TILE: u32 = 16;

/// Rays marched together (a tile's rays are processed in groups of this many).
const GROUP: usize = 256;

/// Number of tiles (progress units) of a `width x height` image.
pub fn tile_count(width: u32, height: u32) -> usize {
    (width.div_ceil(TILE) * height.div_ceil(TILE)) as usize
}

#[derive(Clone, Copy, Default)]
struct Ray {
    o: Vec3,
    d: Vec3,
    t: f32,
    t1: f32,
    tr: f32,
    c: [f32; 3],
    /// Depth numerator `sum w t` and denominator `sum w`.
    wt: f32,
    wsum: f32,
    /// Deferred accumulators `A` and `Cd`; `Fs` lives in `Scratch::fs`.
    a: f32,
    cd: [f32; 3],
    pixel: u32,
    done: bool,
    /// Lower nodes of the density / distance cells last looked up (`u32::MAX`: none), and
    /// what they gave: consecutive steps mostly stay in one cell.
    occ_lo: [u32; 3],
    occ: bool,
    dist_lo: [u32; 3],
    /// The distance cell's corner values as `q / 255`.
    dist_units: [f32; 8],
    /// No point of the distance cell can start a jump (its largest corner is too close):
    /// the step skips the blend (with `Job::fast_forward`).
    dist_quiet: bool,
    /// `1 / (d * index scale)` per axis for the density and distance grids: `t` per unit
    /// of continuous index, what [`fast_forward`] needs to find a cell's exit.
    inv_gd_occ: Vec3,
    inv_gd_dist: Vec3,
    /// The (density, distance) cells [`fast_forward`] last tried from: once per pair.
    ff_key: ([u32; 3], [u32; 3]),
}

const NO_CELL: [u32; 3] = [u32::MAX; 3];

fn lo_key(lo: [usize; 3]) -> [u32; 3] {
    lo.map(|v| v as u32)
}

struct Scratch {
    batch: Batch,
    rays: Vec<Ray>,
    /// Direction encoding per ray, `enc_len` each.
    denc: Vec<f32>,
    /// Deferred feature sums per ray, `n_spatial_features` each.
    fs: Vec<f32>,
    active: Vec<u32>,
    lanes: [u32; LANES],
    pts: [Vec3; LANES],
    /// Per tile pixel: r, g, b, alpha, depth numerator, depth denominator.
    acc: Vec<[f32; 6]>,
}

/// What a render needs besides the scratch.
struct Job<'a> {
    m: &'a CpuModel,
    cam: &'a Camera,
    o: &'a RenderOptions,
    tone: Tone,
    side: u32,
    fma: bool,
    enc_len: usize,
    nf: usize,
    /// Whether the vdep MLP runs per sample (everything but split + deferred).
    vdep_per_sample: bool,
    /// The empty blocks that stand in for density-grid reads (`None`: not used).
    blocks: Option<&'a SkipBlocks>,
    /// The march's exact shortcuts (with `block_skip`): unoccupied steps taken in runs
    /// ([`fast_forward`]) and no distance blend in a cell where no jump can start.
    fast_forward: bool,
    /// Continuous index per unit length along each axis, density and distance grid.
    occ_scale: Vec3,
    dist_scale: Vec3,
}

fn option_error(option: &'static str, message: String) -> BackendError {
    BackendError::Core(CoreError::Option { option, message })
}

fn validate(cam: &Camera, o: &RenderOptions) -> Result<u32, BackendError> {
    let side = o.spp_side().ok_or_else(|| {
        option_error("spp", format!("{} is not a positive perfect square", o.spp))
    })?;
    if cam.width == 0 || cam.height == 0 {
        return Err(option_error(
            "size",
            format!("image size {}x{} is empty", cam.width, cam.height),
        ));
    }
    if !(o.gamma.is_finite() && o.gamma > 0.0) {
        return Err(option_error("gamma", format!("{} must be > 0", o.gamma)));
    }
    if !o.exposure.is_finite() {
        return Err(option_error(
            "exposure",
            format!("{} is not finite", o.exposure),
        ));
    }
    if !(o.color_temperature.is_finite() && o.color_temperature > 0.0) {
        return Err(option_error(
            "color_temperature",
            format!("{} must be > 0", o.color_temperature),
        ));
    }
    if o.background.iter().any(|v| !v.is_finite()) {
        return Err(option_error(
            "background",
            format!("{:?} is not finite", o.background),
        ));
    }
    let basis = [cam.eye, cam.forward, cam.right, cam.up];
    if basis.iter().any(|v| !v.is_finite()) || !cam.tan_half_fov.is_finite() {
        return Err(option_error("camera", "the camera is not finite".into()));
    }
    Ok(side)
}

pub(crate) fn render(
    m: &CpuModel,
    cam: &Camera,
    o: &RenderOptions,
    control: &Control,
    fma: bool,
) -> Result<Image, BackendError> {
    let side = validate(cam, o)?;
    let c = &m.core;
    let job = Job {
        m,
        cam,
        o,
        tone: Tone::new(o.exposure, o.gamma, o.color_temperature),
        side,
        fma,
        enc_len: 6 * c.viewdir_pos_freq,
        nf: c.n_spatial_features,
        vdep_per_sample: !(c.split_diffuse_vdep && c.conventions.color_mode == ColorMode::Deferred),
        // Built here, before the bands start, when this render is the first to use them.
        blocks: (o.block_skip && o.occupancy_skip).then(|| m.blocks()),
        fast_forward: o.block_skip && o.occupancy_skip,
        occ_scale: m.density.index_scale(),
        dist_scale: m.distance.index_scale(),
    };
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut rgba = vec![0.0f32; w * h * 4];
    let mut depth = vec![0.0f32; if o.depth { w * h } else { 0 }];
    let total = w * h;
    let done = AtomicUsize::new(0);
    let band = TILE as usize;
    let new_scratch = || Scratch {
        batch: Batch::new(m),
        rays: vec![Ray::default(); GROUP],
        denc: vec![0.0; GROUP * job.enc_len],
        fs: vec![0.0; GROUP * job.nf],
        active: Vec::with_capacity(GROUP),
        lanes: [0; LANES],
        pts: [Vec3::ZERO; LANES],
        acc: vec![[0.0; 6]; band * band],
    };
    // Progress counts pixels, as the wgpu backend's does, so callers need one unit.
    let on_tile = |pixels: usize| {
        let n = done.fetch_add(pixels, Ordering::Relaxed) + pixels;
        control.report(n, total);
    };
    let stats = if o.depth {
        rgba.par_chunks_mut(w * band * 4)
            .zip(depth.par_chunks_mut(w * band))
            .enumerate()
            .map_init(new_scratch, |scr, (bi, (rgba, depth))| {
                // Polled per band and per tile (see `render_band`).
                if control.is_cancelled() {
                    return RenderStats::default();
                }
                render_band(&job, scr, bi, rgba, Some(depth), &on_tile, control)
            })
            .reduce(RenderStats::default, sum_stats)
    } else {
        rgba.par_chunks_mut(w * band * 4)
            .enumerate()
            .map_init(new_scratch, |scr, (bi, rgba)| {
                if control.is_cancelled() {
                    return RenderStats::default();
                }
                render_band(&job, scr, bi, rgba, None, &on_tile, control)
            })
            .reduce(RenderStats::default, sum_stats)
    };
    control.check()?;
    Ok(Image {
        width: cam.width,
        height: cam.height,
        rgba,
        depth: o.depth.then_some(depth),
        stats,
    })
}

fn sum_stats(mut a: RenderStats, b: RenderStats) -> RenderStats {
    a.add(&b);
    a
}

/// Renders rows `bi * TILE ..` (all tiles of the band) into `rgba` / `depth` (band-local rows).
/// Stops before the next tile once `control` is cancelled (the caller discards the image):
/// a band at many samples per pixel is seconds of work, a tile a fraction of that.
fn render_band(
    job: &Job,
    scr: &mut Scratch,
    bi: usize,
    rgba: &mut [f32],
    mut depth: Option<&mut [f32]>,
    on_tile: &(dyn Fn(usize) + Sync),
    control: &Control,
) -> RenderStats {
    let w = job.cam.width as usize;
    let th = rgba.len() / (w * 4);
    let mut stats = RenderStats::default();
    let tile = TILE as usize;
    for x0 in (0..w).step_by(tile) {
        if control.is_cancelled() {
            break;
        }
        let tw = tile.min(w - x0);
        let npix = tw * th;
        scr.acc[..npix].fill([0.0; 6]);
        let spp = (job.side * job.side) as usize;
        let nrays = npix * spp;
        for g0 in (0..nrays).step_by(GROUP) {
            let ng = GROUP.min(nrays - g0);
            for r in 0..ng {
                let ray_id = g0 + r;
                let (pix, sub) = (ray_id / spp, (ray_id % spp) as u32);
                let px = (x0 + pix % tw) as u32;
                let py = (bi * tile + pix / tw) as u32;
                let (fx, fy) = subpixel(px, py, sub % job.side, sub / job.side, job.side);
                let d = job.cam.ray_dir(fx, fy);
                scr.rays[r] = start_ray(job, job.cam.eye, d, pix as u32);
                encode_dir(
                    job.m,
                    d,
                    &mut scr.denc[r * job.enc_len..(r + 1) * job.enc_len],
                );
                scr.fs[r * job.nf..(r + 1) * job.nf].fill(0.0);
            }
            stats.rays += ng as u64;
            march_group(job, scr, ng, &mut stats);
            finish_group(job, scr, ng);
        }
        // Mean of the sub-samples; depth weighted by the sub-samples' opacity weights.
        for pix in 0..npix {
            let a = scr.acc[pix];
            let (lx, ly) = (x0 + pix % tw, pix / tw);
            let out = &mut rgba[(ly * w + lx) * 4..(ly * w + lx) * 4 + 4];
            for ch in 0..4 {
                out[ch] = a[ch] / spp as f32;
            }
            if let Some(depth) = depth.as_deref_mut() {
                depth[ly * w + lx] = if a[5] > 0.0 { a[4] / a[5] } else { 0.0 };
            }
        }
        on_tile(npix);
    }
    stats
}

fn start_ray(job: &Job, o: Vec3, d: Vec3, pixel: u32) -> Ray {
    let c = &job.m.core;
    let mut ray = Ray {
        o,
        d,
        tr: 1.0,
        pixel,
        done: true,
        occ_lo: NO_CELL,
        dist_lo: NO_CELL,
        // A zero component gives an infinite t per index unit: that axis is never left.
        inv_gd_occ: Vec3::ONE / (d * job.occ_scale),
        inv_gd_dist: Vec3::ONE / (d * job.dist_scale),
        ff_key: (NO_CELL, NO_CELL),
        ..Ray::default()
    };
    if let Some((t0, t1)) = slab(o, d, c.bbox_min, c.bbox_max) {
        ray.t = t0;
        ray.t1 = t1;
        ray.done = t0 >= t1;
    }
    ray
}

/// What one march step of a ray did.
enum Step {
    /// Skipped (a distance jump or an unoccupied step): step again.
    Skipped,
    /// Reached a sample to evaluate at this point.
    Sample(Vec3),
    /// Left the box (or `t` stopped changing in f32: a camera absurdly far away).
    Done,
}

/// One step of the section 9 march of `ray` from its `t`: a distance jump, an occupancy
/// skip, or the sample point to evaluate. A step too small to change `t` in f32 ends the
/// ray rather than loop forever.
#[inline(always)]
fn step(job: &Job, ray: &mut Ray, stats: &mut RenderStats) -> Step {
    let c = &job.m.core;
    let dt = c.dt;
    // Also false when either is NaN: such a ray ends too.
    let inside = ray.t < ray.t1;
    if !inside {
        return Step::Done;
    }
    let p = sample_point(ray.o, ray.d, ray.t, dt);
    stats.steps += 1;
    // One unit coordinate for both grids (they span the same bbox).
    let u = job.m.density.unit(p);
    let mut dist_cell = None;
    if job.o.distance_skip {
        let g = &job.m.distance;
        let cell = g.cell(g.continuous_index_of_unit(u));
        if lo_key(cell.lo) != ray.dist_lo {
            ray.dist_lo = lo_key(cell.lo);
            ray.dist_units = unit_values(&g.corner_qs(&c.distance.data, &cell));
            // The blend is a convex combination of the corners (+ rounding, < 1e-5).
            let top = ray.dist_units.iter().fold(0.0f32, |a, &b| a.max(b)) + 1e-5;
            let s = distance_value(c.distance.max, top);
            ray.dist_quiet = distance_jump(ray.t, s, c.distance_spacing, dt).is_none();
        }
        if !(job.fast_forward && ray.dist_quiet) {
            let s = distance_value(c.distance.max, blend_units(&ray.dist_units, cell.frac));
            if let Some(t) = distance_jump(ray.t, s, c.distance_spacing, dt) {
                stats.skipped_distance += 1;
                if t <= ray.t {
                    return Step::Done;
                }
                ray.t = t;
                return Step::Skipped;
            }
        }
        dist_cell = Some(cell);
    }
    if job.o.occupancy_skip {
        let g = &job.m.density;
        let cell = g.cell(g.continuous_index_of_unit(u));
        if lo_key(cell.lo) != ray.occ_lo {
            ray.occ_lo = lo_key(cell.lo);
            // An empty block answers without reading the (large) density grid.
            ray.occ = !job
                .blocks
                .is_some_and(|b| b.is_empty(SkipBlocks::block_of(cell.lo)))
                && occupied(g.max_q(&c.density.data, &cell), c.q_tau);
        }
        if !ray.occ {
            stats.skipped_occupancy += 1;
            let t = ray.t + dt;
            if t <= ray.t {
                return Step::Done;
            }
            ray.t = t;
            if job.fast_forward {
                fast_forward(job, ray, &cell, dist_cell.as_ref(), stats);
            }
            return Step::Skipped;
        }
    }
    Step::Sample(p)
}

/// The `t` a ray may travel from the point with `cell` before its continuous index leaves
/// the cell along some axis (infinite along an axis the ray does not move on).
#[inline(always)]
fn room_in_cell(cell: &GridCell, inv_gd: Vec3) -> f32 {
    let mut room = f32::INFINITY;
    for a in 0..3 {
        let index_left = if inv_gd[a] > 0.0 {
            1.0 - cell.frac[a]
        } else {
            -cell.frac[a]
        };
        // 0 x infinity (an axis the ray does not move on) is NaN, which `min` ignores.
        room = room.min(index_left * inv_gd[a]);
    }
    room
}

/// Largest trilinear blend of the corner values `units` (corner order, as
/// [`blend_units`]) over the box of fractional positions `lo..=hi`: a multilinear function
/// is largest at a corner of the box. Blended axis by axis (24 lerps, not 8 full blends).
#[inline(always)]
fn trilinear_max(units: &[f32; 8], lo: Vec3, hi: Vec3) -> f32 {
    let lerp = |a: f32, b: f32, f: f32| a + (b - a) * f;
    // Along x: the 4 (y, z) edges at x = lo.x and x = hi.x.
    let x: [[f32; 2]; 4] =
        std::array::from_fn(|e| [lo.x, hi.x].map(|f| lerp(units[2 * e], units[2 * e + 1], f)));
    // Along y: per z and x end, at y = lo.y and hi.y.
    let y: [[f32; 4]; 2] = std::array::from_fn(|z| {
        let (a, b) = (x[2 * z], x[2 * z + 1]);
        [
            lerp(a[0], b[0], lo.y),
            lerp(a[0], b[0], hi.y),
            lerp(a[1], b[1], lo.y),
            lerp(a[1], b[1], hi.y),
        ]
    });
    let mut top = 0.0f32;
    for k in 0..4 {
        top = top
            .max(lerp(y[0][k], y[1][k], lo.z))
            .max(lerp(y[0][k], y[1][k], hi.z));
    }
    top
}

/// Longest run [`fast_forward`] takes at once (bounds the `t` additions of one call).
const MAX_RUN: u32 = 4096;

/// Takes at once the steps after an unoccupied one that the march would also skip one by
/// one: steps whose points stay in the same (unoccupied) density cell and, with the distance
/// skip, in the same distance cell at a distance where no jump can start. `t` advances by
/// the same f32 additions and the counters by the same counts, so the image is unchanged.
///
/// Why one check proves the run: every step of a cell coordinate (`o + (t + dt/2) d`, the
/// unit coordinate, the continuous index, its clamp and truncation) is a monotone function of
/// `t` in f32, so when the last point of the run is in the start cell, all between are. The
/// trilinear distance is multilinear in the fractional position, so over the box spanned by
/// the first and last point it is largest at one of that box's corners.
///
/// `ray.t` is already the next step's; `cell` and `dist_cell` are the cells of the step just
/// skipped. Tried once per pair of cells: where it fails it would fail again.
#[inline(never)]
fn fast_forward(
    job: &Job,
    ray: &mut Ray,
    cell: &GridCell,
    dist_cell: Option<&GridCell>,
    stats: &mut RenderStats,
) {
    let key = (ray.occ_lo, ray.dist_lo);
    if key == ray.ff_key {
        return;
    }
    ray.ff_key = key;
    let c = &job.m.core;
    let dt = c.dt;
    let mut room = room_in_cell(cell, ray.inv_gd_occ);
    if let Some(dc) = dist_cell {
        room = room.min(room_in_cell(dc, ray.inv_gd_dist));
    }
    // Whole steps that fit, less one for the rounding of the running sum (a NaN gives 0).
    let fit = (room / dt).min(MAX_RUN as f32) as u32;
    let run = fit.saturating_sub(1);
    if run < 2 {
        return;
    }
    // The steps at `t` (inside the box) the march would take next, and the `t` after them.
    let mut t = ray.t;
    let mut last = t;
    let mut n = 0u64;
    while n < run as u64 && t < ray.t1 {
        let next = t + dt;
        if next <= t {
            // `t` stops changing: the march itself ends this ray.
            return;
        }
        last = t;
        t = next;
        n += 1;
    }
    if n == 0 {
        return;
    }
    let u = job.m.density.unit(sample_point(ray.o, ray.d, last, dt));
    let g = &job.m.density;
    if lo_key(g.cell(g.continuous_index_of_unit(u)).lo) != ray.occ_lo {
        return;
    }
    if let Some(first) = dist_cell {
        let g = &job.m.distance;
        let end = g.cell(g.continuous_index_of_unit(u));
        if lo_key(end.lo) != ray.dist_lo {
            return;
        }
        let (lo, hi) = (first.frac.min(end.frac), first.frac.max(end.frac));
        // The corner values are <= 1, so either way of rounding the blend is within a few
        // 1e-7 of the exact trilinear value: 1e-5 covers both.
        let top = trilinear_max(&ray.dist_units, lo, hi) + 1e-5;
        let s = distance_value(c.distance.max, top);
        if distance_jump(ray.t, s, c.distance_spacing, dt).is_some() {
            return;
        }
    }
    stats.steps += n;
    stats.skipped_occupancy += n;
    #[cfg(test)]
    tests::FAST_FORWARDED.fetch_add(n as usize, Ordering::Relaxed);
    ray.t = t;
}

/// Rays stepped in turn, one step each: a step is a long chain of dependent operations
/// (division, cell, blend, jump), and the chains of different rays overlap in the CPU.
const INTERLEAVE: usize = 8;

/// Marches rays `0..ng` of the group to completion. Each round takes every live ray to its
/// next sample; samples are evaluated in batches of `LANES`. A ray's own steps stay in
/// order, so interleaving rays changes nothing in the result.
fn march_group(job: &Job, scr: &mut Scratch, ng: usize, stats: &mut RenderStats) {
    const FREE: u32 = u32::MAX;
    scr.active.clear();
    scr.active
        .extend((0..ng as u32).filter(|&r| !scr.rays[r as usize].done));
    while !scr.active.is_empty() {
        let mut nl = 0;
        let mut next = 0;
        let mut slots = [FREE; INTERLEAVE];
        let mut live = 0;
        for s in slots.iter_mut() {
            if next < scr.active.len() {
                *s = scr.active[next];
                next += 1;
                live += 1;
            }
        }
        while live > 0 {
            for si in 0..INTERLEAVE {
                let r = slots[si];
                if r == FREE {
                    continue;
                }
                let finished = match step(job, &mut scr.rays[r as usize], stats) {
                    Step::Skipped => continue,
                    Step::Sample(p) => {
                        scr.pts[nl] = p;
                        scr.lanes[nl] = r;
                        nl += 1;
                        if nl == LANES {
                            evaluate(job, scr, nl, stats);
                            nl = 0;
                        }
                        false
                    }
                    Step::Done => true,
                };
                if finished {
                    scr.rays[r as usize].done = true;
                }
                // This ray is through for the round: the slot takes the next one.
                if next < scr.active.len() {
                    slots[si] = scr.active[next];
                    next += 1;
                } else {
                    slots[si] = FREE;
                    live -= 1;
                }
            }
        }
        if nl > 0 {
            evaluate(job, scr, nl, stats);
        }
        let rays = &scr.rays;
        scr.active.retain(|&r| !rays[r as usize].done);
    }
}

/// Evaluates the pending samples of lanes `0..nl` and composites them into their rays.
fn evaluate(job: &Job, scr: &mut Scratch, nl: usize, stats: &mut RenderStats) {
    let m = job.m;
    let c = &m.core;
    stats.samples_evaluated += nl as u64;
    let Scratch {
        batch,
        rays,
        denc,
        fs,
        lanes,
        pts,
        ..
    } = scr;
    crate::stages::load_points(m, batch, &pts[..nl]);
    simd::encode(job.fma, m, batch);
    simd::spatial(job.fma, m, batch);
    let act = c.conventions.feature_activation;
    let (nf, el) = (job.nf, job.enc_len);
    if job.vdep_per_sample {
        for (lane, &r) in lanes[..nl].iter().enumerate() {
            for f in 0..nf {
                batch.z[f * LANES + lane] = activate_feature(act, Batch::at(&batch.s, 4 + f, lane));
            }
            let e = &denc[r as usize * el..(r as usize + 1) * el];
            for (j, v) in e.iter().enumerate() {
                batch.z[(nf + j) * LANES + lane] = *v;
            }
        }
        batch.n = nl;
        simd::vdep(job.fma, m, batch);
    }
    let dt = c.dt;
    let mode = c.conventions.color_mode;
    let split = c.split_diffuse_vdep;
    for (lane, &r) in lanes[..nl].iter().enumerate() {
        let ray = &mut rays[r as usize];
        let s = |row: usize| Batch::at(&batch.s, row, lane);
        let a = alpha(density_from_raw(s(0)), dt);
        let w = ray.tr * a;
        if job.vdep_per_sample {
            let v = |row: usize| Batch::at(&batch.v, row, lane);
            let col = sample_color(mode, split, [s(1), s(2), s(3)], [v(0), v(1), v(2)]);
            for ch in 0..3 {
                ray.c[ch] += w * col[ch];
            }
        } else {
            ray.a += w;
            for ch in 0..3 {
                ray.cd[ch] += w * nerf_asset_core::reference::sigmoid(s(1 + ch));
            }
            let f = &mut fs[r as usize * nf..(r as usize + 1) * nf];
            for (k, fk) in f.iter_mut().enumerate() {
                *fk += w * activate_feature(act, s(4 + k));
            }
        }
        ray.tr *= 1.0 - a;
        ray.wt += w * (ray.t + dt * 0.5);
        ray.wsum += w;
        ray.t += dt;
        if ray.tr < MIN_TRANSMITTANCE {
            ray.done = true;
        }
    }
}

/// Final colour of rays `0..ng` (the deferred vdep pass where needed) into the tile accumulators.
fn finish_group(job: &Job, scr: &mut Scratch, ng: usize) {
    let m = job.m;
    if !job.vdep_per_sample {
        // Deferred: one vdep evaluation per ray with A > 0, batched.
        let (nf, el) = (job.nf, job.enc_len);
        let mut r = 0;
        while r < ng {
            let mut nl = 0;
            while r < ng && nl < LANES {
                let ray = scr.rays[r];
                if ray.a > 0.0 {
                    for f in 0..nf {
                        scr.batch.z[f * LANES + nl] = scr.fs[r * nf + f] / ray.a;
                    }
                    for j in 0..el {
                        scr.batch.z[(nf + j) * LANES + nl] = scr.denc[r * el + j];
                    }
                    scr.lanes[nl] = r as u32;
                    nl += 1;
                }
                r += 1;
            }
            if nl == 0 {
                continue;
            }
            scr.batch.n = nl;
            simd::vdep(job.fma, m, &mut scr.batch);
            for lane in 0..nl {
                let ray = &mut scr.rays[scr.lanes[lane] as usize];
                let v = [0, 1, 2].map(|row| Batch::at(&scr.batch.v, row, lane));
                ray.c = deferred_pixel(ray.a, ray.cd, v);
            }
        }
    }
    for ray in &scr.rays[..ng] {
        let px = final_pixel(ray.c, ray.tr, job.tone.scale, job.o.background);
        let acc = &mut scr.acc[ray.pixel as usize];
        for ch in 0..3 {
            acc[ch] += px[ch];
        }
        acc[3] += 1.0 - ray.tr;
        acc[4] += ray.wt;
        acc[5] += ray.wsum;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nerf_asset_core::conventions::{GridAlign, GridOrder};
    use nerf_asset_core::{Backend, Conventions, Model, OrbitParams};
    use nerf_asset_format::{Document, Limits};
    use nerf_asset_testkit::shapes::Seeded;

    /// Steps taken by [`fast_forward`] runs (all tests of this crate together).
    pub(super) static FAST_FORWARDED: AtomicUsize = AtomicUsize::new(0);

    #[test]
    fn trilinear_max_bounds_the_blend_over_its_box() {
        let mut rng = Seeded::new(5);
        for _ in 0..2000 {
            let units: [f32; 8] = std::array::from_fn(|_| (rng.next_u64() % 256) as f32 / 255.0);
            let a = Vec3::new(
                rng.uniform(0.0, 1.0),
                rng.uniform(0.0, 1.0),
                rng.uniform(0.0, 1.0),
            );
            let b = Vec3::new(
                rng.uniform(0.0, 1.0),
                rng.uniform(0.0, 1.0),
                rng.uniform(0.0, 1.0),
            );
            let (lo, hi) = (a.min(b), a.max(b));
            let top = trilinear_max(&units, lo, hi);
            for k in 0..8 {
                let f = lo
                    + (hi - lo)
                        * Vec3::new(rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0), k as f32 / 7.0);
                assert!(blend_units(&units, f) <= top + 1e-6, "{units:?} at {f}");
            }
            // It is the largest corner value, not a looser bound.
            let corner = blend_units(&units, hi).max(blend_units(&units, lo));
            assert!(top >= corner - 1e-6 && top <= 1.0 + 1e-6);
        }
    }

    /// The fast-forwarded march (`block_skip`, default on) and the one-step-at-a-time march
    /// give the same bits and counters on trained-like content, from outside and inside the
    /// box, under both grid conventions, with and without distance skipping and depth.
    #[test]
    fn fast_forward_changes_no_bit_and_no_counter() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/demo/torus.gltf"
        );
        let torus = Document::from_path(path, &Limits::default())
            .unwrap()
            .document
            .nodes
            .remove(0)
            .asset;
        // A distance grid unrelated to the density (any file may have one): jumps start in
        // and next to empty cells, which the run's distance bound must see.
        let mut noisy = torus.clone();
        let mut rng = Seeded::new(9);
        for q in noisy.distance.data.iter_mut() {
            *q = (rng.next_u64() % 256) as u8;
        }
        noisy.distance.max = 0.4;
        let before = FAST_FORWARDED.load(Ordering::Relaxed);
        let cpu = crate::Cpu::new();
        for asset in [&torus, &noisy] {
            for (grid_order, grid_align) in [
                (GridOrder::C, GridAlign::Node),
                (GridOrder::F, GridAlign::Cell),
            ] {
                let conv = Conventions {
                    grid_order,
                    grid_align,
                    ..Conventions::default()
                };
                let m = cpu.prepare(&Model::new(asset, &conv).unwrap()).unwrap();
                for (dist, elev, azim) in
                    [(2.5, 30.0, 315.0), (0.6, 10.0, 40.0), (3.5, 70.0, 123.0)]
                {
                    let p = OrbitParams {
                        dist,
                        elev,
                        azim,
                        lookat: [0.0; 3],
                        fov_deg: 50.0,
                    };
                    let cam = Camera::orbit(&p, 48, 40);
                    for (distance_skip, spp, depth) in
                        [(true, 1, false), (false, 4, true), (true, 4, true)]
                    {
                        let mut o = RenderOptions::from_asset(asset);
                        (o.distance_skip, o.spp, o.depth) = (distance_skip, spp, depth);
                        let fast = cpu.render(&m, &cam, &o).unwrap();
                        o.block_skip = false;
                        let slow = cpu.render(&m, &cam, &o).unwrap();
                        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        let what =
                            format!("{conv:?} {p:?} distance skip {distance_skip} spp {spp}");
                        assert_eq!(bits(&fast.rgba), bits(&slow.rgba), "{what}");
                        assert_eq!(
                            fast.depth.as_deref().map(bits),
                            slow.depth.as_deref().map(bits),
                            "{what}"
                        );
                        assert_eq!(fast.stats, slow.stats, "{what}");
                    }
                }
            }
        }
        assert!(
            FAST_FORWARDED.load(Ordering::Relaxed) > before,
            "no run was fast-forwarded"
        );
    }
}
