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

/// Copies `rows` (one sample per row of `width`) into the tiled layout (see [`at`]).
#[inline(always)]
fn rows_to_tiles(rows: &[f32], width: usize, tiles: &mut [f32]) {
    for (tile, rs) in tiles
        .chunks_exact_mut(width * TILE)
        .zip(rows.chunks(width * TILE))
    {
        for (s, row) in rs.chunks_exact(width).enumerate() {
            for (i, &v) in row.iter().enumerate() {
                tile[i * TILE + s] = v;
            }
        }
    }
}

/// The inverse of [`rows_to_tiles`]: as many rows as `rows` holds.
#[inline(always)]
fn tiles_to_rows(tiles: &[f32], width: usize, rows: &mut [f32]) {
    for (tile, rs) in tiles
        .chunks_exact(width * TILE)
        .zip(rows.chunks_mut(width * TILE))
    {
        for (s, row) in rs.chunks_exact_mut(width).enumerate() {
            for (i, v) in row.iter_mut().enumerate() {
                *v = tile[i * TILE + s];
            }
        }
    }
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
        rows_to_tiles(&enc[..n * e_len], e_len, &mut spatial[0]);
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
        let mut dir_enc = vec![0.0f32; vin - nf];
        for (li, &(j, dir)) in live.iter().enumerate() {
            for c in 0..nf {
                vdep[0][at(vin, li, c)] = spatial[ns][at(so, j, 4 + c)];
            }
            encode_dir(dir, net.shape.viewdir_pos_freq, &mut dir_enc);
            for (c, &e) in dir_enc.iter().enumerate() {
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
        tiles_to_rows(&self.dx, e_len, &mut d_enc[..n * e_len]);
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
            tiles_to_rows(&self.dy, l.n_out, &mut self.dy_rows[..n * l.n_out]);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::NetShape;

    /// One sample at a time, textbook loops: `y = act(b + sum_i x_i w_i)` in input order.
    fn layer(l: &Dense, x: &[f32], relu: bool) -> Vec<f32> {
        (0..l.n_out)
            .map(|o| {
                let mut a = l.b[o];
                for (i, &xi) in x.iter().enumerate() {
                    a += xi * l.w[i * l.n_out + o];
                }
                if relu {
                    a.max(0.0)
                } else {
                    a
                }
            })
            .collect()
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn a_chunk_is_one_sample_at_a_time() {
        let net = Network::new(NetShape::small(), 1.0, false, 5).unwrap();
        let (e_len, n) = (net.shape.encoded_len(), 21); // two full tiles and a partial one
        let enc: Vec<f32> = (0..n * e_len)
            .map(|i| ((i * 7919) % 613) as f32 / 300.0 - 1.0)
            .collect();
        let dir = |j: usize| Vec3::new(j as f32, 1.0, -2.0).normalize();
        let live: Vec<(usize, Vec3)> = (0..n).filter(|j| j % 3 != 1).map(|j| (j, dir(j))).collect();
        let mut mlps = ChunkMlps::forward(&net, &enc, n, &live);
        let ds: Vec<[f32; 4]> = (0..n).map(|j| [0.3, -0.2, j as f32 * 0.01, 0.5]).collect();
        let dv: Vec<[f32; 4]> = (0..live.len())
            .map(|li| [0.1, li as f32 * 0.02, -0.4, 0.0])
            .collect();
        let offsets = super::super::layer_offsets(&net);
        let mut g = vec![0.0; net.mlp_params()];
        let mut d_enc = vec![f32::NAN; n * e_len];
        mlps.backward(&net, &ds, &dv, &offsets, &mut g, &mut d_enc);

        let mut want_g = vec![0.0f32; net.mlp_params()];
        let so = net.shape.spatial_out();
        let mut live_at = live.iter().enumerate().peekable();
        for j in 0..n {
            // Forward, keeping each layer's input.
            let mut xs = vec![enc[j * e_len..(j + 1) * e_len].to_vec()];
            for (k, l) in net.spatial.iter().enumerate() {
                xs.push(layer(l, xs.last().unwrap(), k + 1 < net.spatial.len()));
            }
            let s = xs.last().unwrap().clone();
            for (c, &sc) in s.iter().enumerate() {
                assert_eq!(mlps.s(&net, j, c).to_bits(), sc.to_bits(), "s[{c}] of {j}");
            }
            let mut dy = vec![0.0f32; so];
            dy[..4].copy_from_slice(&ds[j]);
            let mut backward = |layers: &[Dense],
                                xs: &[Vec<f32>],
                                base: usize,
                                mut dy: Vec<f32>| {
                for k in (0..layers.len()).rev() {
                    let l = &layers[k];
                    let off = offsets[base + k];
                    for i in 0..l.n_in {
                        for o in 0..l.n_out {
                            want_g[off + i * l.n_out + o] += xs[k][i] * dy[o];
                        }
                    }
                    for o in 0..l.n_out {
                        want_g[off + l.n_in * l.n_out + o] += dy[o];
                    }
                    let dx: Vec<f32> = (0..l.n_in)
                        .map(|i| (0..l.n_out).fold(0.0, |a, o| a + l.w[i * l.n_out + o] * dy[o]))
                        .collect();
                    dy = if k > 0 {
                        dx.iter()
                            .zip(&xs[k])
                            .map(|(&d, &x)| if x > 0.0 { d } else { 0.0 })
                            .collect()
                    } else {
                        dx
                    };
                }
                dy
            };
            if let Some((li, _)) = live_at.next_if(|(_, &(lj, _))| lj == j) {
                let mut z = s[4..].to_vec();
                let mut de = vec![0.0; net.shape.vdep_in() - z.len()];
                encode_dir(dir(j), net.shape.viewdir_pos_freq, &mut de);
                z.extend(de);
                let mut vs = vec![z];
                for (k, l) in net.vdep.iter().enumerate() {
                    vs.push(layer(l, vs.last().unwrap(), k + 1 < net.vdep.len()));
                }
                for (c, &v) in vs[net.vdep.len()].iter().enumerate() {
                    assert_eq!(mlps.v(li, c).to_bits(), v.to_bits(), "v[{c}] of {j}");
                }
                let dz = backward(&net.vdep, &vs, net.spatial.len(), dv[li].to_vec());
                dy[4..].copy_from_slice(&dz[..so - 4]);
            }
            let de = backward(&net.spatial, &xs, 0, dy);
            assert_eq!(
                bits(&d_enc[j * e_len..(j + 1) * e_len]),
                bits(&de),
                "d_enc of {j}"
            );
        }
        assert_eq!(bits(&g), bits(&want_g), "the MLP gradients");
    }
}
