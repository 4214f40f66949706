//! The ray-marching renderer (SEMANTICS.md sections 9-11), parallel over bands of tiles.
//!
//! Rays of a tile are marched together: each round, every live ray advances (8 at a time in
//! SIMD lanes, [`lanes`]; one at a time in [`march_group`], the reference with `block_skip`
//! off) to its next sample to evaluate; those samples are evaluated in SoA batches and
//! composited in ray order. A ray's samples are still taken strictly in sequence, so the
//! result is the per-ray definition exactly, independent of batching and thread count.
//! Memory: per-thread scratch for one group of rays plus the output image.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use nerf_asset_core::grid::{blend_units, distance_value, occupied, unit_values};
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

mod lanes;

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
    /// The lane march's lower nodes of the same two cells (distance, density; -1: none):
    /// kept across rounds so a ray's next round starts with its cells known.
    lane_lo: [[f32; 3]; 2],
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
    /// March 8 rays at a time in SIMD lanes ([`lanes`]; with `block_skip`, off: the one-ray
    /// [`march_group`], the reference the lanes are tested against).
    lane_march: bool,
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
        lane_march: o.block_skip,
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
            if job.lane_march {
                lanes::march(job, scr, ng, &mut stats);
            } else {
                march_group(job, scr, ng, &mut stats);
            }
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
        lane_lo: [[lanes::NO_NODE; 3]; 2],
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
    if job.o.distance_skip {
        let g = &job.m.distance;
        let cell = g.cell(g.continuous_index_of_unit(u));
        if lo_key(cell.lo) != ray.dist_lo {
            ray.dist_lo = lo_key(cell.lo);
            ray.dist_units = unit_values(&g.corner_qs(&c.distance.data, &cell));
        }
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
            return Step::Skipped;
        }
    }
    Step::Sample(p)
}

/// Rays stepped in turn, one step each: a step is a long chain of dependent operations
/// (division, cell, blend, jump), and the chains of different rays overlap in the CPU.
const INTERLEAVE: usize = 8;

/// Marches rays `0..ng` of the group to completion. Each round takes every live ray to its
/// next sample; samples are evaluated in batches of `LANES`. A ray's own steps stay in
/// order, so interleaving rays changes nothing in the result.
fn march_group(job: &Job, scr: &mut Scratch, ng: usize, stats: &mut RenderStats) {
    const FREE: u32 = u32::MAX;
    start_rounds(scr, ng);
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
        end_round(scr);
    }
}

/// The rays of `0..ng` that march at all, into `scr.active`: the first round's rays.
fn start_rounds(scr: &mut Scratch, ng: usize) {
    scr.active.clear();
    scr.active
        .extend((0..ng as u32).filter(|&r| !scr.rays[r as usize].done));
}

/// Drops the rays that ended this round from `scr.active`.
fn end_round(scr: &mut Scratch) {
    let rays = &scr.rays;
    scr.active.retain(|&r| !rays[r as usize].done);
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
        // Row by row: each row of `z` is written contiguously (a lane at a time, 24 and
        // more rows apart, the stores were a tenth of the render on the fitted fixture).
        let (z, sbuf) = (&mut batch.z[..], &batch.s[..]);
        for f in 0..nf {
            let (src, dst) = (&sbuf[(4 + f) * LANES..][..nl], &mut z[f * LANES..][..nl]);
            for (d, &v) in dst.iter_mut().zip(src) {
                *d = activate_feature(act, v);
            }
        }
        for j in 0..el {
            let dst = &mut z[(nf + j) * LANES..][..nl];
            for (d, &r) in dst.iter_mut().zip(&lanes[..nl]) {
                *d = denc[r as usize * el + j];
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

    /// The 8-lane march (`block_skip`, default on) and the one-ray march give the same bits
    /// and counters on trained-like content, from outside and inside the box, under both grid
    /// conventions, with and without distance skipping, depth and supersampling, on the AVX2
    /// and the generic path.
    #[test]
    fn lane_march_changes_no_bit_and_no_counter() {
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
        // and next to empty cells.
        let mut noisy = torus.clone();
        let mut rng = Seeded::new(9);
        for q in noisy.distance.data.iter_mut() {
            *q = (rng.next_u64() % 256) as u8;
        }
        noisy.distance.max = 0.4;
        for cpu in [crate::Cpu::new(), crate::Cpu::new().without_simd()] {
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
                        for (distance_skip, occupancy_skip, spp, depth) in [
                            (true, true, 1, false),
                            (false, true, 4, true),
                            (true, false, 1, true),
                            (true, true, 4, true),
                        ] {
                            let mut o = RenderOptions::from_asset(asset);
                            (o.distance_skip, o.occupancy_skip) = (distance_skip, occupancy_skip);
                            (o.spp, o.depth) = (spp, depth);
                            let lanes = cpu.render(&m, &cam, &o).unwrap();
                            o.block_skip = false;
                            let one = cpu.render(&m, &cam, &o).unwrap();
                            let bits =
                                |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                            let what = format!(
                                "{conv:?} {p:?} skips {distance_skip}/{occupancy_skip} spp {spp}"
                            );
                            assert_eq!(bits(&lanes.rgba), bits(&one.rgba), "{what}");
                            assert_eq!(
                                lanes.depth.as_deref().map(bits),
                                one.depth.as_deref().map(bits),
                                "{what}"
                            );
                            assert_eq!(lanes.stats, one.stats, "{what}");
                            assert!(lanes.stats.samples_evaluated > 0, "{what}");
                        }
                    }
                }
            }
        }
    }
}
