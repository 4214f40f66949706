//! `nerf-asset synth`: synthetic assets (seeded random, or analytic scenes known in closed
//! form), their grids baked from the network so every file is self-consistent.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use nerf_asset::format::Document;
use nerf_asset_tools::synth::{self, SynthKind, SynthSpec};

use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::output;
use crate::progress::{self, bytes, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// random, sphere, two-spheres, torus or highlight.
    pub kind: String,
    /// The .gltf or .glb file to write.
    #[arg(short, long)]
    pub output: PathBuf,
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
    let kind: SynthKind = match args.kind.parse() {
        Ok(k) => k,
        Err(e) => bail!("KIND: {e}"),
    };
    output::require_gltf(&args.output)?;
    output::check_writable(&args.output, &[], args.force)?;
    let spec = SynthSpec::new(kind, args.full)
        .with_seed(args.seed)
        .with_conventions(args.compute.conventions()?);
    let bar = progress::bar(0, "bake");
    let mut on_progress = progress::bake_reporter(&bar);
    let mut engine = args.compute.engine()?;
    let (asset, report) = engine.run(|b| synth::synthesize(b, &spec, &mut on_progress))?;
    bar.finish_and_clear();
    let doc = Document::from_asset(asset);
    output::atomically(&args.output, |tmp| Ok(doc.write_path(tmp)?))?;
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
