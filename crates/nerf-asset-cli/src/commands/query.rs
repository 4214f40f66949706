//! `nerf-asset query`: evaluate the network at given points (and directions): raw spatial
//! output, sigma, diffuse, features, raw vdep output and colour, to .csv/.json/.npy.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use nerf_asset::{Backend, Model};
use nerf_asset_tools::query_io;

use super::common;
use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::output;
use crate::progress::{self, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Points (x, y, z per row, asset frame): .csv, .json or .npy.
    #[arg(long)]
    pub points: PathBuf,
    /// Directions, one per point: .csv, .json or .npy (adds vdep output and colour).
    #[arg(long)]
    pub dirs: Option<PathBuf>,
    /// Output: .csv, .json or .npy.
    #[arg(long)]
    pub out: PathBuf,
    /// glTF node index of the extension node (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Overwrite OUT if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    let mut inputs = vec![args.file.as_path(), args.points.as_path()];
    if let Some(d) = &args.dirs {
        inputs.push(d);
    }
    output::check_writable(&args.out, &inputs, args.force)?;
    let conventions = args.compute.conventions()?;
    let file = common::open(&args.file)?;
    let node = file.node(args.node)?;
    let model = Model::new(&node.asset, &conventions)
        .with_context(|| format!("{}: node {}", args.file.display(), node.node_index))?;
    let mut engine = args.compute.engine()?;
    let bar = progress::spinner("query");
    // Under `auto` a device fault reruns the query on the cpu into the same temporary file.
    let summary = output::atomically(&args.out, |tmp| {
        Ok(engine.run(|b| {
            let prepared = b.prepare(&model)?;
            query_io::run_query(
                b,
                &model,
                &prepared,
                &args.points,
                args.dirs.as_deref(),
                tmp,
                &mut |done| bar.set_position(done),
            )
        })?)
    })?;
    bar.finish_and_clear();
    let took = start.elapsed();
    println!(
        "wrote {} ({} points{}) in {} ({}points/s) on {}",
        args.out.display(),
        summary.points,
        if summary.with_dirs {
            " with directions"
        } else {
            ""
        },
        duration(took),
        progress::rate(summary.points as f64, took),
        engine.name()
    );
    Ok(Status::Success)
}
