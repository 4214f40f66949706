//! `check-density`: SEMANTICS.md section 8 density-grid consistency.
//!
//! Per node, the error in quantization steps `|clamp(s0(node), 0, density_max) - D(node)| /
//! (density_max / 255)`, on a seeded sample of nodes with q > 0 and one with q = 0.
//! Consistent: on q > 0 mean < 1 and p99 <= 2; on q = 0 at least 99% below 1 step.

use std::collections::HashSet;

use nerf_asset_core::{Backend, Conventions, Model};
use nerf_asset_format::{Asset, Grid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::bake::{spatial0_at, NodeLattice};
use crate::error::ToolsError;

/// Default sample size per class (q > 0 and q = 0).
pub const DEFAULT_SAMPLES: usize = 4096;
/// Default seed of the node sample.
pub const DEFAULT_SEED: u64 = 0x0dd5_eed5;

/// Error statistics of one sample, in quantization steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorStats {
    pub samples: usize,
    pub mean: f64,
    pub p99: f64,
    pub max: f64,
    /// Fraction of the sample below 1 step.
    pub below_one: f64,
}

impl ErrorStats {
    /// Statistics of `errors` (any order); all zeros for an empty sample.
    pub fn of(errors: &[f64]) -> ErrorStats {
        if errors.is_empty() {
            return ErrorStats {
                samples: 0,
                mean: 0.0,
                p99: 0.0,
                max: 0.0,
                below_one: 1.0,
            };
        }
        let mut e = errors.to_vec();
        e.sort_by(f64::total_cmp);
        let n = e.len();
        // Nearest-rank 99th percentile.
        let rank = ((0.99 * n as f64).ceil() as usize).clamp(1, n);
        ErrorStats {
            samples: n,
            mean: e.iter().sum::<f64>() / n as f64,
            p99: e[rank - 1],
            max: e[n - 1],
            below_one: e.iter().filter(|&&v| v < 1.0).count() as f64 / n as f64,
        }
    }
}

/// The section 8 report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DensityReport {
    /// Nodes with q > 0 sampled.
    pub positive: ErrorStats,
    /// Nodes with q = 0 sampled.
    pub zero: ErrorStats,
    pub consistent: bool,
}

impl DensityReport {
    pub fn from_errors(positive: &[f64], zero: &[f64]) -> DensityReport {
        let (p, z) = (ErrorStats::of(positive), ErrorStats::of(zero));
        DensityReport {
            positive: p,
            zero: z,
            consistent: p.mean < 1.0 && p.p99 <= 2.0 && z.below_one >= 0.99,
        }
    }
}

/// A seeded sample of flat density indices: up to `n` with q > 0 and up to `n` with q = 0
/// (all of a class when it has fewer), each sorted. Memory is bounded by the sample (and by
/// 4M indices when a class is rare enough to be enumerated).
pub fn sample_nodes(grid: &Grid, n: usize, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let total = grid.data.len();
    let positives = grid.data.iter().filter(|&&q| q > 0).count();
    let mut pick = |want_positive: bool, count: usize| -> Vec<usize> {
        let is = |q: u8| (q > 0) == want_positive;
        if count <= n || count <= 1 << 22 {
            let mut all: Vec<usize> = (0..total).filter(|&i| is(grid.data[i])).collect();
            if all.len() > n {
                // Partial Fisher-Yates.
                for k in 0..n {
                    let j = rng.gen_range(k..all.len());
                    all.swap(k, j);
                }
                all.truncate(n);
            }
            all.sort_unstable();
            all
        } else {
            // The class is common (> 2^22 nodes): rejection sampling.
            let mut set = HashSet::with_capacity(n);
            while set.len() < n {
                let i = rng.gen_range(0..total);
                if is(grid.data[i]) {
                    set.insert(i);
                }
            }
            let mut v: Vec<usize> = set.into_iter().collect();
            v.sort_unstable();
            v
        }
    };
    let pos = pick(true, positives);
    let zero = pick(false, total - positives);
    (pos, zero)
}

/// Error in steps of each node in `indices` given its spatial output 0.
pub fn node_errors(grid: &Grid, indices: &[usize], s0: &[f32]) -> Vec<f64> {
    let dmax = grid.max as f64;
    let step = dmax / 255.0;
    indices
        .iter()
        .zip(s0)
        .map(|(&i, &s)| {
            let d = dmax * grid.data[i] as f64 / 255.0;
            let diff = ((s as f64).clamp(0.0, dmax) - d).abs();
            if step > 0.0 {
                diff / step
            } else if diff == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

/// Options of `check-density`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CheckOptions {
    /// Sample size per class.
    pub samples: usize,
    pub seed: u64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            samples: DEFAULT_SAMPLES,
            seed: DEFAULT_SEED,
        }
    }
}

/// SEMANTICS.md section 8 consistency of `asset`'s density grid under `conventions`.
pub fn check_density<B: Backend>(
    backend: &B,
    asset: &Asset,
    conventions: &Conventions,
    options: &CheckOptions,
) -> Result<DensityReport, ToolsError> {
    let model = Model::new(asset, conventions)?;
    let prepared = backend.prepare(&model)?;
    let lattice = NodeLattice::new(&model, asset.density.shape);
    let (pos, zero) = sample_nodes(&asset.density, options.samples, options.seed);
    let s_pos = spatial0_at(backend, &prepared, &model, &lattice, &pos)?;
    let s_zero = spatial0_at(backend, &prepared, &model, &lattice, &zero)?;
    Ok(DensityReport::from_errors(
        &node_errors(&asset.density, &pos, &s_pos),
        &node_errors(&asset.density, &zero, &s_zero),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{AnalyticKind, SynthKind, SynthSpec};
    use nerf_asset_cpu::Cpu;

    #[test]
    fn baked_assets_are_consistent_and_corrupted_ones_not() {
        let cpu = Cpu::new();
        for kind in [
            SynthKind::Random,
            SynthKind::Analytic(AnalyticKind::TwoSpheres),
        ] {
            let spec = SynthSpec::new(kind, false).with_seed(11);
            let (asset, _) = crate::synth::synthesize(&cpu, &spec, &mut |_| {}).unwrap();
            let r =
                check_density(&cpu, &asset, &spec.conventions, &CheckOptions::default()).unwrap();
            assert!(r.consistent, "{kind}: {r:?}");
            assert!(r.positive.samples > 0 && r.zero.samples > 0);
            // Truncation: about half a step on q > 0 nodes.
            assert!(r.positive.mean > 0.2 && r.positive.mean < 0.8, "{r:?}");
            // Corrupt: reverse the grid (a wrong storage order in effect).
            let mut bad = asset.clone();
            bad.density.data.reverse();
            let r = check_density(&cpu, &bad, &spec.conventions, &CheckOptions::default()).unwrap();
            assert!(!r.consistent, "{kind} reversed: {r:?}");
        }
    }

    #[test]
    fn stats_and_sampling() {
        let s = ErrorStats::of(&(0..100).map(|v| v as f64 / 10.0).collect::<Vec<_>>());
        assert_eq!((s.samples, s.max, s.p99), (100, 9.9, 9.8));
        assert!((s.below_one - 0.1).abs() < 1e-12);
        let grid = Grid {
            shape: [4, 4, 4],
            data: (0..64).map(|i| (i % 3) as u8).collect(),
            max: 1.0,
        };
        let (p, z) = sample_nodes(&grid, 10, 1);
        assert_eq!((p.len(), z.len()), (10, 10));
        assert!(p.iter().all(|&i| grid.data[i] > 0) && z.iter().all(|&i| grid.data[i] == 0));
        assert_eq!(sample_nodes(&grid, 10, 1), (p, z));
        let (p, z) = sample_nodes(&grid, 1000, 1);
        assert_eq!((p.len(), z.len()), (42, 22));
    }
}
