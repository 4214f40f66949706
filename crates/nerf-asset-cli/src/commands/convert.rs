//! `nerf-asset convert IN -o OUT`: .gltf <-> .glb by OUT's extension, re-encoded by the strict writer.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};

use super::common;
use crate::exit::Status;
use crate::output;
use crate::progress::{bytes, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file to read.
    pub input: PathBuf,
    /// The file to write: .gltf or .glb.
    #[arg(
        short,
        long,
        value_name = "OUT",
        required_unless_present = "output_positional",
        conflicts_with = "output_positional"
    )]
    pub output: Option<PathBuf>,
    /// The old spelling `convert IN OUT`, kept so scripts still work (hidden).
    #[arg(value_name = "OUT", hide = true)]
    pub output_positional: Option<PathBuf>,
    /// Overwrite OUT if it exists (never IN).
    #[arg(long)]
    pub force: bool,
}

impl Args {
    /// `-o OUT`, or the positional OUT of the old spelling.
    fn output(&self) -> Result<&Path> {
        self.output
            .as_deref()
            .or(self.output_positional.as_deref())
            .context("-o/--output: the file to write is required")
    }
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    let out = args.output()?;
    output::require_gltf(out)?;
    let ext = output::extension(out)?;
    let overwrite = output::Overwrite::from_force(args.force);
    output::check_writable(out, &[&args.input], overwrite)?;
    let document = common::open(&args.input)?.document;
    output::write_atomic(out, &document.to_bytes_for(out)?, overwrite)?;
    let size = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    println!(
        "wrote {} ({ext}, {}, {} node{}) in {}",
        out.display(),
        bytes(size),
        document.nodes.len(),
        if document.nodes.len() == 1 { "" } else { "s" },
        duration(start.elapsed())
    );
    Ok(Status::Success)
}
