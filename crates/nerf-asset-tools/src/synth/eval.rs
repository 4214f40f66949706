//! A scalar, allocation-per-call evaluation of SEMANTICS.md sections 4-6 on a core [`Model`].
//!
//! Used where the tools need a handful of network values without a backend: to tune the
//! random asset's occupancy before it has grids, and as an independent check of the
//! analytic constructions and of the backends in tests. Not for bulk work (use a backend).

use nerf_asset_core::reference::{
    corner_vertex, corner_weight, encode_direction, level_coords, sigmoid, vertex_index,
};
use nerf_asset_core::{DenseLayer, FeatureActivation, Model, Vec3, Warp};

/// SEMANTICS.md section 4 position warp, clamped to [0, 1]^3.
pub fn warp(m: &Model, p: Vec3) -> Vec3 {
    let u = match m.conventions.warp {
        Warp::Bound => (p / m.warp_bound + Vec3::ONE) / 2.0,
        Warp::Bbox => (p - m.bbox_min) / (m.bbox_max - m.bbox_min),
    };
    u.clamp(Vec3::ZERO, Vec3::ONE)
}

/// The encoded vector `e[l * F + f]` at `p`.
pub fn encode(m: &Model, p: Vec3) -> Vec<f32> {
    let u = warp(m, p);
    let mut e = vec![0.0; m.levels * m.features];
    for l in 0..m.levels {
        let (c, w) = level_coords(m.conventions.grid_mode, u, m.res[l]);
        for b in 0..8 {
            let v = corner_vertex(c, b);
            let idx =
                vertex_index(m.conventions.grid_mode, v, m.res[l], m.table_size as u32) as usize;
            let wb = corner_weight(w, b);
            let base = (l * m.table_size + idx) * m.features;
            for f in 0..m.features {
                e[l * m.features + f] += wb * m.table[base + f].to_f32();
            }
        }
    }
    e
}

/// Runs a dense MLP: ReLU on hidden layers, identity on the last.
pub fn mlp(layers: &[DenseLayer], input: &[f32]) -> Vec<f32> {
    let mut h = input.to_vec();
    for (k, layer) in layers.iter().enumerate() {
        let mut out = layer.b.clone();
        for (i, &x) in h.iter().enumerate() {
            for (o, acc) in out.iter_mut().enumerate() {
                *acc += x * layer.w[i * layer.n_out + o];
            }
        }
        if k + 1 < layers.len() {
            out.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        h = out;
    }
    h
}

/// Raw spatial output `s` at `p`.
pub fn spatial(m: &Model, p: Vec3) -> Vec<f32> {
    mlp(&m.spatial, &encode(m, p))
}

/// Raw vdep output from raw spatial features `s[4..]` and a direction (normalized here).
pub fn vdep(m: &Model, raw_features: &[f32], dir: Vec3) -> Vec<f32> {
    let mut z: Vec<f32> = raw_features
        .iter()
        .map(|&f| match m.conventions.feature_activation {
            FeatureActivation::None => f,
            FeatureActivation::Sigmoid => sigmoid(f),
        })
        .collect();
    let k = m.viewdir_pos_freq;
    let start = z.len();
    z.resize(start + 6 * k, 0.0);
    encode_direction(
        dir.normalize_or_zero(),
        k,
        m.conventions.dir_encoding,
        m.conventions.dir_pi,
        &mut z[start..],
    );
    mlp(&m.vdep, &z)
}
