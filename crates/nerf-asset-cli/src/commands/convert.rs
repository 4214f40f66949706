//! `nerf-asset convert`: .gltf <-> .glb by OUT's extension, re-encoded by the strict writer.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;

use super::common;
use crate::exit::Status;
use crate::output;
use crate::progress::{bytes, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file to read.
    pub input: PathBuf,
    /// The file to write: .gltf or .glb.
    pub output: PathBuf,
    /// Overwrite OUT if it exists (never IN).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    output::require_gltf(&args.output)?;
    let ext = output::extension(&args.output)?;
    output::check_writable(&args.output, &[&args.input], args.force)?;
    let document = common::open(&args.input)?.document;
    output::atomically(&args.output, |tmp| Ok(document.write_path(tmp)?))?;
    let size = std::fs::metadata(&args.output)
        .map(|m| m.len())
        .unwrap_or(0);
    println!(
        "wrote {} ({ext}, {}, {} node{}) in {}",
        args.output.display(),
        bytes(size),
        document.nodes.len(),
        if document.nodes.len() == 1 { "" } else { "s" },
        duration(start.elapsed())
    );
    Ok(Status::Success)
}
