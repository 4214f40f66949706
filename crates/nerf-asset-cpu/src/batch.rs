//! Structure-of-arrays evaluation of up to [`LANES`] samples at once: hash-grid encoding
//! (SEMANTICS.md section 4), spatial MLP (5) and view-dependent MLP (6).
//!
//! Each buffer holds one row of [`LANES`] values per feature (`buf[row * LANES + lane]`),
//! so the layer loops run across lanes and autovectorize while every lane still
//! accumulates its dot products in input order starting from the bias, exactly as the
//! scalar definition. The generic functions are instantiated twice by [`crate::simd`]
//! (with and without FMA); call them through there.

use glam::{UVec3, Vec3};
use nerf_asset_core::conventions::GridMode;
use nerf_asset_core::reference::{level_coords, HASH_PRIMES};
use nerf_asset_core::DenseLayer;

use crate::prepared::{CpuModel, Level};

/// Samples per batch.
pub const LANES: usize = 64;

/// Per-thread scratch for one batch; sized once from the model, reused for every batch.
pub(crate) struct Batch {
    /// Lanes in use (`<= LANES`); lanes beyond hold stale finite values and are ignored.
    pub n: usize,
    /// Warped positions in [0, 1]^3.
    pub u: Vec<Vec3>,
    /// Encoded features, `levels * features` rows.
    pub enc: Vec<f32>,
    h0: Vec<f32>,
    h1: Vec<f32>,
    /// Raw spatial output, `spatial_outputs` rows.
    pub s: Vec<f32>,
    /// vdep input, `vdep[0].n_in` rows: activated features, then the direction encoding.
    pub z: Vec<f32>,
    /// Raw vdep output, `vdep_outputs` rows.
    pub v: Vec<f32>,
    /// One direction encoding (`6 * viewdir_pos_freq` values).
    pub dir_scratch: Vec<f32>,
    /// Corner indices and weights of the level being encoded, corner-major
    /// (`idx[b][lane]`), so [`corners_of_lanes`] fills them in loops over lanes that
    /// vectorize.
    idx: Box<[[u32; LANES]; 8]>,
    wts: Box<[[f32; LANES]; 8]>,
}

impl Batch {
    pub(crate) fn new(m: &CpuModel) -> Batch {
        let c = &m.core;
        Batch {
            n: 0,
            u: vec![Vec3::ZERO; LANES],
            enc: vec![0.0; c.encoded_len() * LANES],
            h0: vec![0.0; m.max_width * LANES],
            h1: vec![0.0; m.max_width * LANES],
            s: vec![0.0; c.spatial_outputs() * LANES],
            z: vec![0.0; c.vdep[0].n_in * LANES],
            v: vec![0.0; c.vdep_outputs() * LANES],
            dir_scratch: vec![0.0; 6 * c.viewdir_pos_freq],
            idx: Box::new([[0; LANES]; 8]),
            wts: Box::new([[0.0; LANES]; 8]),
        }
    }

    /// Value of row `row`, lane `lane` of a SoA buffer.
    #[inline]
    pub(crate) fn at(buf: &[f32], row: usize, lane: usize) -> f32 {
        buf[row * LANES + lane]
    }
}

/// `a * b + c`, fused when compiled for FMA.
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Table indices of the 8 corners of the cell with base vertex `c` (corner bit 0 = x, 1 = y,
/// 2 = z). Equal to `reference::vertex_index(corner_vertex(c, b))` (tested), with the hash
/// products of each axis computed once.
#[inline(always)]
pub(crate) fn corner_indices(mode: GridMode, lv: Level, c: UVec3, table_size: u32) -> [u32; 8] {
    let mut idx = [0u32; 8];
    if lv.dense {
        debug_assert_eq!(mode, GridMode::Tcnn);
        let (r, t) = (lv.res as u64, table_size as u64);
        // (c.x + bx) + (c.y + by) r + (c.z + bz) r^2 = base + bx + by r + bz r^2, exactly.
        let base = c.x as u64 + c.y as u64 * r + c.z as u64 * r * r;
        let step = [1, r, r * r];
        for (b, slot) in idx.iter_mut().enumerate() {
            let i = base
                + (b & 1) as u64 * step[0]
                + (b >> 1 & 1) as u64 * step[1]
                + (b >> 2 & 1) as u64 * step[2];
            *slot = if lv.wraps_once {
                (if i >= t { i - t } else { i }) as u32
            } else {
                (i % t) as u32
            };
        }
        return idx;
    }
    let hx = [
        c.x.wrapping_mul(HASH_PRIMES[0]),
        (c.x + 1).wrapping_mul(HASH_PRIMES[0]),
    ];
    let hy = [
        c.y.wrapping_mul(HASH_PRIMES[1]),
        (c.y + 1).wrapping_mul(HASH_PRIMES[1]),
    ];
    let hz = [
        c.z.wrapping_mul(HASH_PRIMES[2]),
        (c.z + 1).wrapping_mul(HASH_PRIMES[2]),
    ];
    if table_size.is_power_of_two() {
        let mask = table_size - 1;
        for (b, slot) in idx.iter_mut().enumerate() {
            *slot = (hx[b & 1] ^ hy[b >> 1 & 1] ^ hz[b >> 2 & 1]) & mask;
        }
    } else {
        for (b, slot) in idx.iter_mut().enumerate() {
            *slot = (hx[b & 1] ^ hy[b >> 1 & 1] ^ hz[b >> 2 & 1]) % table_size;
        }
    }
    idx
}

/// Trilinear corner weights in corner order, each `(pick_x * pick_y) * pick_z` as in
/// `reference::corner_weight`.
#[inline(always)]
pub(crate) fn corner_weights(w: Vec3) -> [f32; 8] {
    let px = [1.0 - w.x, w.x];
    let py = [1.0 - w.y, w.y];
    let pz = [1.0 - w.z, w.z];
    let mut out = [0.0f32; 8];
    for (b, slot) in out.iter_mut().enumerate() {
        *slot = px[b & 1] * py[b >> 1 & 1] * pz[b >> 2 & 1];
    }
    out
}

/// Encodes lanes `0..batch.n` of `batch.u` into `batch.enc`.
///
/// Per level, a first pass computes every lane's 8 corner indices and weights
/// ([`corners_of_lanes`]) and prefetches their table entries; the second pass blends.
/// Lookups are the bottleneck on large tables (one cache miss per corner on the fine
/// levels), and separating the passes lets many misses be in flight.
#[inline(always)]
pub(crate) fn encode_generic<const FMA: bool>(m: &CpuModel, batch: &mut Batch) {
    let core = &m.core;
    let (t, f) = (core.table_size, core.features);
    let mode = core.conventions.grid_mode;
    let n = batch.n;
    let Batch {
        u, enc, idx, wts, ..
    } = batch;
    for (l, &lv) in m.levels.iter().enumerate() {
        let table = &m.table.as_slice()[l * t * f..(l + 1) * t * f];
        corners_of_lanes::<FMA>(mode, lv, t as u32, &u[..n], idx, wts);
        if lv.prefetch {
            for s in 0..n {
                for corner in idx.iter() {
                    crate::simd::prefetch(table, corner[s] as usize * f);
                }
            }
        }
        if f == 4 {
            // Four features are one SSE vector: 8 vector multiply-adds per lane and level.
            for s in 0..n {
                let ix: [u32; 8] = std::array::from_fn(|b| idx[b][s]);
                let wt: [f32; 8] = std::array::from_fn(|b| wts[b][s]);
                let acc = crate::simd::blend4_f16::<FMA>(table, &ix, &wt);
                for (k, a) in acc.iter().enumerate() {
                    enc[(l * 4 + k) * LANES + s] = *a;
                }
            }
        } else {
            for s in 0..n {
                for k in 0..f {
                    let mut acc = 0.0f32;
                    for b in 0..8 {
                        let e = table[idx[b][s] as usize * f + k].to_f32();
                        acc = madd::<FMA>(wts[b][s], e, acc);
                    }
                    enc[(l * f + k) * LANES + s] = acc;
                }
            }
        }
    }
}

/// Lanes `0..batch.n`'s corner indices at level `l` as the encoder computes them, into
/// `out` (the `hash_indices` probe).
#[inline(always)]
pub(crate) fn level_indices_generic<const FMA: bool>(
    m: &CpuModel,
    batch: &mut Batch,
    l: usize,
    out: &mut [[u32; 8]],
) {
    let (mode, t) = (m.core.conventions.grid_mode, m.core.table_size as u32);
    let Batch { u, n, idx, wts, .. } = batch;
    corners_of_lanes::<FMA>(mode, m.levels[l], t, &u[..*n], idx, wts);
    for (s, o) in out.iter_mut().enumerate().take(*n) {
        *o = std::array::from_fn(|b| idx[b][s]);
    }
}

/// The 8 corner indices and trilinear weights of every lane's cell at level `lv`,
/// corner-major: per lane the same operations as `level_coords`, [`corner_weights`] and
/// [`corner_indices`], written as loops over lanes that vectorize (tested through
/// `Backend::hash_indices` and the encode stage against the reference).
#[inline(always)]
pub(crate) fn corners_of_lanes<const FMA: bool>(
    mode: GridMode,
    lv: Level,
    table_size: u32,
    u: &[Vec3],
    idx: &mut [[u32; LANES]; 8],
    wts: &mut [[f32; LANES]; 8],
) {
    let n = u.len().min(LANES);
    if lv.res >= 1 << 22 {
        // Beyond the exact integer conversions below (no real asset): the scalar definitions.
        for (s, &us) in u.iter().enumerate() {
            let (base, w) = level_coords(mode, us, lv.res);
            let (ix, wt) = (
                corner_indices(mode, lv, base, table_size),
                corner_weights(w),
            );
            for b in 0..8 {
                (idx[b][s], wts[b][s]) = (ix[b], wt[b]);
            }
        }
        return;
    }
    // `level_coords`: x = u R (uniform hash) or u (R - 1) + 0.5 (tcnn), 0 <= x <= R < 2^22
    // (u is in [0, 1]), so truncation is `as u32`'s.
    let (scale, add) = match mode {
        GridMode::UniformHash => (lv.res as f32, None),
        GridMode::Tcnn => (lv.res as f32 - 1.0, Some(0.5f32)),
    };
    let mut c = [[0u32; LANES]; 3];
    let mut w = [[0.0f32; LANES]; 3];
    let mut x = [[0.0f32; LANES]; 3];
    for s in 0..n {
        x[0][s] = u[s].x * scale;
        x[1][s] = u[s].y * scale;
        x[2][s] = u[s].z * scale;
    }
    if let Some(add) = add {
        for row in x.iter_mut() {
            for v in row[..n].iter_mut() {
                *v += add;
            }
        }
    }
    for a in 0..3 {
        for s in 0..n {
            let v = x[a][s];
            if FMA {
                // With AVX: `trunc` is one rounding instruction, and an integer-valued f32
                // below 2^23 plus 2^23 has the integer in its mantissa bits (the saturating
                // float -> int conversion does not vectorize).
                let t = v.trunc();
                c[a][s] = (t + 8_388_608.0).to_bits() - 0x4B00_0000;
                w[a][s] = v - t;
            } else {
                let ci = v as i32;
                c[a][s] = ci as u32;
                w[a][s] = v - ci as f32;
            }
        }
    }
    // `corner_weights`: (pick_x * pick_y) * pick_z.
    for (b, row) in wts.iter_mut().enumerate() {
        let [bx, by, bz] = [b & 1 == 1, b >> 1 & 1 == 1, b >> 2 & 1 == 1];
        for s in 0..n {
            let px = if bx { w[0][s] } else { 1.0 - w[0][s] };
            let py = if by { w[1][s] } else { 1.0 - w[1][s] };
            let pz = if bz { w[2][s] } else { 1.0 - w[2][s] };
            row[s] = px * py * pz;
        }
    }
    if lv.dense && lv.wraps_once && table_size < 1 << 31 {
        // Every index is below 2T < 2^32: u32 arithmetic is exact.
        let (r, t) = (lv.res, table_size);
        for (b, row) in idx.iter_mut().enumerate() {
            let o = [b & 1, b >> 1 & 1, b >> 2 & 1].map(|v| v as u32);
            for s in 0..n {
                let i = (c[0][s] + o[0]) + (c[1][s] + o[1]) * r + (c[2][s] + o[2]) * (r * r);
                row[s] = if i >= t { i - t } else { i };
            }
        }
    } else if !lv.dense && table_size.is_power_of_two() {
        let mask = table_size - 1;
        for (b, row) in idx.iter_mut().enumerate() {
            let o = [b & 1, b >> 1 & 1, b >> 2 & 1].map(|v| v as u32);
            for s in 0..n {
                let hx = (c[0][s] + o[0]).wrapping_mul(HASH_PRIMES[0]);
                let hy = (c[1][s] + o[1]).wrapping_mul(HASH_PRIMES[1]);
                let hz = (c[2][s] + o[2]).wrapping_mul(HASH_PRIMES[2]);
                row[s] = (hx ^ hy ^ hz) & mask;
            }
        }
    } else {
        for s in 0..n {
            let base = UVec3::new(c[0][s], c[1][s], c[2][s]);
            let ix = corner_indices(mode, lv, base, table_size);
            for b in 0..8 {
                idx[b][s] = ix[b];
            }
        }
    }
}

/// One dense layer over the first `nblk` blocks of `W` lanes:
/// `out = act(b + sum_i in[i] W[i])`, accumulated in input order per lane.
///
/// One output row of `W` lanes at a time keeps `W / vector width` independent accumulator
/// registers (8 with `W = 64` on AVX2, `W = 32` on SSE2), enough to hide FMA latency, and
/// the input rows stream from L1.
#[inline(always)]
fn layer_generic<const FMA: bool, const W: usize>(
    l: &DenseLayer,
    input: &[f32],
    out: &mut [f32],
    nblk: usize,
    relu: bool,
) {
    let (n_in, n_out) = (l.n_in, l.n_out);
    for blk in 0..nblk {
        let s0 = blk * W;
        for o in 0..n_out {
            let mut acc = [l.b[o]; W];
            for i in 0..n_in {
                let x: &[f32; W] = input[i * LANES + s0..i * LANES + s0 + W]
                    .try_into()
                    .expect("block");
                let w = l.w[i * n_out + o];
                for s in 0..W {
                    acc[s] = madd::<FMA>(w, x[s], acc[s]);
                }
            }
            let row: &mut [f32; W] = (&mut out[o * LANES + s0..o * LANES + s0 + W])
                .try_into()
                .expect("block");
            for s in 0..W {
                row[s] = if relu { acc[s].max(0.0) } else { acc[s] };
            }
        }
    }
}

/// Runs `layers` (ReLU hidden, identity last) from `input` into `out`, using `h0`/`h1` between.
#[inline(always)]
fn mlp_generic<const FMA: bool>(
    layers: &[DenseLayer],
    input: &[f32],
    h0: &mut Vec<f32>,
    h1: &mut Vec<f32>,
    out: &mut [f32],
    n: usize,
) {
    for (k, layer) in layers.iter().enumerate() {
        let last = k + 1 == layers.len();
        let src: &[f32] = if k == 0 { input } else { h0 };
        let dst: &mut [f32] = if last { out } else { h1 };
        let l = layer;
        if crate::simd::layer64_fma::<FMA>(l.n_in, l.n_out, &l.w, &l.b, src, dst, !last) {
        } else if FMA {
            layer_generic::<FMA, 64>(layer, src, dst, n.div_ceil(64), !last);
        } else {
            layer_generic::<FMA, 32>(layer, src, dst, n.div_ceil(32), !last);
        }
        if !last {
            std::mem::swap(h0, h1);
        }
    }
}

/// Spatial MLP: `batch.enc` -> `batch.s`.
#[inline(always)]
pub(crate) fn spatial_generic<const FMA: bool>(m: &CpuModel, batch: &mut Batch) {
    let Batch {
        n, enc, h0, h1, s, ..
    } = batch;
    mlp_generic::<FMA>(&m.core.spatial, enc, h0, h1, s, *n);
}

/// vdep MLP: `batch.z` -> `batch.v`.
#[inline(always)]
pub(crate) fn vdep_generic<const FMA: bool>(m: &CpuModel, batch: &mut Batch) {
    let Batch {
        n, z, h0, h1, v, ..
    } = batch;
    mlp_generic::<FMA>(&m.core.vdep, z, h0, h1, v, *n);
}
