//! `nerf-asset query`: evaluate the network at given points (and directions): raw spatial
//! output, sigma, diffuse, features, raw vdep output and colour, to .csv/.json/.npz/.npy.
//! The output layout is [`LAYOUT`] (`query --help`); the README repeats it.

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

/// `query --help`'s closing section: what each output format holds.
pub const LAYOUT: &str = "\
Output layout (by OUT's extension; N points; S spatial outputs = 4 + F features, V vdep
outputs: `nerf-asset inspect FILE` shows the MLP sizes; [..] only with --dirs):
  groups      point (x y z), [dir (dx dy dz, normalized)],
              spatial (s0 .. s{S-1}, the raw spatial MLP output),
              sigma (density, exp(min(s0, 15))),
              diffuse (diffuse_r diffuse_g diffuse_b, sigmoid of s1..s3),
              features (f0 .. f{F-1}, s4.. after feature_activation),
              [vdep (v0 .. v{V-1}, the raw vdep MLP output)],
              [color (color_r color_g color_b, the per-sample colour, SEMANTICS.md section 7)]
  .csv        a header row naming every column, then one row per point:
              x,y,z,[dx,dy,dz,]s0,..,sigma,diffuse_r,diffuse_g,diffuse_b,f0,..,[v0,..,
              color_r,color_g,color_b]
  .json       an array with one object per point, one field per group: {\"point\": [x, y, z],
              \"dir\": [..], \"spatial\": [..], \"sigma\": s, \"diffuse\": [r, g, b],
              \"features\": [..], \"vdep\": [..], \"color\": [r, g, b]}
  .npz        one float32 array per group, named like it: point (N, 3), dir (N, 3),
              spatial (N, S), sigma (N,), diffuse (N, 3), features (N, F), vdep (N, V),
              color (N, 3); in numpy a dict: np.load(\"q.npz\")[\"sigma\"]
  .npy        one float32 array (N, C) holding the .csv columns in the .csv order, without
              names: C = 3 + S + 1 + 3 + F, plus 3 + V + 3 with --dirs

Points and directions are read from .csv (x,y,z per line; a header line, blank lines and #
comments are skipped), .json ([[x, y, z], ..] or {\"points\": [..]}) or .npy ((N, 3) f4 or f8).";

#[derive(clap::Args, Debug)]
#[command(after_long_help = LAYOUT)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Points (x, y, z per row, asset frame): .csv, .json or .npy.
    #[arg(long)]
    pub points: PathBuf,
    /// Directions, one per point: .csv, .json or .npy (adds the dir, vdep and color outputs).
    #[arg(long)]
    pub dirs: Option<PathBuf>,
    /// Output: .csv, .json, .npz (one named array per output) or .npy (columns as in the
    /// .csv); the layout is at the end of --help.
    #[arg(
        short = 'o',
        long = "output",
        visible_alias = "out",
        value_name = "OUT"
    )]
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
    let overwrite = output::Overwrite::from_force(args.force);
    output::check_writable(&args.out, &inputs, overwrite)?;
    let conventions = args.compute.conventions()?;
    let file = common::open(&args.file)?;
    let node = file.node(args.node)?;
    let model = Model::new(&node.asset, &conventions)
        .with_context(|| format!("{}: node {}", args.file.display(), node.node_index))?;
    let mut engine = args.compute.engine()?;
    let bar = progress::spinner("query");
    // Under `auto` a device fault reruns the query on the cpu into the same temporary file.
    let summary = output::atomically(&args.out, overwrite, |tmp| {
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
