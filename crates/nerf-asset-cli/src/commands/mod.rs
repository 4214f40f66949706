//! The command line: one module per command; `run` dispatches.

mod adapters;
mod common;
mod convert;
mod inspect;
mod mesh;
mod reconstruct;
mod render;
mod validate;

use clap::{Parser, Subcommand};

use crate::exit::Status;

#[derive(Parser, Debug)]
#[command(
    name = "nerf-asset",
    version,
    about = "Inspect, validate, convert and render glTF neural assets (ADOBE_nerf_asset)",
    long_about = "Inspect, validate, convert and render glTF neural assets (ADOBE_nerf_asset).\n\n\
        Exit codes: 0 success, 1 validation errors found, 2 could not run."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Overview of an asset: shapes, memory, MLP sizes, grids, camera/colour, load time.
    Inspect(inspect::Args),
    /// Every problem in a file, grouped by severity (exit 1 when there are errors).
    Validate(validate::Args),
    /// Re-encode .gltf <-> .glb (by OUT's extension).
    Convert(convert::Args),
    /// Render a frame to PNG, or a turntable to GIF / MP4 / numbered PNGs.
    Render(Box<render::Args>),
    /// Export the stored coarse mesh to .obj, .ply or .glb/.gltf.
    Mesh(mesh::Args),
    /// Extract the occupancy surface and store it in the asset (or export it).
    Reconstruct(reconstruct::Args),
    /// List the GPU adapters wgpu sees and what --backend auto picks.
    Adapters(adapters::Args),
}

pub fn run(cli: Cli) -> anyhow::Result<Status> {
    match cli.command {
        Command::Inspect(a) => inspect::run(&a),
        Command::Validate(a) => validate::run(&a),
        Command::Convert(a) => convert::run(&a),
        Command::Render(a) => render::run(&a),
        Command::Mesh(a) => mesh::run(&a),
        Command::Reconstruct(a) => reconstruct::run(&a),
        Command::Adapters(a) => adapters::run(&a),
    }
}
