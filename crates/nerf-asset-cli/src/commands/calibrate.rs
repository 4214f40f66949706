//! `nerf-asset calibrate`: SEMANTICS.md section 13, a ranked table of the convention
//! combinations the density grid can tell apart; the winner can be written as a Conventions
//! JSON that every command takes through `--conventions`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use nerf_asset_tools::calibrate::{self, CalibrateOptions};

use super::common;
use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::output;
use crate::progress::duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    // Hidden alias: the old spelling --write-conventions.
    /// Write the winning conventions to this JSON file (for --conventions).
    #[arg(
        short = 'o',
        long = "output",
        alias = "write-conventions",
        value_name = "C.json"
    )]
    pub write_conventions: Option<PathBuf>,
    // Hidden alias: the old spelling --samples, which means other things in other commands.
    /// Density-grid nodes sampled, both classes together (half q > 0, half q = 0).
    #[arg(
        long = "sampled-nodes",
        alias = "samples",
        value_name = "N",
        default_value_t = CalibrateOptions::default().samples
    )]
    pub samples: usize,
    /// Seed of the node sample.
    #[arg(long, default_value_t = CalibrateOptions::default().seed)]
    pub seed: u64,
    /// glTF node index of the extension node (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Overwrite the conventions file (-o) if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    if args.samples < 2 {
        anyhow::bail!("--sampled-nodes: must be at least 2");
    }
    let overwrite = output::Overwrite::from_force(args.force);
    if let Some(c) = &args.write_conventions {
        output::check_writable(c, &[&args.file], overwrite)?;
    }
    // `--conventions` supplies the choices calibration cannot recover (view encoding, colour mode, bbox order).
    let base = args.compute.conventions()?;
    let file = common::open(&args.file)?;
    let node = file.node(args.node)?;
    let options = CalibrateOptions {
        samples: args.samples,
        seed: args.seed,
        cancel: Some(crate::cancel::token().clone()),
    };
    let mut engine = args.compute.engine()?;
    let cal = engine
        .run(|b| calibrate::calibrate(b, &node.asset, &base, &options))
        .with_context(|| format!("{}: node {}", args.file.display(), node.node_index))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&cal)?);
    } else {
        println!(
            "{} node {}: density grid vs spatial output 0 per convention combination (quantization steps, q > 0 sample)",
            args.file.display(),
            node.node_index
        );
        println!(
            "  {:>4} {:>5}  {:<48} {:>9} {:>9} {:>9}",
            "rank", "group", "combination", "mean", "p99", "max"
        );
        for (i, r) in cal.rows.iter().enumerate() {
            let p = &r.report.positive;
            println!(
                "  {:>4} {:>5}  {:<48} {:>9.3} {:>9.3} {:>9.3}",
                i + 1,
                r.group,
                r.label,
                p.mean,
                p.p99,
                p.max
            );
        }
        if cal.equivalent_winners.len() > 1 {
            println!(
                "{} combinations cannot be told apart on this asset (group {}); the first is reported",
                cal.equivalent_winners.len(),
                cal.rows.first().map_or(0, |r| r.group)
            );
        }
        println!(
            "{}: winner {} (runner-up mean {}) in {} on {}",
            if cal.decisive {
                "decisive"
            } else {
                "not decisive"
            },
            cal.rows.first().map_or("-", |r| r.label.as_str()),
            cal.runner_up_mean.map_or("-".into(), |m| format!("{m:.3}")),
            duration(start.elapsed()),
            engine.name()
        );
    }
    if let Some(c) = &args.write_conventions {
        let mut text = cal.winner.to_json_pretty();
        text.push('\n');
        output::write_atomic(c, text.as_bytes(), overwrite)?;
        eprintln!("wrote {} (use it with --conventions)", c.display());
    }
    Ok(Status::Success)
}
