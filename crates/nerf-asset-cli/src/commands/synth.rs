//! `nerf-asset synth`: synthetic assets (seeded random, or analytic scenes known in closed
//! form), their grids baked from the network so every file is self-consistent.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use nerf_asset::format::Document;
use nerf_asset_tools::synth::{self, AnalyticKind, SynthKind, SynthSpec};

use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::output;
use crate::progress::{self, bytes, duration};

/// What `synth` builds (the names are [`SynthKind::name`]).
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Seeded random hash grid and MLP weights: any shapes, no closed form (fuzzing, benchmarks).
    Random,
    /// A ball of radius 0.5 at the origin, one diffuse colour, no view-dependent term.
    Sphere,
    /// A red ball on +X and a blue one raised on -X/+Y: swapped axes or a flipped Z show.
    TwoSpheres,
    /// A torus around the Z axis (radii 0.45 and 0.18), one diffuse colour.
    Torus,
    /// The sphere with a view-dependent highlight, seen from +X only.
    Highlight,
}

impl From<Kind> for SynthKind {
    fn from(k: Kind) -> SynthKind {
        match k {
            Kind::Random => SynthKind::Random,
            Kind::Sphere => SynthKind::Analytic(AnalyticKind::Sphere),
            Kind::TwoSpheres => SynthKind::Analytic(AnalyticKind::TwoSpheres),
            Kind::Torus => SynthKind::Analytic(AnalyticKind::Torus),
            Kind::Highlight => SynthKind::Analytic(AnalyticKind::Highlight),
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to build (the analytic kinds are known in closed form; see the list below).
    #[arg(value_enum)]
    pub kind: Kind,
    /// The .gltf or .glb file to write.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Seed of the random weights (random) or of the unused levels' noise (--full).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The reference exporter's full shapes (8 x 524288 x 4 table, 512^3 density) instead of small ones.
    #[arg(long)]
    pub full: bool,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Overwrite OUT if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    let kind = SynthKind::from(args.kind);
    output::require_gltf(&args.output)?;
    let overwrite = output::Overwrite::from_force(args.force);
    output::check_writable(&args.output, &[], overwrite)?;
    let spec = SynthSpec::new(kind, args.full)
        .with_seed(args.seed)
        .with_conventions(args.compute.conventions()?);
    let bar = progress::bar(0, "bake");
    let mut on_progress = progress::bake_reporter(&bar);
    let mut engine = args.compute.engine()?;
    let (asset, report) = engine.run(|b| synth::synthesize(b, &spec, &mut on_progress))?;
    bar.finish_and_clear();
    let doc = Document::from_asset(asset);
    output::write_atomic(&args.output, &doc.to_bytes_for(&args.output)?, overwrite)?;
    let size = std::fs::metadata(&args.output)
        .map(|m| m.len())
        .unwrap_or(0);
    println!(
        "wrote {} ({kind}, seed {}, {}, density {:?} with {} occupied nodes, distance {:?}) in {} on {}",
        args.output.display(),
        args.seed,
        bytes(size),
        report.density_shape,
        report.occupied_nodes,
        report.distance_shape,
        duration(start.elapsed()),
        engine.name()
    );
    Ok(Status::Success)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn every_kind_has_the_library_name() {
        let names: Vec<&str> = Kind::value_variants()
            .iter()
            .map(|k| {
                let v = k.to_possible_value().unwrap();
                assert_eq!(v.get_name(), SynthKind::from(*k).name());
                assert!(v.get_help().is_some(), "{k:?} has no description");
                SynthKind::from(*k).name()
            })
            .collect();
        let all: Vec<&str> = SynthKind::ALL.iter().map(|k| k.name()).collect();
        assert_eq!(names, all);
    }
}
