//! The volume renderer's half of the seam on the CPU: the backward of the network from
//! per-sample output gradients (`dL/ds0` and `dL/dcolour`, which the compositing backward
//! produces), accumulated into the same gradient buffers `adam_step` consumes.
//!
//! The forward of a sample is recomputed here rather than kept from the compositing's forward
//! ([`super::predict`]): a ray's samples are known only after its march, and recomputing costs
//! one forward while keeping every activation would cost memory per sample.

use glam::Vec3;
use rayon::prelude::*;

use nerf_asset::avx2::{self, Avx2Work};
use nerf_asset_core::reference::sigmoid;

use super::{forward_mlps, layer_bwd, layer_offsets, vdep_logits, CpuKernels, Scratch, CHUNK};
use crate::net::{Network, MAX_WIDTH};

/// The gradient of the loss with respect to one sample's outputs: its raw density `s[0]` and
/// its colour (SEMANTICS.md section 7, additive; before the `min(.., 1)`, which this backward
/// applies).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleGrad {
    pub d_s0: f32,
    pub d_rgb: [f32; 3],
}

#[inline(always)]
fn chunk_bwd(
    net: &Network,
    points: &[Vec3],
    dirs: &[Vec3],
    grads: &[SampleGrad],
    offsets: &[usize],
    n_params: usize,
    d_enc: &mut [f32],
) -> Vec<f32> {
    let mut g = vec![0.0f32; n_params];
    let mut sc = Scratch::new(net);
    let e_len = net.shape.encoded_len();
    let ns = net.spatial.len();
    let nv = net.vdep.len();
    let so = net.shape.spatial_out();
    let nf = so - 4;
    let mut ds = [0.0f32; MAX_WIDTH];
    let mut enc = vec![0.0f32; points.len() * e_len];
    net.encode_many(points, &mut enc);
    for (j, (&d, gr)) in dirs.iter().zip(grads).enumerate() {
        let live_vdep = !net.vdep_frozen && gr.d_rgb.iter().any(|&x| x != 0.0);
        let dir = (!net.vdep_frozen).then(|| d.normalize_or_zero());
        sc.spatial[0][..e_len].copy_from_slice(&enc[j * e_len..(j + 1) * e_len]);
        forward_mlps(net, dir, &mut sc);
        let s = sc.spatial[ns];
        ds[..so].iter_mut().for_each(|x| *x = 0.0);
        ds[0] = gr.d_s0;
        let v = vdep_logits(net, &sc);
        let mut dv = [0.0f32; 4];
        for c in 0..3 {
            let diff = sigmoid(s[1 + c]);
            let spec = sigmoid(v[c]);
            if diff + spec < 1.0 {
                ds[1 + c] = gr.d_rgb[c] * diff * (1.0 - diff);
                dv[c] = gr.d_rgb[c] * spec * (1.0 - spec);
            }
        }
        if live_vdep {
            sc.dy[..4].copy_from_slice(&dv);
            for k in (0..nv).rev() {
                let l = &net.vdep[k];
                let off = offsets[ns + k];
                let n_dx = if k == 0 { nf } else { l.n_in };
                let (x, dy, dx) = (&sc.vdep[k], &sc.dy, &mut sc.dx[..n_dx]);
                layer_bwd(l, x, dy, &mut g[off..off + l.params()], dx);
                if k > 0 {
                    for (o, d) in sc.dy[..l.n_in].iter_mut().enumerate() {
                        *d = if sc.vdep[k][o] > 0.0 { sc.dx[o] } else { 0.0 };
                    }
                }
            }
            ds[4..4 + nf].copy_from_slice(&sc.dx[..nf]);
        }
        sc.dy[..so].copy_from_slice(&ds[..so]);
        let de = &mut d_enc[j * e_len..(j + 1) * e_len];
        for k in (0..ns).rev() {
            let l = &net.spatial[k];
            let off = offsets[k];
            let (x, dy) = (&sc.spatial[k], &sc.dy);
            if k == 0 {
                layer_bwd(l, x, dy, &mut g[off..off + l.params()], de);
            } else {
                let dx = &mut sc.dx[..l.n_in];
                layer_bwd(l, x, dy, &mut g[off..off + l.params()], dx);
                for (o, d) in sc.dy[..l.n_in].iter_mut().enumerate() {
                    *d = if sc.spatial[k][o] > 0.0 {
                        sc.dx[o]
                    } else {
                        0.0
                    };
                }
            }
        }
    }
    g
}

/// [`chunk_bwd`]'s arguments, so it runs compiled for AVX2 where the CPU has it (the same bits,
/// as the forward-backward's chunks).
struct ChunkBwd<'a> {
    net: &'a Network,
    points: &'a [Vec3],
    dirs: &'a [Vec3],
    grads: &'a [SampleGrad],
    offsets: &'a [usize],
    n_params: usize,
    d_enc: &'a mut [f32],
}

impl Avx2Work for ChunkBwd<'_> {
    type Output = Vec<f32>;

    #[inline(always)]
    fn run(self) -> Vec<f32> {
        chunk_bwd(
            self.net,
            self.points,
            self.dirs,
            self.grads,
            self.offsets,
            self.n_params,
            self.d_enc,
        )
    }
}

impl CpuKernels {
    /// Backward of the network from per-sample output gradients; accumulates the MLP and
    /// table gradients for the next `adam_step` (deterministic as `forward_backward`).
    pub fn backward_samples_cpu(
        &mut self,
        net: &Network,
        points: &[Vec3],
        dirs: &[Vec3],
        grads: &[SampleGrad],
    ) {
        let n = points.len();
        assert!(
            dirs.len() == n && grads.len() == n,
            "one direction and gradient per point"
        );
        let e_len = net.shape.encoded_len();
        self.d_enc.resize(n * e_len, 0.0);
        let offsets = layer_offsets(net);
        let n_params = self.mlp_grad.len();
        let parts: Vec<Vec<f32>> = self
            .d_enc
            .par_chunks_mut(CHUNK * e_len)
            .enumerate()
            .map(|(c, de)| {
                let r = c * CHUNK..((c + 1) * CHUNK).min(n);
                avx2::run(ChunkBwd {
                    net,
                    points: &points[r.clone()],
                    dirs: &dirs[r.clone()],
                    grads: &grads[r],
                    offsets: &offsets,
                    n_params,
                    d_enc: de,
                })
            })
            .collect();
        for g in parts {
            for (a, b) in self.mlp_grad.iter_mut().zip(&g) {
                *a += b;
            }
        }
        self.scatter(net, points);
    }
}
