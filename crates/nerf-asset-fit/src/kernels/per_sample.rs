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

use super::{frozen_vdep_logits, layer_offsets, ChunkMlps, CpuKernels, CHUNK};
use crate::net::Network;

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
    let e_len = net.shape.encoded_len();
    let n = points.len();
    let mut enc = vec![0.0f32; n * e_len];
    net.encode_many(points, &mut enc);
    // Samples without a colour gradient give the view-dependent MLP nothing to learn.
    let live: Vec<(usize, Vec3)> = if net.vdep_frozen {
        Vec::new()
    } else {
        dirs.iter()
            .zip(grads)
            .enumerate()
            .filter(|(_, (_, gr))| gr.d_rgb.iter().any(|&x| x != 0.0))
            .map(|(j, (d, _))| (j, d.normalize_or_zero()))
            .collect()
    };
    let mut mlps = ChunkMlps::forward(net, &enc, n, &live);
    let frozen = frozen_vdep_logits(net);
    let mut ds = vec![[0.0f32; 4]; n];
    let mut dv = vec![[0.0f32; 4]; live.len()];
    let mut live_at = live.iter().map(|&(j, _)| j).enumerate().peekable();
    for (j, gr) in grads.iter().enumerate() {
        ds[j][0] = gr.d_s0;
        let (v, li) = if net.vdep_frozen {
            (frozen, None)
        } else if let Some((li, _)) = live_at.next_if(|&(_, lj)| lj == j) {
            ([0, 1, 2].map(|c| mlps.v(li, c)), Some(li))
        } else {
            // No colour gradient: every term below is +-0, which changes no gradient bit.
            continue;
        };
        for c in 0..3 {
            let diff = sigmoid(mlps.s(net, j, 1 + c));
            let spec = sigmoid(v[c]);
            if diff + spec < 1.0 {
                ds[j][1 + c] = gr.d_rgb[c] * diff * (1.0 - diff);
                if let Some(li) = li {
                    dv[li][c] = gr.d_rgb[c] * spec * (1.0 - spec);
                }
            }
        }
    }
    mlps.backward(net, &ds, &dv, offsets, &mut g, d_enc);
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
        self.flush_scatter(net);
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
        self.defer_scatter(net, points);
    }
}
