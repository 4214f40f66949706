//! The hot loops of training behind one seam, [`TrainKernels`], and their CPU implementation.
//!
//! Design: a training step is `forward_backward` (encoding, both MLPs, the loss of
//! SEMANTICS.md sections 5-7's outputs against per-sample targets, the hand-written backward
//! and the hash grid's scatter-add into a gradient table) then `adam_step` (dense Adam for the
//! MLPs, lazy Adam for the table: only the rows the batch touched move, with the global step's
//! bias correction, as TensorFlow's LazyAdam and instant-ngp do). On the CPU the scatter of a
//! level runs inside `adam_step`, just before the level's update, so the rows it wrote are
//! still in cache (`CpuKernels::table_grad` scatters first when a test reads the gradient). A wgpu implementation goes
//! beside [`CpuKernels`] as another `TrainKernels` (in a `kernels_wgpu` module behind a
//! feature): it would keep the table, the Adam moments and the gradient table on the device
//! and read back only [`StepStats`] and, at export, the parameters.
//!
//! The chunks and the lazy Adam run compiled for AVX2 where the CPU has it
//! ([`nerf_asset::avx2`], the CPU backend's dispatch): the loops are elementwise or in-order
//! sums and nothing is fused, so the results are the same bits as the generic build's.
//!
//! Determinism: samples are processed in fixed chunks of [`CHUNK`]; MLP gradients are summed
//! per chunk and the chunk sums added in chunk order; the table scatter runs one level per task,
//! each in sample order. The result therefore depends on the seed alone, not on the thread
//! count.

use glam::Vec3;
use rayon::prelude::*;

use nerf_asset_core::reference::sigmoid;

use nerf_asset::avx2::{self, Avx2Work};
use nerf_asset::corners::{prefetch, CornerLanes, GridLevel, LANES};

use crate::net::Network;

mod chunk_mlps;
mod per_sample;
use chunk_mlps::ChunkMlps;
pub use per_sample::SampleGrad;

/// Samples per work unit (fixed: the order of the gradient sums depends on it).
pub const CHUNK: usize = 256;

/// What a sample's raw density output `s[0]` is trained towards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DensityTarget {
    /// `s[0]` should equal the value (the surface's shell).
    Exact(f32),
    /// Any `s[0] >= value` is right (deep inside: opaque).
    AtLeast(f32),
    /// Any `s[0] <= value` is right (far outside: empty).
    AtMost(f32),
}

/// One training batch: positions (asset frame), unit view directions and targets.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub points: Vec<Vec3>,
    pub dirs: Vec<Vec3>,
    pub density: Vec<DensityTarget>,
    /// Display-referred target colour of each sample (used where `colour_weight > 0`).
    pub colour: Vec<[f32; 3]>,
    pub colour_weight: Vec<f32>,
}

impl Batch {
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Reorders the samples along a Morton curve of the box `lo..hi`, so consecutive samples
    /// (a chunk's, a level's scatter) share hash-table rows and cache lines; ties keep their
    /// order, so the result depends on the batch alone.
    pub fn sort_spatially(&mut self, lo: Vec3, hi: Vec3) {
        let scale = 1023.0 / (hi - lo).max(Vec3::splat(1e-30));
        let mut keys: Vec<(u32, u32)> = self
            .points
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let q = ((p - lo) * scale)
                    .clamp(Vec3::ZERO, Vec3::splat(1023.0))
                    .as_uvec3();
                (morton3(q.x, q.y, q.z), i as u32)
            })
            .collect();
        keys.sort_unstable();
        let order: Vec<usize> = keys.into_iter().map(|(_, i)| i as usize).collect();
        fn permute<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i]).collect();
        }
        permute(&mut self.points, &order);
        permute(&mut self.dirs, &order);
        permute(&mut self.density, &order);
        permute(&mut self.colour, &order);
        permute(&mut self.colour_weight, &order);
    }

    pub fn clear(&mut self) {
        self.points.clear();
        self.dirs.clear();
        self.density.clear();
        self.colour.clear();
        self.colour_weight.clear();
    }
}

/// The 30-bit Morton code of three 10-bit coordinates.
fn morton3(x: u32, y: u32, z: u32) -> u32 {
    fn spread(mut v: u32) -> u32 {
        v &= 0x3ff;
        v = (v | v << 16) & 0x0300_00ff;
        v = (v | v << 8) & 0x0300_f00f;
        v = (v | v << 4) & 0x030c_30c3;
        (v | v << 2) & 0x0924_9249
    }
    spread(x) | spread(y) << 1 | spread(z) << 2
}

/// Weights of the two loss terms: `density * (s0 - target)^2 + colour * w * |c - target|^2`,
/// averaged over the batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossWeights {
    pub density: f32,
    pub colour: f32,
}

/// What one `forward_backward` measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    /// Mean loss over the batch.
    pub loss: f64,
    /// Sum of squared colour errors over the samples with colour weight, per channel, ...
    pub colour_sq_err: f64,
    /// ... and the number of channel values summed.
    pub colour_count: u64,
    pub samples: u64,
}

impl StepStats {
    /// PSNR (dB) of the sample colours against their targets.
    pub fn colour_psnr(&self) -> f64 {
        if self.colour_count == 0 {
            return f64::NAN;
        }
        let mse = self.colour_sq_err / self.colour_count as f64;
        -10.0 * mse.max(1e-12).log10()
    }
}

/// Adam hyper-parameters (instant-ngp's: beta 0.9 / 0.99, eps 1e-15).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    /// The MLPs' learning rate relative to the step's (the table's).
    pub mlp_lr_scale: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            beta1: 0.9,
            beta2: 0.99,
            eps: 1e-15,
            mlp_lr_scale: 1.0,
        }
    }
}

/// The seam for the hot loops of a training step (see the module doc).
pub trait TrainKernels {
    /// Forward, loss and backward over `batch`; leaves the gradients for [`TrainKernels::adam_step`].
    fn forward_backward(
        &mut self,
        net: &Network,
        batch: &Batch,
        weights: &LossWeights,
    ) -> StepStats;
    /// Applies one Adam step of learning rate `lr` with the gradients of the last
    /// `forward_backward`, then clears them.
    fn adam_step(&mut self, net: &mut Network, adam: &AdamConfig, lr: f32);
    /// Backward from per-sample output gradients (what the volume renderer's compositing
    /// backward gives); leaves the gradients for `adam_step` as `forward_backward` does.
    fn backward_samples(
        &mut self,
        net: &Network,
        points: &[Vec3],
        dirs: &[Vec3],
        grads: &[SampleGrad],
    );
}

/// The CPU implementation: rayon over fixed chunks, per-level scatter, lazy table Adam.
#[derive(Debug)]
pub struct CpuKernels {
    mlp_grad: Vec<f32>,
    mlp_m: Vec<f32>,
    mlp_v: Vec<f32>,
    /// The table's optimizer state, one row per table row: `[grad; F], [m; F], [v; F]` then
    /// padding to [`TableState::stride`], so a row's gradient and both moments share one cache
    /// line (for `F <= 4`): the scatter and the lazy Adam miss once per row, not three times.
    table_state: TableState,
    /// Per level: the rows (relative to the level) the current batch touched.
    touched: Vec<RowSet>,
    d_enc: Vec<f32>,
    /// The warped points of the batch whose encoding gradient `d_enc` still awaits its scatter:
    /// `adam_step` scatters each level just before it updates it, so the level's state lines
    /// are still in cache for the update.
    pending: Option<Vec<Vec3>>,
    step: u32,
}

/// A set of rows of one level as a bitmap (64 KiB for 2^19 rows: it stays in L2, where a
/// list of rows needed a per-row stamp array and a sort before the in-order Adam walk).
#[derive(Debug, Clone)]
struct RowSet {
    words: Vec<u64>,
}

impl RowSet {
    fn new(rows: usize) -> RowSet {
        RowSet {
            words: vec![0; rows.div_ceil(64)],
        }
    }

    #[inline(always)]
    fn mark(&mut self, row: usize) {
        self.words[row / 64] |= 1 << (row % 64);
    }

    /// Moves the rows into `out` in ascending order and empties the set.
    fn take(&mut self, out: &mut Vec<u32>) {
        out.clear();
        for (i, word) in self.words.iter_mut().enumerate() {
            let mut bits = std::mem::take(word);
            while bits != 0 {
                out.push((i * 64) as u32 + bits.trailing_zeros());
                bits &= bits - 1;
            }
        }
    }
}

/// One 64-byte cache line of optimizer state.
#[repr(C, align(64))]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Line([f32; 16]);

/// Interleaved per-row gradient and Adam moments of the hash table (see [`CpuKernels`]).
#[derive(Debug)]
struct TableState {
    lines: Vec<Line>,
    /// Floats per row: the smallest power of two >= 3F up to 16, else 3F rounded up to
    /// whole lines, so no row straddles a line boundary.
    stride: usize,
    features: usize,
}

impl TableState {
    fn new(rows: usize, features: usize) -> TableState {
        let need = 3 * features;
        let stride = if need <= 16 {
            need.next_power_of_two()
        } else {
            need.div_ceil(16) * 16
        };
        TableState {
            lines: vec![Line([0.0; 16]); (rows * stride).div_ceil(16)],
            stride,
            features,
        }
    }

    fn floats(&self) -> &[f32] {
        bytemuck::cast_slice(&self.lines)
    }

    fn floats_mut(&mut self) -> &mut [f32] {
        bytemuck::cast_slice_mut(&mut self.lines)
    }

    /// The gradients alone, laid out as `Network::table`.
    fn grad(&self) -> Vec<f32> {
        let (f, s) = (self.features, self.stride);
        self.floats()
            .chunks_exact(s)
            .flat_map(|r| r[..f].iter().copied())
            .collect()
    }
}

/// Offsets of each layer's weights in the flat MLP parameter vector (weights then bias,
/// spatial layers then vdep layers).
fn layer_offsets(net: &Network) -> Vec<usize> {
    let mut off = 0;
    net.spatial
        .iter()
        .chain(&net.vdep)
        .map(|l| {
            let o = off;
            off += l.params();
            o
        })
        .collect()
}

impl CpuKernels {
    pub fn new(net: &Network) -> CpuKernels {
        let rows = net.shape.levels * net.shape.table_size;
        let p = net.mlp_params();
        CpuKernels {
            mlp_grad: vec![0.0; p],
            mlp_m: vec![0.0; p],
            mlp_v: vec![0.0; p],
            table_state: TableState::new(rows, net.shape.features),
            touched: vec![RowSet::new(net.shape.table_size); net.shape.levels],
            d_enc: Vec::new(),
            pending: None,
            step: 0,
        }
    }

    /// The MLP gradients of the last `forward_backward` (layout: per layer weights
    /// `w[i * n_out + o]` then bias; spatial layers, then vdep layers).
    pub fn mlp_grad(&self) -> &[f32] {
        &self.mlp_grad
    }

    /// The table gradient of the last `forward_backward`, laid out as `Network::table` (a
    /// copy: the kernels keep it interleaved with the moments). Scatters a pending gradient
    /// first (`adam_step` then only updates).
    pub fn table_grad(&mut self, net: &Network) -> Vec<f32> {
        self.flush_scatter(net);
        self.table_state.grad()
    }

    /// Leaves `self.d_enc` (one row per point) to be scattered into the table gradient by
    /// the next `adam_step` (or `table_grad`). A backward pass calls [`Self::flush_scatter`]
    /// before it overwrites `d_enc`, so two passes before one update add up.
    pub(crate) fn defer_scatter(&mut self, net: &Network, points: &[Vec3]) {
        debug_assert!(self.pending.is_none(), "flushed before d_enc was written");
        self.step += 1;
        self.pending = Some(points.iter().map(|&p| net.unit(p)).collect());
    }

    /// Scatters a pending gradient into the table gradient, one level per task.
    pub(crate) fn flush_scatter(&mut self, net: &Network) {
        let Some(units) = self.pending.take() else {
            return;
        };
        let stride = self.table_state.stride;
        let d_enc = &self.d_enc;
        self.table_state
            .floats_mut()
            .par_chunks_mut(net.shape.table_size * stride)
            .zip(self.touched.par_iter_mut())
            .enumerate()
            .for_each(|(l, (state, touched))| {
                let scatter = Scatter::new(net, &units, d_enc);
                scatter.level(l, &net.grid_level(l), state, stride, touched)
            });
    }
}

/// The raw spatial output `s` (stride `spatial_out`) and sample colour (SEMANTICS.md
/// section 7, additive) of each point seen along `dirs`: the trainer's own inference,
/// checked against the engine's query in the tests.
pub fn predict(net: &Network, points: &[Vec3], dirs: &[Vec3]) -> (Vec<f32>, Vec<[f32; 3]>) {
    let so = net.shape.spatial_out();
    let per: Vec<(Vec<f32>, Vec<[f32; 3]>)> = points
        .par_chunks(CHUNK)
        .zip(dirs.par_chunks(CHUNK))
        .map(|(ps, ds)| {
            let e_len = net.shape.encoded_len();
            let mut enc = vec![0.0f32; ps.len() * e_len];
            net.encode_many(ps, &mut enc);
            let live: Vec<(usize, Vec3)> = if net.vdep_frozen {
                Vec::new()
            } else {
                ds.iter()
                    .map(|d| d.normalize_or_zero())
                    .enumerate()
                    .collect()
            };
            let mlps = ChunkMlps::forward(net, &enc, ps.len(), &live);
            let frozen = frozen_vdep_logits(net);
            let mut s_out = Vec::with_capacity(ps.len() * so);
            let mut c_out = Vec::with_capacity(ps.len());
            for j in 0..ps.len() {
                s_out.extend((0..so).map(|c| mlps.s(net, j, c)));
                let v = if net.vdep_frozen {
                    frozen
                } else {
                    [0, 1, 2].map(|c| mlps.v(j, c))
                };
                let s = &s_out[j * so..];
                c_out.push([0, 1, 2].map(|c| (sigmoid(s[1 + c]) + sigmoid(v[c])).min(1.0)));
            }
            (s_out, c_out)
        })
        .collect();
    let mut s = Vec::with_capacity(points.len() * so);
    let mut c = Vec::with_capacity(points.len());
    for (a, b) in per {
        s.extend(a);
        c.extend(b);
    }
    (s, c)
}

/// The vdep logits of a frozen (unlit) view-dependent MLP: its output bias.
#[inline]
fn frozen_vdep_logits(net: &Network) -> [f32; 3] {
    let b = &net.vdep.last().expect("validated").b;
    [b[0], b[1], b[2]]
}

/// Forward, loss and backward of one chunk: returns its MLP gradient sum and stats, writes
/// the encoding's gradient `d_enc`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn chunk_fwd_bwd(
    net: &Network,
    batch: &Batch,
    range: std::ops::Range<usize>,
    weights: &LossWeights,
    inv_n: f32,
    offsets: &[usize],
    n_params: usize,
    d_enc: &mut [f32],
) -> (Vec<f32>, StepStats) {
    let mut g = vec![0.0f32; n_params];
    let mut stats = StepStats::default();
    let e_len = net.shape.encoded_len();
    let n = range.len();
    let mut enc = vec![0.0f32; n * e_len];
    net.encode_many(&batch.points[range.clone()], &mut enc);
    // The view-dependent MLP runs (and learns) only where the colour term counts.
    let live: Vec<(usize, Vec3)> = if net.vdep_frozen {
        Vec::new()
    } else {
        range
            .clone()
            .enumerate()
            .filter(|&(_, i)| batch.colour_weight[i] > 0.0)
            .map(|(j, i)| (j, batch.dirs[i]))
            .collect()
    };
    let mut mlps = ChunkMlps::forward(net, &enc, n, &live);
    let frozen = frozen_vdep_logits(net);
    let mut ds = vec![[0.0f32; 4]; n];
    let mut dv = vec![[0.0f32; 4]; live.len()];
    let mut li = 0;
    for (j, i) in range.enumerate() {
        let cw = batch.colour_weight[i];
        let s = [0, 1, 2, 3].map(|c| mlps.s(net, j, c));
        // Density term on the raw output s0 (the density grid bakes s0; sigma = exp(s0)).
        let r = match batch.density[i] {
            DensityTarget::Exact(t) => s[0] - t,
            DensityTarget::AtLeast(t) => (s[0] - t).min(0.0),
            DensityTarget::AtMost(t) => (s[0] - t).max(0.0),
        };
        let mut loss = (weights.density * r * r) as f64;
        ds[j][0] = 2.0 * weights.density * r * inv_n;
        if cw > 0.0 {
            let v = if net.vdep_frozen {
                frozen
            } else {
                [0, 1, 2].map(|c| mlps.v(li, c))
            };
            let t = batch.colour[i];
            let mut dvj = [0.0f32; 4];
            for c in 0..3 {
                let diff = sigmoid(s[1 + c]);
                let spec = sigmoid(v[c]);
                let sum = diff + spec;
                let col = sum.min(1.0);
                let e = col - t[c];
                loss += (weights.colour * cw * e * e) as f64;
                stats.colour_sq_err += (e * e) as f64;
                stats.colour_count += 1;
                if sum < 1.0 {
                    let dc = 2.0 * weights.colour * cw * e * inv_n;
                    ds[j][1 + c] = dc * diff * (1.0 - diff);
                    dvj[c] = dc * spec * (1.0 - spec);
                }
            }
            if !net.vdep_frozen {
                dv[li] = dvj;
                li += 1;
            }
        }
        stats.loss += loss;
    }
    mlps.backward(net, &ds, &dv, offsets, &mut g, d_enc);
    (g, stats)
}

/// [`chunk_fwd_bwd`]'s arguments, so it runs compiled for AVX2 where the CPU has it (the same
/// bits: the layer loops are elementwise or in-order sums, and nothing is fused).
struct ChunkFwdBwd<'a> {
    net: &'a Network,
    batch: &'a Batch,
    range: std::ops::Range<usize>,
    weights: &'a LossWeights,
    inv_n: f32,
    offsets: &'a [usize],
    n_params: usize,
    d_enc: &'a mut [f32],
}

impl Avx2Work for ChunkFwdBwd<'_> {
    type Output = (Vec<f32>, StepStats);

    #[inline(always)]
    fn run(self) -> Self::Output {
        chunk_fwd_bwd(
            self.net,
            self.batch,
            self.range,
            self.weights,
            self.inv_n,
            self.offsets,
            self.n_params,
            self.d_enc,
        )
    }
}

impl TrainKernels for CpuKernels {
    fn backward_samples(
        &mut self,
        net: &Network,
        points: &[Vec3],
        dirs: &[Vec3],
        grads: &[SampleGrad],
    ) {
        self.backward_samples_cpu(net, points, dirs, grads);
    }

    fn forward_backward(
        &mut self,
        net: &Network,
        batch: &Batch,
        weights: &LossWeights,
    ) -> StepStats {
        self.flush_scatter(net);
        let n = batch.len();
        let e_len = net.shape.encoded_len();
        self.d_enc.resize(n * e_len, 0.0);
        let offsets = layer_offsets(net);
        let n_params = self.mlp_grad.len();
        let inv_n = 1.0 / n.max(1) as f32;
        let parts: Vec<(Vec<f32>, StepStats)> = self
            .d_enc
            .par_chunks_mut(CHUNK * e_len)
            .enumerate()
            .map(|(c, de)| {
                avx2::run(ChunkFwdBwd {
                    net,
                    batch,
                    range: c * CHUNK..((c + 1) * CHUNK).min(n),
                    weights,
                    inv_n,
                    offsets: &offsets,
                    n_params,
                    d_enc: de,
                })
            })
            .collect();
        let mut stats = StepStats {
            samples: n as u64,
            ..StepStats::default()
        };
        for (g, s) in parts {
            for (a, b) in self.mlp_grad.iter_mut().zip(&g) {
                *a += b;
            }
            stats.loss += s.loss;
            stats.colour_sq_err += s.colour_sq_err;
            stats.colour_count += s.colour_count;
        }
        stats.loss *= inv_n as f64;

        self.defer_scatter(net, &batch.points);
        stats
    }

    fn adam_step(&mut self, net: &mut Network, adam: &AdamConfig, lr: f32) {
        let t = self.step.max(1) as i32;
        let bc1 = 1.0 - adam.beta1.powi(t);
        let bc2 = 1.0 - adam.beta2.powi(t);
        let step = AdamStep {
            b1: adam.beta1,
            b2: adam.beta2,
            eps: adam.eps,
            lr: lr * adam.mlp_lr_scale,
            bc1,
            bc2,
        };
        // Dense Adam over the MLPs (a frozen vdep MLP keeps its constant).
        let mut off = 0;
        let n_spatial = net.spatial.len();
        let frozen = net.vdep_frozen;
        for (k, l) in net
            .spatial
            .iter_mut()
            .chain(net.vdep.iter_mut())
            .enumerate()
        {
            let live = k < n_spatial || !frozen;
            for p in l.w.iter_mut().chain(l.b.iter_mut()) {
                if live {
                    let mut pv = [*p];
                    let (m, v) = (&mut self.mlp_m[off], &mut self.mlp_v[off]);
                    let (mut mv, mut vv) = ([*m], [*v]);
                    step.update(&mut pv, &[self.mlp_grad[off]], &mut mv, &mut vv);
                    (*p, *m, *v) = (pv[0], mv[0], vv[0]);
                }
                self.mlp_grad[off] = 0.0;
                off += 1;
            }
        }
        // Lazy Adam over the rows the batch touched, one level per task: the level's pending
        // scatter, then its update in row order (the rows' updates are independent, so the
        // order changes no bits), each batch of rows prefetched while the batch before it is
        // updated: they miss the cache otherwise (the table and its state are 320 MiB at the
        // default sizes); scattered just before, the level's state lines are mostly still in
        // cache.
        let tsz = net.shape.table_size;
        let f = net.shape.features;
        let stride = self.table_state.stride;
        let adam = AdamStep { lr, ..step };
        let pending = self.pending.take();
        let scatter = pending.as_ref().map(|u| Scatter::new(net, u, &self.d_enc));
        let levels: Vec<GridLevel> = (0..net.shape.levels).map(|l| net.grid_level(l)).collect();
        net.table
            .par_chunks_mut(tsz * f)
            .zip(self.table_state.floats_mut().par_chunks_mut(tsz * stride))
            .zip(self.touched.par_iter_mut())
            .enumerate()
            .for_each(|(l, ((params, state), touched))| {
                if let Some(scatter) = &scatter {
                    scatter.level(l, &levels[l], state, stride, touched);
                }
                avx2::run(AdamLevel {
                    adam: &adam,
                    params,
                    state,
                    touched,
                    features: f,
                    stride,
                })
            });
    }
}

/// The encoding's scatter-add of `d_enc` (one row per point) into the table gradient, a level
/// at a time: [`Scatter::level`] adds level `l` into its `state` in sample order and marks the
/// touched rows. Corners come [`LANES`]
/// points at a time from the CPU encoder's kernel, and a batch's state rows are prefetched
/// before its adds (the same adds in the same order as one point at a time).
struct Scatter<'a> {
    /// The batch's warped points.
    units: &'a [Vec3],
    d_enc: &'a [f32],
    features: usize,
    encoded_len: usize,
}

impl Scatter<'_> {
    fn new<'a>(net: &Network, units: &'a [Vec3], d_enc: &'a [f32]) -> Scatter<'a> {
        Scatter {
            units,
            d_enc,
            features: net.shape.features,
            encoded_len: net.shape.encoded_len(),
        }
    }

    fn level(
        &self,
        l: usize,
        level: &GridLevel,
        state: &mut [f32],
        stride: usize,
        touched: &mut RowSet,
    ) {
        let (f, e_len, d_enc, units) = (self.features, self.encoded_len, self.d_enc, self.units);
        let mut lanes = CornerLanes::new();
        let grad = |i: usize| &d_enc[i * e_len + l * f..i * e_len + (l + 1) * f];
        for (block, us) in units.chunks(LANES).enumerate() {
            lanes.compute(level, us);
            let first = block * LANES;
            if level.worth_prefetching() {
                for s in 0..us.len() {
                    if grad(first + s).iter().any(|&x| x != 0.0) {
                        for b in 0..8 {
                            prefetch(state, lanes.row(s, b) as usize * stride);
                        }
                    }
                }
            }
            for s in 0..us.len() {
                let g = grad(first + s);
                if g.iter().all(|&x| x == 0.0) {
                    continue;
                }
                for b in 0..8 {
                    let r = lanes.row(s, b) as usize;
                    touched.mark(r);
                    add_scaled(
                        &mut state[r * stride..r * stride + f],
                        lanes.weight(s, b),
                        g,
                    );
                }
            }
        }
    }
}

/// `acc[k] += w * x[k]`, each element on its own (the order within a row does not matter):
/// four features, the spec's default, are one vector operation instead of a loop of unknown
/// length.
#[inline(always)]
pub(crate) fn add_scaled(acc: &mut [f32], w: f32, x: &[f32]) {
    // Both are one row of `F` features; the zip below would hide a mismatch.
    debug_assert_eq!(acc.len(), x.len(), "a row and its addend");
    if let (Ok(a), Ok(x)) = (
        <&mut [f32; 4]>::try_from(&mut *acc),
        <&[f32; 4]>::try_from(x),
    ) {
        for k in 0..4 {
            a[k] += w * x[k];
        }
    } else {
        for (a, &x) in acc.iter_mut().zip(x) {
            *a += w * x;
        }
    }
}

/// Adam's constants for one step.
#[derive(Debug, Clone, Copy)]
struct AdamStep {
    b1: f32,
    b2: f32,
    eps: f32,
    lr: f32,
    /// The bias corrections `1 - beta^t`.
    bc1: f32,
    bc2: f32,
}

impl AdamStep {
    /// One element's update: the textbook Adam (the moments, then the bias-corrected step),
    /// elementwise over `N` lanes, so every lane is the same IEEE operations in the same order
    /// whatever `N` and the vector width (division and square root are exact per lane).
    #[inline(always)]
    fn update<const N: usize>(
        &self,
        p: &mut [f32; N],
        g: &[f32; N],
        m: &mut [f32; N],
        v: &mut [f32; N],
    ) {
        for i in 0..N {
            m[i] = self.b1 * m[i] + (1.0 - self.b1) * g[i];
            v[i] = self.b2 * v[i] + (1.0 - self.b2) * g[i] * g[i];
            p[i] -= self.lr * (m[i] / self.bc1) / ((v[i] / self.bc2).sqrt() + self.eps);
        }
    }
}

/// The lazy Adam of one level's touched rows, compiled for AVX2 where the CPU has it: its
/// divisions and square roots bound it, and AVX2 does eight lanes of them at a time.
struct AdamLevel<'a> {
    adam: &'a AdamStep,
    params: &'a mut [f32],
    state: &'a mut [f32],
    touched: &'a mut RowSet,
    features: usize,
    stride: usize,
}

impl Avx2Work for AdamLevel<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let AdamLevel {
            adam,
            params: p,
            state,
            touched,
            features: f,
            stride,
        } = self;
        // A row's groups of four features (a row's `[grad; F], [m; F], [v; F]` come in fours
        // too), two groups a vector of eight lanes. No closures here: one that LLVM does not
        // inline is compiled without AVX2.
        let mut rows = Vec::new();
        touched.take(&mut rows);
        let mut groups = Vec::with_capacity(LANES * f.div_ceil(4));
        let batches = rows.len().div_ceil(LANES);
        for i in 0..=batches {
            // Prefetch batch i while batch i - 1 is updated: a batch's lines are then a whole
            // batch's work on their way (prefetched just before their own update they stalled).
            for &r in &rows[(i * LANES).min(rows.len())..((i + 1) * LANES).min(rows.len())] {
                prefetch(p, r as usize * f);
                prefetch(state, r as usize * stride);
            }
            if i == 0 {
                continue;
            }
            let batch = &rows[(i - 1) * LANES..(i * LANES).min(rows.len())];
            if !f.is_multiple_of(4) {
                for &r in batch {
                    let r = r as usize;
                    for k in 0..f {
                        let (gi, mi, vi) =
                            (r * stride + k, r * stride + f + k, r * stride + 2 * f + k);
                        let mut pk = [p[r * f + k]];
                        let (mut m, mut v) = ([state[mi]], [state[vi]]);
                        adam.update(&mut pk, &[state[gi]], &mut m, &mut v);
                        p[r * f + k] = pk[0];
                        (state[gi], state[mi], state[vi]) = (0.0, m[0], v[0]);
                    }
                }
                continue;
            }
            groups.clear();
            for &r in batch {
                let r = r as usize;
                for k in (0..f).step_by(4) {
                    groups.push((r * f + k, r * stride + k));
                }
            }
            let mut pairs = groups.chunks_exact(2);
            for pair in &mut pairs {
                let [(pa, sa), (pb, sb)] = [pair[0], pair[1]];
                let mut pv = eight(p, pa, pb);
                let g = eight(state, sa, sb);
                let mut m = eight(state, sa + f, sb + f);
                let mut v = eight(state, sa + 2 * f, sb + 2 * f);
                adam.update(&mut pv, &g, &mut m, &mut v);
                for (h, po, so) in [(0, pa, sa), (4, pb, sb)] {
                    store_group(
                        p,
                        state,
                        po,
                        so,
                        f,
                        [half(&pv, h), half(&m, h), half(&v, h)],
                    );
                }
            }
            for &(po, so) in pairs.remainder() {
                let mut pv = four(p, po);
                let (mut m, mut v) = (four(state, so + f), four(state, so + 2 * f));
                adam.update(&mut pv, &four(state, so), &mut m, &mut v);
                store_group(p, state, po, so, f, [pv, m, v]);
            }
        }
    }
}

/// `x[a..a + 4]` then `x[b..b + 4]` as eight lanes.
#[inline(always)]
fn eight(x: &[f32], a: usize, b: usize) -> [f32; 8] {
    let mut out = [0.0; 8];
    out[..4].copy_from_slice(&x[a..a + 4]);
    out[4..].copy_from_slice(&x[b..b + 4]);
    out
}

#[inline(always)]
fn four(x: &[f32], a: usize) -> [f32; 4] {
    x[a..a + 4].try_into().expect("four floats")
}

/// Lanes `h..h + 4` of eight.
#[inline(always)]
fn half(x: &[f32; 8], h: usize) -> [f32; 4] {
    x[h..h + 4].try_into().expect("four lanes")
}

/// Writes back a group of four features after its update: the parameters at `p[po..]`, and at
/// `state[so..]` a cleared gradient and the new moments (`[grad; F], [m; F], [v; F]`).
#[inline(always)]
fn store_group(
    p: &mut [f32],
    state: &mut [f32],
    po: usize,
    so: usize,
    f: usize,
    [pv, m, v]: [[f32; 4]; 3],
) {
    p[po..po + 4].copy_from_slice(&pv);
    state[so..so + 4].fill(0.0);
    state[so + f..so + f + 4].copy_from_slice(&m);
    state[so + 2 * f..so + 2 * f + 4].copy_from_slice(&v);
}

#[cfg(test)]
mod tests {
    use super::add_scaled;

    #[test]
    fn add_scaled_is_the_textbook_loop_for_every_width() {
        for f in [1, 2, 3, 4, 8] {
            let x: Vec<f32> = (0..f).map(|k| (k as f32 - 1.3) * 0.37).collect();
            let start: Vec<f32> = (0..f).map(|k| 1.0 / (k as f32 + 3.0)).collect();
            let mut got = start.clone();
            add_scaled(&mut got, 0.7, &x);
            let want: Vec<f32> = start.iter().zip(&x).map(|(&a, &x)| a + 0.7 * x).collect();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{f} features");
        }
    }
}
