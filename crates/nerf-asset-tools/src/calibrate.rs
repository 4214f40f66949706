//! `calibrate`: SEMANTICS.md section 13 convention recovery from the density grid.
//!
//! Every combination of `grid_mode` x `weight_layout` x `warp` x `grid_order` x `grid_align`
//! is scored with the section 8 statistic on one seeded node sample (half q > 0, half q = 0),
//! drawn once as flat storage indices and mapped to (i, j, k) under each combination's own
//! grid order and to positions under its own alignment. Ranked by (mean, p99) on the q > 0
//! sample. Combinations whose spatial output 0 agrees on every sampled node (to 1e-5
//! relative) cannot be told apart on this asset and are reported as one group.

use nerf_asset_core::{
    Backend, BackendError, CancelToken, Conventions, GridAlign, GridMode, GridOrder, Model, Warp,
};
use nerf_asset_format::{Asset, WeightLayout};
use serde::Serialize;

use crate::bake::{spatial0_at, NodeLattice};
use crate::check_density::{node_errors, sample_nodes, DensityReport, DEFAULT_SEED};
use crate::error::ToolsError;

/// Default sample size, both classes together.
pub const DEFAULT_SAMPLES: usize = 4096;

/// The five calibrated fields of one combination.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub struct Combination {
    pub grid_mode: GridMode,
    pub weight_layout: WeightLayout,
    pub warp: Warp,
    pub grid_order: GridOrder,
    pub grid_align: GridAlign,
}

impl Combination {
    /// All 32 combinations, the SEMANTICS defaults first.
    pub fn all() -> Vec<Combination> {
        let mut v = Vec::with_capacity(32);
        for grid_mode in [GridMode::UniformHash, GridMode::Tcnn] {
            for weight_layout in WeightLayout::ALL {
                for warp in [Warp::Bound, Warp::Bbox] {
                    for grid_order in [GridOrder::C, GridOrder::F] {
                        for grid_align in [GridAlign::Node, GridAlign::Cell] {
                            v.push(Combination {
                                grid_mode,
                                weight_layout,
                                warp,
                                grid_order,
                                grid_align,
                            });
                        }
                    }
                }
            }
        }
        v
    }

    /// The combination's fields of `c`.
    pub fn of(c: &Conventions) -> Combination {
        Combination {
            grid_mode: c.grid_mode,
            weight_layout: c.weight_layout,
            warp: c.warp,
            grid_order: c.grid_order,
            grid_align: c.grid_align,
        }
    }

    /// `base` with this combination's fields replaced.
    pub fn apply(&self, base: &Conventions) -> Conventions {
        Conventions {
            grid_mode: self.grid_mode,
            weight_layout: self.weight_layout,
            warp: self.warp,
            grid_order: self.grid_order,
            grid_align: self.grid_align,
            ..*base
        }
    }

    /// Short label, e.g. `uniform_hash/readme/bound/c/node`.
    pub fn label(&self) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            name(&self.grid_mode),
            name(&self.weight_layout),
            name(&self.warp),
            name(&self.grid_order),
            name(&self.grid_align)
        )
    }
}

/// The serde (SEMANTICS.md) name of a unit enum value.
fn name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// One ranked row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationRow {
    pub combination: Combination,
    pub label: String,
    pub report: DensityReport,
    /// Index of the equivalence group (rows with the same group cannot be told apart).
    pub group: usize,
}

/// The whole calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Ranked best first.
    pub rows: Vec<CalibrationRow>,
    /// The winner under the base conventions (first row).
    pub winner: Conventions,
    /// Every combination equivalent to the winner on this asset.
    pub equivalent_winners: Vec<Combination>,
    /// Mean (q > 0) of the best row outside the winner's group, if any.
    pub runner_up_mean: Option<f64>,
    /// Winner mean < 1 and runner-up mean > 3 (SEMANTICS.md section 13's "clearly worse").
    pub decisive: bool,
}

/// Calibration options.
#[derive(Debug, Clone)]
pub struct CalibrateOptions {
    /// Sample size, both classes together (half each).
    pub samples: usize,
    pub seed: u64,
    /// Polled before each combination: once cancelled, calibration stops with
    /// `BackendError::Cancelled`.
    pub cancel: Option<CancelToken>,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        CalibrateOptions {
            samples: DEFAULT_SAMPLES,
            seed: DEFAULT_SEED,
            cancel: None,
        }
    }
}

/// Ranks every combination on `asset`; `base` supplies the uncalibrated conventions.
pub fn calibrate<B: Backend>(
    backend: &B,
    asset: &Asset,
    base: &Conventions,
    options: &CalibrateOptions,
) -> Result<Calibration, ToolsError> {
    let grid = &asset.density;
    let (pos, zero) = sample_nodes(grid, options.samples.div_ceil(2), options.seed);
    let indices: Vec<usize> = pos.iter().chain(&zero).copied().collect();
    let combos = Combination::all();
    // Models differ only in (grid_mode, weight_layout, warp): prepare each once.
    let mut scored: Vec<(Combination, Vec<f32>, DensityReport)> = Vec::with_capacity(combos.len());
    let cancelled = || {
        options
            .cancel
            .as_ref()
            .is_some_and(CancelToken::is_cancelled)
    };
    for chunk in combos.chunks(4) {
        if cancelled() {
            return Err(ToolsError::Backend(BackendError::Cancelled));
        }
        let conv = chunk[0].apply(base);
        let model0 = Model::new(asset, &conv)?;
        let prepared = backend.prepare(&model0)?;
        for combo in chunk {
            // Each combination queries every sampled node: on a large grid that is seconds.
            if cancelled() {
                return Err(ToolsError::Backend(BackendError::Cancelled));
            }
            let conv = combo.apply(base);
            // Same network; only the node lattice (order, alignment) changes.
            let lattice = NodeLattice::with(
                conv.grid_align,
                conv.grid_order,
                model0.bbox_min,
                model0.bbox_max,
                grid.shape,
            );
            let s0 = spatial0_at(backend, &prepared, &model0, &lattice, &indices)?;
            let (sp, sz) = s0.split_at(pos.len());
            let report = DensityReport::from_errors(
                &node_errors(grid, &pos, sp),
                &node_errors(grid, &zero, sz),
            );
            scored.push((*combo, s0, report));
        }
    }
    scored.sort_by(|a, b| {
        (a.2.positive.mean, a.2.positive.p99)
            .partial_cmp(&(b.2.positive.mean, b.2.positive.p99))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    // Equivalence groups by agreement of s0 on every sampled node.
    let same = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-5 * (1.0 + x.abs().max(y.abs())))
    };
    let mut group_of: Vec<usize> = Vec::with_capacity(scored.len());
    let mut reps: Vec<usize> = Vec::new();
    for i in 0..scored.len() {
        let g = reps.iter().position(|&r| same(&scored[r].1, &scored[i].1));
        group_of.push(match g {
            Some(g) => g,
            None => {
                reps.push(i);
                reps.len() - 1
            }
        });
    }
    let rows: Vec<CalibrationRow> = scored
        .iter()
        .zip(&group_of)
        .map(|((c, _, r), &g)| CalibrationRow {
            combination: *c,
            label: c.label(),
            report: *r,
            group: g,
        })
        .collect();
    let winner_group = rows[0].group;
    let equivalent_winners = rows
        .iter()
        .filter(|r| r.group == winner_group)
        .map(|r| r.combination)
        .collect();
    let runner_up_mean = rows
        .iter()
        .find(|r| r.group != winner_group)
        .map(|r| r.report.positive.mean);
    let decisive = rows[0].report.positive.mean < 1.0 && runner_up_mean.is_none_or(|m| m > 3.0);
    Ok(Calibration {
        winner: rows[0].combination.apply(base),
        rows,
        equivalent_winners,
        runner_up_mean,
        decisive,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{SynthKind, SynthSpec};
    use nerf_asset_cpu::Cpu;

    #[test]
    fn calibration_recovers_the_baking_conventions() {
        let cpu = Cpu::new();
        let d = Conventions::default();
        let combos = [
            d,
            Conventions {
                grid_mode: GridMode::Tcnn,
                weight_layout: WeightLayout::ImporterTransposed,
                ..d
            },
            Conventions {
                warp: Warp::Bbox,
                grid_order: GridOrder::F,
                ..d
            },
            Conventions {
                grid_mode: GridMode::Tcnn,
                grid_align: GridAlign::Cell,
                grid_order: GridOrder::F,
                ..d
            },
            Conventions {
                weight_layout: WeightLayout::ImporterTransposed,
                warp: Warp::Bbox,
                grid_align: GridAlign::Cell,
                ..d
            },
        ];
        for (n, c) in combos.into_iter().enumerate() {
            let spec = SynthSpec::new(SynthKind::Random, false)
                .with_seed(20 + n as u64)
                .with_conventions(c);
            let (asset, _) = crate::synth::synthesize(&cpu, &spec, &mut |_| {}).unwrap();
            let cal = calibrate(&cpu, &asset, &d, &CalibrateOptions::default()).unwrap();
            let table: Vec<String> = cal
                .rows
                .iter()
                .take(4)
                .map(|r| {
                    format!(
                        "{} {:.2} {:.2}",
                        r.label, r.report.positive.mean, r.report.positive.p99
                    )
                })
                .collect();
            assert_eq!(cal.winner, c, "baked under {c:?}: {table:#?}");
            assert_eq!(
                cal.equivalent_winners,
                vec![Combination::of(&c)],
                "{table:#?}"
            );
            assert!(cal.rows[0].report.positive.mean < 1.0, "{table:#?}");
            assert!(cal.runner_up_mean.unwrap() > 3.0, "{table:#?}");
            assert!(cal.decisive);
            assert_eq!(cal.rows.len(), 32);
            assert_eq!(
                Conventions::from_json(&cal.winner.to_json_pretty()).unwrap(),
                c
            );
        }
    }

    #[test]
    fn a_cancelled_token_stops_calibration() {
        let cpu = Cpu::new();
        let spec = SynthSpec::new(SynthKind::Random, false).with_seed(5);
        let (asset, _) = crate::synth::synthesize(&cpu, &spec, &mut |_| {}).unwrap();
        let token = CancelToken::new();
        token.cancel();
        let options = CalibrateOptions {
            cancel: Some(token),
            ..Default::default()
        };
        let r = calibrate(&cpu, &asset, &Conventions::default(), &options);
        assert!(matches!(r, Err(ref e) if e.is_cancelled()), "{r:?}");
    }

    #[test]
    fn symmetric_assets_report_equivalent_winners() {
        // The analytic sphere sits in bbox = [-warp_bound, warp_bound]^3 and is symmetric
        // under x <-> z: warp and grid order cannot be told apart.
        let cpu = Cpu::new();
        let spec = SynthSpec::new(
            SynthKind::Analytic(crate::synth::AnalyticKind::Sphere),
            false,
        );
        let (asset, _) = crate::synth::synthesize(&cpu, &spec, &mut |_| {}).unwrap();
        let cal = calibrate(
            &cpu,
            &asset,
            &Conventions::default(),
            &CalibrateOptions::default(),
        )
        .unwrap();
        assert!(cal.rows[0].report.positive.mean < 1.0);
        let w = &cal.equivalent_winners;
        assert!(
            w.contains(&Combination::of(&Conventions::default())),
            "{w:?}"
        );
        assert!(w.len() >= 4, "warp x order should be equivalent: {w:?}");
    }
}
