//! Synthetic assets built in memory: `random` (any shapes) and the analytic scenes
//! (`sphere`, `two-spheres`, `torus`, `highlight`) whose appearance is known in closed form,
//! and [`demo`], the shaded, glossy torus README's first command renders.
//!
//! Every synthetic asset is self-consistent: [`synthesize`] builds the network and then bakes
//! its density and distance grids with [`crate::bake`] under the same conventions.

pub mod analytic;
mod assemble;
pub mod demo;
pub mod eval;
pub mod random;
pub mod shape;

use std::str::FromStr;

use nerf_asset_core::{Backend, Conventions};
use nerf_asset_format::Asset;

pub use analytic::{AnalyticKind, CoarseLevel};
pub use shape::SynthShape;

use crate::bake::{self, BakeOptions, BakeProgress, BakeReport};
use crate::error::ToolsError;

/// What `nerf-asset synth KIND` builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SynthKind {
    Random,
    Analytic(AnalyticKind),
}

impl SynthKind {
    pub const ALL: [SynthKind; 5] = [
        SynthKind::Random,
        SynthKind::Analytic(AnalyticKind::Sphere),
        SynthKind::Analytic(AnalyticKind::TwoSpheres),
        SynthKind::Analytic(AnalyticKind::Torus),
        SynthKind::Analytic(AnalyticKind::Highlight),
    ];

    /// The CLI name: `random`, `sphere`, `two-spheres`, `torus`, `highlight`.
    pub fn name(self) -> &'static str {
        match self {
            SynthKind::Random => "random",
            SynthKind::Analytic(AnalyticKind::Sphere) => "sphere",
            SynthKind::Analytic(AnalyticKind::TwoSpheres) => "two-spheres",
            SynthKind::Analytic(AnalyticKind::Torus) => "torus",
            SynthKind::Analytic(AnalyticKind::Highlight) => "highlight",
        }
    }

    /// The preset shapes: small (fixture-sized) or the reference exporter's (`full`).
    pub fn default_shape(self, full: bool) -> SynthShape {
        match (self, full) {
            (_, true) => SynthShape::full(),
            (SynthKind::Random, false) => SynthShape::small(),
            (SynthKind::Analytic(_), false) => SynthShape::small_analytic(),
        }
    }
}

impl std::fmt::Display for SynthKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SynthKind {
    type Err = ToolsError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SynthKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                ToolsError::Synth(format!(
                    "unknown kind {s:?} (expected one of random, sphere, two-spheres, torus, highlight)"
                ))
            })
    }
}

/// Everything that determines a synthetic asset.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSpec {
    pub kind: SynthKind,
    pub shape: SynthShape,
    pub seed: u64,
    /// The conventions the asset is built and baked under.
    pub conventions: Conventions,
    /// Full shapes put seeded noise in the analytic scenes' unused levels.
    pub full: bool,
}

impl SynthSpec {
    /// The preset for `kind` (small or full shapes), seed 0, default conventions.
    pub fn new(kind: SynthKind, full: bool) -> SynthSpec {
        SynthSpec {
            kind,
            shape: kind.default_shape(full),
            seed: 0,
            conventions: Conventions::default(),
            full,
        }
    }

    pub fn with_seed(mut self, seed: u64) -> SynthSpec {
        self.seed = seed;
        self
    }

    pub fn with_conventions(mut self, conventions: Conventions) -> SynthSpec {
        self.conventions = conventions;
        self
    }
}

/// The network of a synthetic asset, grids left as placeholders (density all 0 with
/// `density_max` 1, distance all 0 with `distance_max` 0). Analytic kinds also return their
/// verified coarse level.
pub fn build_unbaked(spec: &SynthSpec) -> Result<(Asset, Option<CoarseLevel>), ToolsError> {
    match spec.kind {
        SynthKind::Random => Ok((
            random::build(&spec.shape, spec.seed, &spec.conventions)?,
            None,
        )),
        SynthKind::Analytic(kind) => {
            let noise = spec.full.then_some(spec.seed);
            let (asset, coarse) = analytic::build(kind, &spec.shape, noise, &spec.conventions)?;
            Ok((asset, Some(coarse)))
        }
    }
}

/// Builds the asset and bakes its grids with `backend` under the spec's conventions.
pub fn synthesize<B: Backend>(
    backend: &B,
    spec: &SynthSpec,
    progress: &mut dyn FnMut(BakeProgress),
) -> Result<(Asset, BakeReport), ToolsError> {
    let (asset, _) = build_unbaked(spec)?;
    bake::bake(
        backend,
        &asset,
        &spec.conventions,
        &BakeOptions::default(),
        progress,
    )
}
