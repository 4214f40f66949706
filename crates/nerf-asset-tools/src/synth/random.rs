//! `random`: seeded weights and tables of any shapes, with mixed empty and occupied space.
//!
//! Construction: every table value is uniform, with level 0 (the coarsest) four times the
//! amplitude of the others so that occupancy forms blobs rather than salt-and-pepper; the MLP
//! weights are Glorot-uniform, hidden biases small. The bbox is deliberately asymmetric and
//! differs from the warp cube, so that every calibrated convention (warp, grid order and
//! alignment included) changes the density at the nodes. After building, the spatial output 0
//! is measured at random points with the scalar evaluator and its last layer is rescaled so
//! that about 40% of the box is above the occupancy threshold and the density spans about 16
//! units (sharp, varied content whose grid calibration can tell conventions apart).

use half::f16;
use nerf_asset_core::{Conventions, Model, Vec3};
use nerf_asset_format::{Asset, Optional};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::assemble::{self, layer_dims, Logical};
use super::eval;
use super::shape::SynthShape;
use crate::error::ToolsError;

/// The asymmetric bbox of random assets, asset frame (x, y, z).
pub const RANDOM_BBOX_MIN: [f32; 3] = [-0.9, -1.0, -0.8];
pub const RANDOM_BBOX_MAX: [f32; 3] = [1.0, 0.85, 0.9];

/// Fraction of the box the tuned density puts above the occupancy threshold.
const OCCUPIED_FRACTION: f32 = 0.4;
/// Spread (10th to 90th percentile) of the tuned raw density.
const DENSITY_SPREAD: f32 = 16.0;
/// Points used to tune the density.
const TUNE_POINTS: usize = 2048;

fn glorot(rng: &mut ChaCha8Rng, n_in: usize, n_out: usize) -> Logical {
    let limit = (6.0 / (n_in + n_out) as f32).sqrt();
    let mut l = Logical::zeros(n_in, n_out);
    l.w.iter_mut()
        .for_each(|w| *w = rng.gen_range(-limit..=limit));
    l.b.iter_mut().for_each(|b| *b = rng.gen_range(-0.1..=0.1));
    l
}

/// Builds a random asset (placeholder grids; bake them with [`crate::bake`]).
pub fn build(
    shape: &SynthShape,
    seed: u64,
    conventions: &Conventions,
) -> Result<Asset, ToolsError> {
    shape.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let per_level = shape.table_size * shape.features;
    let mut table = Vec::with_capacity(shape.levels * per_level);
    for l in 0..shape.levels {
        let amp = if l == 0 { 1.0f32 } else { 0.25 };
        table.extend((0..per_level).map(|_| f16::from_f32(rng.gen_range(-amp..=amp))));
    }
    let mut spatial: Vec<Logical> = layer_dims(shape.encoded_len(), &shape.spatial_widths)
        .into_iter()
        .map(|(i, o)| glorot(&mut rng, i, o))
        .collect();
    let vdep: Vec<Logical> = layer_dims(shape.vdep_inputs(), &shape.vdep_widths)
        .into_iter()
        .map(|(i, o)| glorot(&mut rng, i, o))
        .collect();
    let optional = Optional {
        bbox_min_xzy: Some(assemble::stored_bbox(RANDOM_BBOX_MIN, conventions)),
        bbox_max_xzy: Some(assemble::stored_bbox(RANDOM_BBOX_MAX, conventions)),
        ..Optional::default()
    };

    // Measure s0 with output 0's bias at zero, then make s0' = lambda (s0 - p) + tau.
    let last = spatial.len() - 1;
    spatial[last].b[0] = 0.0;
    let probe = assemble::asset(
        shape,
        shape.res.clone(),
        table,
        &spatial,
        &vdep,
        conventions,
        optional.clone(),
    );
    let model = Model::new(&probe, conventions)?;
    let (lo, hi) = (Vec3::from(RANDOM_BBOX_MIN), Vec3::from(RANDOM_BBOX_MAX));
    let mut s0: Vec<f32> = (0..TUNE_POINTS)
        .map(|_| {
            let t = Vec3::new(rng.gen(), rng.gen(), rng.gen());
            eval::spatial(&model, lo + t * (hi - lo))[0]
        })
        .collect();
    s0.sort_by(f32::total_cmp);
    let pct = |q: f32| s0[((s0.len() - 1) as f32 * q) as usize];
    let spread = (pct(0.9) - pct(0.1)).max(1e-6);
    let lambda = DENSITY_SPREAD / spread;
    let pivot = pct(1.0 - OCCUPIED_FRACTION);
    let tau = probe.sigma_threshold.ln();
    let l = &mut spatial[last];
    for i in 0..l.n_in {
        l.w[i * l.n_out] *= lambda;
    }
    l.b[0] = tau - lambda * pivot;
    let table = model.table.clone();
    drop(model);
    // The model held the only other reference: take the table back without a copy.
    let table = std::sync::Arc::try_unwrap(table).unwrap_or_else(|shared| (*shared).clone());
    Ok(assemble::asset(
        shape,
        shape.res.clone(),
        table,
        &spatial,
        &vdep,
        conventions,
        optional,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_is_seeded_and_mixed() {
        let c = Conventions::default();
        let a = build(&SynthShape::small(), 7, &c).unwrap();
        let b = build(&SynthShape::small(), 7, &c).unwrap();
        let d = build(&SynthShape::small(), 8, &c).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.hash_grid.table, d.hash_grid.table);
        let m = Model::new(&a, &c).unwrap();
        let tau = a.sigma_threshold.ln();
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let (lo, hi) = (Vec3::from(RANDOM_BBOX_MIN), Vec3::from(RANDOM_BBOX_MAX));
        let above = (0..1000)
            .filter(|_| {
                let t = Vec3::new(rng.gen(), rng.gen(), rng.gen());
                eval::spatial(&m, lo + t * (hi - lo))[0] > tau
            })
            .count();
        assert!((200..600).contains(&above), "{above} of 1000 occupied");
    }
}
