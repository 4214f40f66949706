//! The command line: one module per command; `run` dispatches.

mod adapters;
mod bake;
mod bench;
mod calibrate;
mod check_density;
mod common;
mod compare;
mod convert;
mod eval;
mod fit;
mod fit_images;
mod inspect;
mod mesh;
mod query;
mod reconstruct;
mod render;
mod render_poses;
mod serve;
mod shot;
mod synth;
mod validate;
mod view;

use clap::{Parser, Subcommand};

use crate::exit::Status;

/// The top-level help's closing paragraph (`-h` and `--help`).
pub const EXIT_CODES: &str = "\
Exit codes:
  0    success
  1    validation errors found (validate, check-density, compare)
  2    could not run (bad arguments, unreadable input, missing adapter, ...)
  130  interrupted by Ctrl-C (nothing written, temporary files removed)

Every command that writes a file names it with -o/--output (compare: a report folder); an
existing file is replaced only with --force.";

#[derive(Parser, Debug)]
#[command(
    name = "nerf-asset",
    version,
    about = "Inspect, validate, convert and render glTF neural assets (ADOBE_nerf_asset)",
    after_help = EXIT_CODES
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
    /// Re-encode .gltf <-> .glb (by the output's extension).
    Convert(convert::Args),
    /// Render a frame to PNG, or a turntable to GIF / MP4 / numbered PNGs.
    Render(Box<render::Args>),
    /// PSNR and SSIM of an asset against its source mesh (or a dataset's images).
    Eval(Box<eval::Args>),
    /// Evaluate the network at points (and directions) to .csv/.json/.npz/.npy.
    Query(query::Args),
    /// Write a synthetic asset: random, sphere, two-spheres, torus or highlight (see synth --help).
    Synth(synth::Args),
    /// Recompute the density and distance grids from the network.
    Bake(bake::Args),
    /// Create an asset: distil a textured mesh (fit mesh MESH -o ASSET.gltf).
    Fit(fit::Args),
    /// Check the stored density grid against the network (exit 1 when inconsistent).
    CheckDensity(check_density::Args),
    /// Rank the convention combinations by density-grid consistency.
    Calibrate(calibrate::Args),
    /// Export the stored coarse mesh to .obj, .ply or .glb/.gltf.
    Mesh(mesh::Args),
    /// Extract the occupancy surface and store it in the asset (or export it).
    Reconstruct(reconstruct::Args),
    /// List the GPU adapters wgpu sees and what --backend auto picks.
    Adapters(adapters::Args),
    /// Per-stage throughput and frame time of one asset on one backend.
    Bench(Box<bench::Args>),
    /// Every stage of every asset on two backends against SEMANTICS.md section 14 (exit 1 on any failure).
    Compare(compare::Args),
    /// Serve an asset (or a directory of them) with the WebGPU viewer page over HTTP.
    Serve(serve::Args),
    /// An interactive window: orbit, zoom and pan within the asset's ranges, refining when
    /// the camera rests; scriptable (--script) and measurable (--stats).
    View(Box<view::Args>),
}

pub fn run(cli: Cli) -> anyhow::Result<Status> {
    match cli.command {
        Command::Inspect(a) => inspect::run(&a),
        Command::Validate(a) => validate::run(&a),
        Command::Convert(a) => convert::run(&a),
        Command::Render(a) => render::run(&a),
        Command::Eval(a) => eval::run(&a),
        Command::Query(a) => query::run(&a),
        Command::Synth(a) => synth::run(&a),
        Command::Bake(a) => bake::run(&a),
        Command::Fit(a) => fit::run(&a),
        Command::CheckDensity(a) => check_density::run(&a),
        Command::Calibrate(a) => calibrate::run(&a),
        Command::Mesh(a) => mesh::run(&a),
        Command::Reconstruct(a) => reconstruct::run(&a),
        Command::Adapters(a) => adapters::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::Compare(a) => compare::run(&a),
        Command::Serve(a) => serve::run(&a),
        Command::View(a) => view::run(&a),
    }
}
