//! `nerf-asset bake`: recompute the density and distance grids from the network
//! (SEMANTICS.md section 8), keeping every other field.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use nerf_asset_tools::bake::{self, BakeOptions};

use super::common;
use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::output;
use crate::progress::{self, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file to read.
    pub input: PathBuf,
    /// The .gltf or .glb file to write.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Density grid shape: N (a cube) or NX,NY,NZ (default: the asset's).
    #[arg(long, value_parser = parse_shape)]
    pub density_shape: Option<[usize; 3]>,
    /// Distance grid shape: N (a cube) or NX,NY,NZ (default: the asset's).
    #[arg(long, value_parser = parse_shape)]
    pub distance_shape: Option<[usize; 3]>,
    /// glTF node index of the extension node (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Overwrite OUT if it exists (never IN).
    #[arg(long)]
    pub force: bool,
}

/// `N` or `NX,NY,NZ`, each in 1..=4096.
pub fn parse_shape(s: &str) -> std::result::Result<[usize; 3], String> {
    let parts: Vec<&str> = s.split([',', 'x']).map(str::trim).collect();
    let nums: Vec<usize> = parts
        .iter()
        .map(|p| {
            p.parse::<usize>()
                .map_err(|_| format!("{p:?} is not a whole number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    let shape = match nums.as_slice() {
        [n] => [*n; 3],
        [a, b, c] => [*a, *b, *c],
        _ => return Err(format!("expected N or NX,NY,NZ, got {s:?}")),
    };
    if shape.iter().any(|&n| n == 0 || n > 4096) {
        return Err(format!("each dimension must be in 1..=4096, got {shape:?}"));
    }
    Ok(shape)
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    output::require_gltf(&args.output)?;
    let overwrite = output::Overwrite::from_force(args.force);
    output::check_writable(&args.output, &[&args.input], overwrite)?;
    let conventions = args.compute.conventions()?;
    let file = common::open(&args.input)?;
    let index = file.node_position(args.node)?;
    let mut doc = file.document;
    let options = BakeOptions {
        density_shape: args.density_shape,
        distance_shape: args.distance_shape,
        cancel: Some(crate::cancel::token().clone()),
    };
    let bar = progress::bar(0, "bake");
    let mut on_progress = progress::bake_reporter(&bar);
    let node_index = doc.nodes[index].node_index;
    let mut engine = args.compute.engine()?;
    let (asset, report) = engine
        .run(|b| {
            bake::bake(
                b,
                &doc.nodes[index].asset,
                &conventions,
                &options,
                &mut on_progress,
            )
        })
        .with_context(|| format!("{}: node {node_index}", args.input.display()))?;
    bar.finish_and_clear();
    doc.nodes[index].asset = asset;
    output::write_atomic(&args.output, &doc.to_bytes_for(&args.output)?, overwrite)?;
    let nodes: usize = report.density_shape.iter().product();
    println!(
        "wrote {}: density {:?} (density_max {}, q_tau {}, {} occupied nodes) in {} ({}nodes/s), distance {:?} (distance_max {}) in {}; {} total on {}",
        args.output.display(),
        report.density_shape,
        report.density_max,
        report.q_tau,
        report.occupied_nodes,
        duration(std::time::Duration::from_secs_f64(report.density_seconds)),
        progress::rate(nodes as f64, std::time::Duration::from_secs_f64(report.density_seconds)),
        report.distance_shape,
        report.distance_max,
        duration(std::time::Duration::from_secs_f64(report.distance_seconds)),
        duration(start.elapsed()),
        engine.name()
    );
    Ok(Status::Success)
}

#[cfg(test)]
mod tests {
    #[test]
    fn shapes_parse() {
        assert_eq!(super::parse_shape("64").unwrap(), [64; 3]);
        assert_eq!(super::parse_shape("8,16,32").unwrap(), [8, 16, 32]);
        assert!(super::parse_shape("0").is_err());
        assert!(super::parse_shape("1,2").is_err());
        assert!(super::parse_shape("x").is_err());
    }
}
