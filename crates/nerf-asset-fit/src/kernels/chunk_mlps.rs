//! Both MLPs over a chunk of samples at once, layer by layer, forward and backward.
//!
//! Why: one sample at a time, a layer's weights were loaded once per sample, its input
//! gradient `dx = W dy` was a serial chain of adds per input, and its weight gradient was a
//! load and a store of the whole `n_in x n_out` gradient per sample. Here the activations of a
//! chunk live in tiles of [`TILE`] samples, feature-major (`buf[tile][feature][lane]`), so the
//! forward and `dx` run one SIMD lane per sample, and the weight gradient of a layer is one pass
//! over the chunk with a block of the gradient held in registers.
//!
//! The same bits as one sample at a time: every output is the same sequence of IEEE operations
//! (a layer from its bias in input order, `dx` from 0 in output order, each gradient element in
//! sample order); only the interleaving between samples changed. The per-sample code skipped
//! weight-gradient terms whose input was 0; they are `+-0` and the sum they join never holds
//! `-0` (it starts at `+0`, and round-to-nearest cancels to `+0`), so adding them changes no
//! bit while the gradients are finite.

use glam::Vec3;

use crate::net::{encode_dir, Dense, Network};

/// Samples per tile: the lanes of one AVX2 vector (two SSE ones).
pub(super) const TILE: usize = 8;

/// One tile's row of a feature: a lane per sample.
type Lanes = [f32; TILE];

/// Index of sample `j`'s feature `i` in a tiled buffer of `width` features.
#[inline(always)]
fn at(width: usize, j: usize, i: usize) -> usize {
    (j / TILE) * width * TILE + i * TILE + j % TILE
}

#[inline(always)]
fn lanes(buf: &[f32], i: usize) -> &Lanes {
    buf[i * TILE..(i + 1) * TILE]
        .try_into()
        .expect("a tile row")
}

/// The activations of one chunk: every layer's input, for the backward.
pub(super) struct ChunkMlps {
    /// Samples in the chunk.
    n: usize,
    /// `spatial[k]` is spatial layer k's input; the last is the raw output `s`.
    spatial: Vec<Vec<f32>>,
    /// The same for the view-dependent MLP, over the live samples only.
    vdep: Vec<Vec<f32>>,
    /// Chunk index of each live sample (those whose view-dependent MLP runs), ascending.
    live: Vec<usize>,
    dy: Vec<f32>,
    dx: Vec<f32>,
    /// `dy` one sample per row, for the weight gradients.
    dy_rows: Vec<f32>,
}

fn tiled(n: usize, width: usize) -> Vec<f32> {
    vec![0.0; n.div_ceil(TILE) * width * TILE]
}

impl ChunkMlps {
    /// Runs both MLPs on `n` samples from their encodings `enc` (one row of
    /// `encoded_len` per sample); the view-dependent MLP only on `live`, each a chunk index
    /// (ascending) with its unit view direction.
    #[inline(always)]
    pub fn forward(net: &Network, enc: &[f32], n: usize, live: &[(usize, Vec3)]) -> ChunkMlps {
        let e_len = net.shape.encoded_len();
        let mut spatial = vec![tiled(n, e_len)];
        for j in 0..n {
            for (i, &e) in enc[j * e_len..(j + 1) * e_len].iter().enumerate() {
                spatial[0][at(e_len, j, i)] = e;
            }
        }
        let ns = net.spatial.len();
        for (k, l) in net.spatial.iter().enumerate() {
            let mut y = tiled(n, l.n_out);
            mlp_layer_fwd(l, &spatial[k], &mut y, k + 1 < ns);
            spatial.push(y);
        }
        let so = net.shape.spatial_out();
        let nf = so - 4;
        let vin = net.shape.vdep_in();
        let nl = live.len();
        let mut vdep = vec![tiled(nl, vin)];
        let mut d_enc = vec![0.0f32; vin - nf];
        for (li, &(j, dir)) in live.iter().enumerate() {
            for c in 0..nf {
                vdep[0][at(vin, li, c)] = spatial[ns][at(so, j, 4 + c)];
            }
            encode_dir(dir, net.shape.viewdir_pos_freq, &mut d_enc);
            for (c, &e) in d_enc.iter().enumerate() {
                vdep[0][at(vin, li, nf + c)] = e;
            }
        }
        if nl > 0 {
            let nv = net.vdep.len();
            for (k, l) in net.vdep.iter().enumerate() {
                let mut y = tiled(nl, l.n_out);
                mlp_layer_fwd(l, &vdep[k], &mut y, k + 1 < nv);
                vdep.push(y);
            }
        }
        ChunkMlps {
            n,
            spatial,
            vdep,
            live: live.iter().map(|&(j, _)| j).collect(),
            dy: Vec::new(),
            dx: Vec::new(),
            dy_rows: Vec::new(),
        }
    }

    /// Sample `j`'s raw spatial output `s[c]`.
    #[inline(always)]
    pub fn s(&self, net: &Network, j: usize, c: usize) -> f32 {
        self.spatial[net.spatial.len()][at(net.shape.spatial_out(), j, c)]
    }

    /// Live sample `li`'s raw view-dependent output `v[c]`.
    #[inline(always)]
    pub fn v(&self, li: usize, c: usize) -> f32 {
        self.vdep.last().expect("forward ran the vdep MLP")[at(4, li, c)]
    }

    /// Backward from the output gradients: `ds[j]` of sample j's `s[0..4]` (raw density and
    /// diffuse colour logits) and `dv[li]` of live sample li's `v`. Accumulates the layers'
    /// gradients into `g` (layer `k` at `offsets[k]`, spatial layers then vdep layers) and
    /// writes each sample's encoding gradient into `d_enc` (one row per sample).
    #[inline(always)]
    pub fn backward(
        &mut self,
        net: &Network,
        ds: &[[f32; 4]],
        dv: &[[f32; 4]],
        offsets: &[usize],
        g: &mut [f32],
        d_enc: &mut [f32],
    ) {
        let (n, nl) = (self.n, self.live.len());
        let ns = net.spatial.len();
        let so = net.shape.spatial_out();
        let nf = so - 4;
        // The vdep MLP's backward ends in the gradient of its feature inputs, s[4..].
        let mut d_feat = tiled(nl, nf);
        if nl > 0 {
            self.dy = tiled(nl, 4);
            for (li, d) in dv.iter().enumerate() {
                for (c, &x) in d.iter().enumerate() {
                    self.dy[at(4, li, c)] = x;
                }
            }
            self.mlp_bwd(&net.vdep, false, nl, &offsets[ns..], g, nf);
            std::mem::swap(&mut d_feat, &mut self.dx);
        }
        self.dy = tiled(n, so);
        for (j, d) in ds.iter().enumerate() {
            for (c, &x) in d.iter().enumerate() {
                self.dy[at(so, j, c)] = x;
            }
        }
        for (li, &j) in self.live.iter().enumerate() {
            for c in 0..nf {
                self.dy[at(so, j, 4 + c)] = d_feat[at(nf, li, c)];
            }
        }
        let e_len = net.shape.encoded_len();
        self.mlp_bwd(&net.spatial, true, n, &offsets[..ns], g, e_len);
        for j in 0..n {
            for (i, d) in d_enc[j * e_len..(j + 1) * e_len].iter_mut().enumerate() {
                *d = self.dx[at(e_len, j, i)];
            }
        }
    }

    /// Backward through `layers` (the spatial MLP when `spatial`, else the vdep one) over `n`
    /// samples from the last layer's output gradient in `self.dy`; leaves the gradient of the
    /// first layer's first `n_dx0` inputs in `self.dx`.
    #[inline(always)]
    fn mlp_bwd(
        &mut self,
        layers: &[Dense],
        spatial: bool,
        n: usize,
        offsets: &[usize],
        g: &mut [f32],
        n_dx0: usize,
    ) {
        for k in (0..layers.len()).rev() {
            let l = &layers[k];
            let x = if spatial {
                &self.spatial[k]
            } else {
                &self.vdep[k]
            };
            self.dy_rows.resize(n * l.n_out, 0.0);
            for j in 0..n {
                for o in 0..l.n_out {
                    self.dy_rows[j * l.n_out + o] = self.dy[at(l.n_out, j, o)];
                }
            }
            let off = offsets[k];
            weight_grad(l, x, &self.dy_rows, n, &mut g[off..off + l.params()]);
            let n_dx = if k == 0 { n_dx0 } else { l.n_in };
            self.dx = tiled(n, n_dx);
            for (dy, dx) in self
                .dy
                .chunks_exact(l.n_out * TILE)
                .zip(self.dx.chunks_exact_mut(n_dx * TILE))
            {
                tile_dx(l, dy, dx);
            }
            if k > 0 {
                // Through the ReLU of the layer below's output (= this layer's input).
                self.dy = self
                    .dx
                    .iter()
                    .zip(x)
                    .map(|(&d, &xi)| if xi > 0.0 { d } else { 0.0 })
                    .collect();
            }
        }
    }
}

/// One layer over every tile of `x` (`n_in` features) into `y` (`n_out`).
#[inline(always)]
fn mlp_layer_fwd(l: &Dense, x: &[f32], y: &mut [f32], relu: bool) {
    for (xt, yt) in x
        .chunks_exact(l.n_in * TILE)
        .zip(y.chunks_exact_mut(l.n_out * TILE))
    {
        tile_fwd(l, xt, yt, relu);
    }
}

/// `y = act(x W + b)` for one tile, each lane from the bias in input order (SEMANTICS.md
/// section 5), four outputs at a time so an input's lanes are loaded once for four.
#[inline(always)]
fn tile_fwd(l: &Dense, x: &[f32], y: &mut [f32], relu: bool) {
    let no = l.n_out;
    for o0 in (0..no).step_by(4) {
        let mut acc: [Lanes; 4] = std::array::from_fn(|k| [l.b[o0 + k]; TILE]);
        for i in 0..l.n_in {
            let xi = lanes(x, i);
            let w: &[f32; 4] = l.w[i * no + o0..i * no + o0 + 4]
                .try_into()
                .expect("four weights");
            for k in 0..4 {
                for s in 0..TILE {
                    acc[k][s] += xi[s] * w[k];
                }
            }
        }
        for (k, a) in acc.iter().enumerate() {
            let out = &mut y[(o0 + k) * TILE..(o0 + k + 1) * TILE];
            for (o, &v) in out.iter_mut().zip(a) {
                *o = if relu { v.max(0.0) } else { v };
            }
        }
    }
}

/// `dx = W dy` for one tile, the first `dx.len() / TILE` inputs, each lane from 0 in output
/// order, four inputs at a time.
#[inline(always)]
fn tile_dx(l: &Dense, dy: &[f32], dx: &mut [f32]) {
    let no = l.n_out;
    for i0 in (0..dx.len() / TILE).step_by(4) {
        let mut acc = [[0.0f32; TILE]; 4];
        for o in 0..no {
            let d = lanes(dy, o);
            for (k, a) in acc.iter_mut().enumerate() {
                let w = l.w[(i0 + k) * no + o];
                for s in 0..TILE {
                    a[s] += w * d[s];
                }
            }
        }
        for (k, a) in acc.iter().enumerate() {
            dx[(i0 + k) * TILE..(i0 + k + 1) * TILE].copy_from_slice(a);
        }
    }
}

/// The layer's gradient over `n` samples in order: `gw[i][o] += x_j[i] dy_j[o]` and
/// `gb[o] += dy_j[o]`; `x` tiled, `dy_rows` one sample per row.
#[inline(always)]
fn weight_grad(l: &Dense, x: &[f32], dy_rows: &[f32], n: usize, g: &mut [f32]) {
    let (ni, no) = (l.n_in, l.n_out);
    let (gw, gb) = g.split_at_mut(ni * no);
    for row in dy_rows.chunks_exact(no).take(n) {
        for (b, &d) in gb.iter_mut().zip(row) {
            *b += d;
        }
    }
    if no.is_multiple_of(8) {
        weight_grad_blocks::<8>(ni, no, x, dy_rows, n, gw);
    } else {
        weight_grad_blocks::<4>(ni, no, x, dy_rows, n, gw);
    }
}

/// [`weight_grad`]'s weights in blocks of 4 inputs x `OB` outputs held in registers over all
/// samples.
#[inline(always)]
fn weight_grad_blocks<const OB: usize>(
    ni: usize,
    no: usize,
    x: &[f32],
    dy_rows: &[f32],
    n: usize,
    gw: &mut [f32],
) {
    for i0 in (0..ni).step_by(4) {
        for o0 in (0..no).step_by(OB) {
            let mut acc: [[f32; OB]; 4] = std::array::from_fn(|k| {
                gw[(i0 + k) * no + o0..(i0 + k) * no + o0 + OB]
                    .try_into()
                    .expect("a block row")
            });
            for j in 0..n {
                let base = at(ni, j, i0);
                let xs: [f32; 4] = std::array::from_fn(|k| x[base + k * TILE]);
                let d: &[f32; OB] = dy_rows[j * no + o0..j * no + o0 + OB]
                    .try_into()
                    .expect("a block of dy");
                for k in 0..4 {
                    for o in 0..OB {
                        acc[k][o] += xs[k] * d[o];
                    }
                }
            }
            for (k, a) in acc.iter().enumerate() {
                gw[(i0 + k) * no + o0..(i0 + k) * no + o0 + OB].copy_from_slice(a);
            }
        }
    }
}
