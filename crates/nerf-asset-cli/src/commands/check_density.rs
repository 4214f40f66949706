//! `nerf-asset check-density`: the SEMANTICS.md section 8 consistency statistic of the stored
//! density grid against the network (exit 1 when inconsistent).

use std::path::PathBuf;

use anyhow::{Context, Result};
use nerf_asset_tools::check_density::{self, CheckOptions, ErrorStats};

use super::common;
use crate::compute::ComputeArgs;
use crate::exit::Status;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    // Hidden alias: the old spelling --samples, which means other things in other commands.
    /// Density-grid nodes sampled per class (as many with q > 0 as with q = 0).
    #[arg(
        long = "nodes-per-class",
        alias = "samples",
        value_name = "N",
        default_value_t = CheckOptions::default().samples
    )]
    pub samples: usize,
    /// Seed of the node sample.
    #[arg(long, default_value_t = CheckOptions::default().seed)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// glTF node index of the extension node (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
}

pub fn run(args: &Args) -> Result<Status> {
    if args.samples == 0 {
        anyhow::bail!("--nodes-per-class: must be at least 1");
    }
    let conventions = args.compute.conventions()?;
    let file = common::open(&args.file)?;
    let node = file.node(args.node)?;
    let options = CheckOptions {
        samples: args.samples,
        seed: args.seed,
    };
    let report = args
        .compute
        .engine()?
        .run(|b| check_density::check_density(b, &node.asset, &conventions, &options))
        .with_context(|| format!("{}: node {}", args.file.display(), node.node_index))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let row = |name: &str, s: &ErrorStats| {
            println!(
                "  {name:<8} {:>7} {:>9.3} {:>9.3} {:>9.3} {:>9.1}%",
                s.samples,
                s.mean,
                s.p99,
                s.max,
                100.0 * s.below_one
            );
        };
        println!(
            "{} node {}: density grid vs spatial output 0, in quantization steps",
            args.file.display(),
            node.node_index
        );
        println!(
            "  {:<8} {:>7} {:>9} {:>9} {:>9} {:>10}",
            "nodes", "samples", "mean", "p99", "max", "< 1 step"
        );
        row("q > 0", &report.positive);
        row("q = 0", &report.zero);
        println!(
            "{}",
            if report.consistent {
                "consistent: the grid was baked from this network under these conventions"
            } else {
                "inconsistent: the grid does not match the network under these conventions (try `nerf-asset calibrate`)"
            }
        );
    }
    Ok(if report.consistent {
        Status::Success
    } else {
        Status::Invalid
    })
}
