//! The batched stage probes of the [`Backend`](nerf_asset_core::Backend) trait and the
//! full per-point `query`, parallel over chunks of points with per-thread scratch.

use glam::Vec3;
use nerf_asset_core::grid::{blend_unit, distance_value, occupied};
use nerf_asset_core::query::check_query_lengths;
use nerf_asset_core::reference::{
    activate_feature, density_from_raw, encode_direction, sample_color_with_diffuse, sigmoid, warp,
};
use nerf_asset_core::{BackendError, QueryOutput};
use rayon::prelude::*;

use crate::batch::{Batch, LANES};
use crate::prepared::CpuModel;
use crate::simd;

/// Points per parallel task.
const CHUNK: usize = 1024;

/// Error unless every point is finite.
pub(crate) fn check_points(pts: &[Vec3], what: &str) -> Result<(), BackendError> {
    match pts.iter().position(|p| !p.is_finite()) {
        Some(i) => Err(BackendError::InvalidInput(format!(
            "{what} {i} is not finite: {}",
            pts[i]
        ))),
        None => Ok(()),
    }
}

/// Error unless every direction is finite and non-zero (they are normalized).
pub(crate) fn check_dirs(dirs: &[Vec3]) -> Result<(), BackendError> {
    match dirs
        .iter()
        .position(|d| !d.is_finite() || d.length_squared() == 0.0)
    {
        Some(i) => Err(BackendError::InvalidInput(format!(
            "direction {i} is zero or not finite: {}",
            dirs[i]
        ))),
        None => Ok(()),
    }
}

/// Warps `pts` into lanes `0..pts.len()` of `batch.u`.
#[inline]
pub(crate) fn load_points(m: &CpuModel, batch: &mut Batch, pts: &[Vec3]) {
    let c = &m.core;
    for (u, p) in batch.u.iter_mut().zip(pts) {
        *u = warp(c.conventions.warp, *p, c.warp_bound, c.bbox_min, c.bbox_max);
    }
    batch.n = pts.len();
}

/// Runs `f(batch, first, points, out)` over sub-batches of at most `LANES` points starting
/// at index `first`, in parallel chunks; `out` has `stride` values per point.
fn for_batches<T: Send>(
    m: &CpuModel,
    pts: &[Vec3],
    stride: usize,
    out: &mut [T],
    f: impl Fn(&mut Batch, usize, &[Vec3], &mut [T]) + Sync,
) {
    if stride == 0 {
        return;
    }
    out.par_chunks_mut(CHUNK * stride)
        .zip(pts.par_chunks(CHUNK))
        .enumerate()
        .for_each_init(
            || Batch::new(m),
            |batch, (ci, (o, p))| {
                for (si, (o, p)) in o
                    .chunks_mut(LANES * stride)
                    .zip(p.chunks(LANES))
                    .enumerate()
                {
                    f(batch, ci * CHUNK + si * LANES, p, o);
                }
            },
        );
}

/// Copies SoA rows `rows` of `buf` into an AoS output of `stride` values per lane.
#[inline]
fn store_rows(buf: &[f32], rows: std::ops::Range<usize>, n: usize, out: &mut [f32]) {
    let stride = rows.len();
    for lane in 0..n {
        for (j, r) in rows.clone().enumerate() {
            out[lane * stride + j] = Batch::at(buf, r, lane);
        }
    }
}

/// Fills `batch.z` lanes `0..n` with activated features `feat(lane, f)` then the encoding of
/// direction `dir(lane)`. A direction equal to the previous lane's reuses its encoding
/// (`scratch`): the sines and cosines dominate the vdep stage otherwise, and the samples of
/// one ray share their direction.
#[inline]
pub(crate) fn load_vdep_input(
    m: &CpuModel,
    batch: &mut Batch,
    n: usize,
    feat: impl Fn(usize, usize) -> f32,
    dir: impl Fn(usize) -> Vec3,
    scratch: &mut [f32],
) {
    let c = &m.core;
    let nf = c.n_spatial_features;
    let act = c.conventions.feature_activation;
    let mut last: Option<[u32; 3]> = None;
    for lane in 0..n {
        for f in 0..nf {
            batch.z[f * LANES + lane] = activate_feature(act, feat(lane, f));
        }
        let d = dir(lane);
        let bits = d.to_array().map(f32::to_bits);
        if last != Some(bits) {
            encode_dir(m, d, scratch);
            last = Some(bits);
        }
        for (j, e) in scratch.iter().enumerate() {
            batch.z[(nf + j) * LANES + lane] = *e;
        }
    }
    batch.n = n;
}

/// Direction encoding of a (not necessarily unit) direction, normalized first.
#[inline]
pub(crate) fn encode_dir(m: &CpuModel, d: Vec3, out: &mut [f32]) {
    let c = &m.core;
    encode_direction(
        d.normalize(),
        c.viewdir_pos_freq,
        c.conventions.dir_encoding,
        c.conventions.dir_pi,
        out,
    );
}

/// The corner indices the encoder computes at `level` (its own lane code, so the probe's
/// exact comparison with the reference covers it).
pub(crate) fn hash_indices(
    m: &CpuModel,
    pts: &[Vec3],
    level: usize,
    fma: bool,
) -> Result<Vec<[u32; 8]>, BackendError> {
    check_points(pts, "point")?;
    if level >= m.levels.len() {
        return Err(BackendError::InvalidInput(format!(
            "level {level} out of range: the asset has {} levels",
            m.levels.len()
        )));
    }
    let mut out = vec![[0u32; 8]; pts.len()];
    for_batches(m, pts, 1, &mut out, |batch, _, p, o| {
        load_points(m, batch, p);
        simd::level_indices(fma, m, batch, level, o);
    });
    Ok(out)
}

pub(crate) fn encode(m: &CpuModel, pts: &[Vec3], fma: bool) -> Result<Vec<f32>, BackendError> {
    check_points(pts, "point")?;
    let stride = m.core.encoded_len();
    let mut out = vec![0.0; pts.len() * stride];
    for_batches(m, pts, stride, &mut out, |batch, _, p, o| {
        load_points(m, batch, p);
        simd::encode(fma, m, batch);
        store_rows(&batch.enc, 0..stride, p.len(), o);
    });
    Ok(out)
}

pub(crate) fn spatial(m: &CpuModel, pts: &[Vec3], fma: bool) -> Result<Vec<f32>, BackendError> {
    check_points(pts, "point")?;
    let stride = m.core.spatial_outputs();
    let mut out = vec![0.0; pts.len() * stride];
    for_batches(m, pts, stride, &mut out, |batch, _, p, o| {
        load_points(m, batch, p);
        simd::encode(fma, m, batch);
        simd::spatial(fma, m, batch);
        store_rows(&batch.s, 0..stride, p.len(), o);
    });
    Ok(out)
}

pub(crate) fn view(
    m: &CpuModel,
    feats: &[f32],
    dirs: &[Vec3],
    fma: bool,
) -> Result<Vec<f32>, BackendError> {
    let nf = m.core.n_spatial_features;
    if feats.len() != dirs.len() * nf {
        return Err(BackendError::InvalidInput(format!(
            "view: {} feature values for {} directions, expected {} per direction",
            feats.len(),
            dirs.len(),
            nf
        )));
    }
    if let Some(i) = feats.iter().position(|f| !f.is_finite()) {
        return Err(BackendError::InvalidInput(format!(
            "feature value {i} is not finite"
        )));
    }
    check_dirs(dirs)?;
    let stride = m.core.vdep_outputs();
    let mut out = vec![0.0; dirs.len() * stride];
    for_batches(m, dirs, stride, &mut out, |batch, first, d, o| {
        let f = &feats[first * nf..(first + d.len()) * nf];
        let mut scratch = std::mem::take(&mut batch.dir_scratch);
        load_vdep_input(
            m,
            batch,
            d.len(),
            |lane, k| f[lane * nf + k],
            |lane| d[lane],
            &mut scratch,
        );
        batch.dir_scratch = scratch;
        simd::vdep(fma, m, batch);
        store_rows(&batch.v, 0..stride, d.len(), o);
    });
    Ok(out)
}

pub(crate) fn density_nodes_into(
    m: &CpuModel,
    shape: [usize; 3],
    first: usize,
    out: &mut [f32],
    fma: bool,
) -> Result<(), BackendError> {
    let geom = m.grid_geometry(shape);
    let total = geom.len();
    if first + out.len() > total {
        return Err(BackendError::InvalidInput(format!(
            "density nodes {first}..{} outside a grid of {total} nodes",
            first + out.len()
        )));
    }
    out.par_chunks_mut(CHUNK).enumerate().for_each_init(
        || (Batch::new(m), [Vec3::ZERO; LANES]),
        |(batch, pts), (ci, o)| {
            for (si, o) in o.chunks_mut(LANES).enumerate() {
                let start = first + ci * CHUNK + si * LANES;
                for (lane, p) in pts.iter_mut().take(o.len()).enumerate() {
                    *p = geom.node_position(geom.unflatten(start + lane));
                }
                load_points(m, batch, &pts[..o.len()]);
                simd::encode(fma, m, batch);
                simd::spatial(fma, m, batch);
                for (lane, v) in o.iter_mut().enumerate() {
                    *v = Batch::at(&batch.s, 0, lane);
                }
            }
        },
    );
    Ok(())
}

pub(crate) fn occupancy(m: &CpuModel, pts: &[Vec3]) -> Result<Vec<bool>, BackendError> {
    check_points(pts, "point")?;
    let g = &m.density;
    let data = &m.core.density.data;
    let q_tau = m.core.q_tau;
    Ok(pts
        .par_iter()
        .map(|p| occupied(g.max_q(data, &g.cell(g.continuous_index(*p))), q_tau))
        .collect())
}

/// The renderer's distance lookup (render.rs, distance skip) at each point.
pub(crate) fn distance(m: &CpuModel, pts: &[Vec3]) -> Result<Vec<f32>, BackendError> {
    check_points(pts, "point")?;
    let g = &m.distance;
    let grid = &m.core.distance;
    Ok(pts
        .par_iter()
        .map(|p| {
            let cell = g.cell(g.continuous_index(*p));
            distance_value(
                grid.max,
                blend_unit(&g.corner_qs(&grid.data, &cell), cell.frac),
            )
        })
        .collect())
}

pub(crate) fn query(
    m: &CpuModel,
    pts: &[Vec3],
    dirs: Option<&[Vec3]>,
    fma: bool,
) -> Result<QueryOutput, BackendError> {
    check_query_lengths(pts, dirs)?;
    if let Some(d) = dirs {
        check_dirs(d)?;
    }
    check_points(pts, "point")?;
    let c = &m.core;
    let (n, so, nf) = (pts.len(), c.spatial_outputs(), c.n_spatial_features);
    let vo = if dirs.is_some() { c.vdep_outputs() } else { 0 };
    let mut q = QueryOutput {
        len: n,
        spatial: vec![0.0; n * so],
        spatial_stride: so,
        sigma: vec![0.0; n],
        diffuse: vec![[0.0; 3]; n],
        features: vec![0.0; n * nf],
        feature_stride: nf,
        vdep: vec![0.0; n * vo],
        vdep_stride: c.vdep_outputs(),
        color: vec![[0.0; 3]; if dirs.is_some() { n } else { 0 }],
    };
    if n == 0 || so == 0 {
        return Ok(q);
    }
    // One parallel pass per chunk does every stage, so nothing runs serially after the MLPs.
    // Empty outputs (no directions, no features) still need one chunk per point chunk for
    // the zip, hence the `max(1)` strides over a one-element dummy.
    let chunks = n.div_ceil(CHUNK);
    let mut dummy = vec![0.0f32; chunks];
    let mut dummy3 = vec![[0.0f32; 3]; chunks];
    let (vdep, vstride) = if vo > 0 {
        (&mut q.vdep[..], CHUNK * vo)
    } else {
        (&mut dummy[..], 1)
    };
    let (color, cstride) = if dirs.is_some() {
        (&mut q.color[..], CHUNK)
    } else {
        (&mut dummy3[..], 1)
    };
    let mut fdummy = vec![0.0f32; chunks];
    let (features, fstride) = if nf > 0 {
        (&mut q.features[..], CHUNK * nf)
    } else {
        (&mut fdummy[..], 1)
    };
    let act = c.conventions.feature_activation;
    q.spatial
        .par_chunks_mut(CHUNK * so)
        .zip(q.sigma.par_chunks_mut(CHUNK))
        .zip(q.diffuse.par_chunks_mut(CHUNK))
        .zip(features.par_chunks_mut(fstride))
        .zip(vdep.par_chunks_mut(vstride))
        .zip(color.par_chunks_mut(cstride))
        .enumerate()
        .for_each_init(
            || Batch::new(m),
            |batch, (ci, (((((sp, sig), dif), feat), vd), col))| {
                let first = ci * CHUNK;
                let p = &pts[first..(first + CHUNK).min(n)];
                for (si, p) in p.chunks(LANES).enumerate() {
                    let (b0, nl) = (si * LANES, p.len());
                    load_points(m, batch, p);
                    simd::encode(fma, m, batch);
                    simd::spatial(fma, m, batch);
                    store_rows(&batch.s, 0..so, nl, &mut sp[b0 * so..(b0 + nl) * so]);
                    for lane in 0..nl {
                        let s = |row: usize| Batch::at(&batch.s, row, lane);
                        sig[b0 + lane] = density_from_raw(s(0));
                        dif[b0 + lane] = [1, 2, 3].map(|j| sigmoid(s(j)));
                        for k in 0..nf {
                            feat[(b0 + lane) * nf + k] = activate_feature(act, s(4 + k));
                        }
                    }
                    let Some(d) = dirs else { continue };
                    let d = &d[first + b0..first + b0 + nl];
                    let mut scratch = std::mem::take(&mut batch.dir_scratch);
                    // `load_vdep_input` activates the raw features itself.
                    let sbuf = std::mem::take(&mut batch.s);
                    load_vdep_input(
                        m,
                        batch,
                        nl,
                        |lane, k| Batch::at(&sbuf, 4 + k, lane),
                        |lane| d[lane],
                        &mut scratch,
                    );
                    batch.s = sbuf;
                    batch.dir_scratch = scratch;
                    simd::vdep(fma, m, batch);
                    store_rows(&batch.v, 0..vo, nl, &mut vd[b0 * vo..(b0 + nl) * vo]);
                    for lane in 0..nl {
                        col[b0 + lane] = sample_color_with_diffuse(
                            c.conventions.color_mode,
                            c.split_diffuse_vdep,
                            dif[b0 + lane],
                            [1, 2, 3].map(|j| Batch::at(&batch.s, j, lane)),
                            [0, 1, 2].map(|j| Batch::at(&batch.v, j, lane)),
                        );
                    }
                }
            },
        );
    Ok(q)
}
