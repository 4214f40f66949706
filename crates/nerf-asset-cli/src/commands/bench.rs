//! `nerf-asset bench`: per-stage throughput of one asset on one backend and the frame time
//! of a render from the asset's camera, measured by `nerf_asset_tools::bench` through the
//! engine (with its fallback); this module parses the flags and prints the table or JSON.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use nerf_asset::{resolve_orbit, Camera, CameraRequest, Model, RenderOptions};
use nerf_asset_tools::bench::{bench, BenchOptions, StageFigure, STAGES};
use serde::Serialize;

use super::common;
use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::progress::{self, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    // Hidden alias: the old spelling --samples, which means other things in other commands.
    /// Points per stage call, uniform in the asset's box (the density probe uses the nearest
    /// cube, k^3).
    #[arg(long = "points", alias = "samples", value_name = "N", default_value_t = 1 << 16)]
    pub samples: usize,
    /// Render width.
    #[arg(long, default_value_t = 800)]
    pub width: u32,
    /// Render height.
    #[arg(long, default_value_t = 800)]
    pub height: u32,
    /// Samples per pixel of the render (a perfect square).
    #[arg(long, default_value_t = 1)]
    pub spp: u32,
    /// Timed repetitions per stage (after one untimed warm-up); the median is reported.
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Render without distance and occupancy skipping.
    #[arg(long)]
    pub no_skip: bool,
    /// glTF node index of the extension node (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Print JSON on stdout (the summary line goes to stderr).
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct Report {
    file: String,
    backend: String,
    /// Whether the GPU time of renders comes from timestamp queries.
    timestamps: bool,
    levels: usize,
    table_size: usize,
    features: usize,
    reps: usize,
    render: RenderSetup,
    /// Model preparation (upload for wgpu), once.
    prepare_ms: f64,
    stages: Vec<StageFigure>,
}

#[derive(Debug, Serialize)]
struct RenderSetup {
    width: u32,
    height: u32,
    spp: u32,
    skips: bool,
    /// Median over the timed renders of the samples at which the MLPs were evaluated.
    samples_evaluated: u64,
}

fn check_args(args: &Args) -> Result<()> {
    if args.samples == 0 {
        bail!("--points: must be at least 1");
    }
    if args.samples > 1 << 26 {
        bail!("--points: {} is more than 2^26", args.samples);
    }
    if args.reps == 0 || args.reps > 1000 {
        bail!("--reps: {} must be in 1..=1000", args.reps);
    }
    // The render stage's size and spp are checked as every frame is: the engine's check.
    nerf_asset::FrameRequest {
        camera: nerf_asset::CameraRequest {
            width: args.width,
            height: args.height,
            ..Default::default()
        },
        spp: Some(args.spp),
        ..Default::default()
    }
    .check()
    .map_err(super::shot::flag_error)
}

fn rate(per_s: f64) -> String {
    progress::rate(per_s, Duration::from_secs(1))
}

fn table(r: &Report) -> String {
    let mut s = format!(
        "{}\nbackend: {}{}\nmodel: {} levels x {} entries x {} features; prepare {:.1} ms\nrender: {} x {}, {} spp, skips {}, {} MLP samples; median of {} runs after 1 warm-up\n\n",
        r.file,
        r.backend,
        if r.timestamps { " (GPU timestamps)" } else { "" },
        r.levels,
        r.table_size,
        r.features,
        r.prepare_ms,
        r.render.width,
        r.render.height,
        r.render.spp,
        if r.render.skips { "on" } else { "off" },
        r.render.samples_evaluated,
        r.reps
    );
    s += &format!(
        "{:<14} {:>10} {:>7} {:>11} {:>14} {:>11} {:>9}\n",
        "stage", "items", "unit", "wall ms", "throughput", "gpu ms", "cpu ms"
    );
    for f in &r.stages {
        s += &format!(
            "{:<14} {:>10} {:>7} {:>11.2} {:>14} {:>11} {:>9}\n",
            f.stage,
            f.items,
            f.unit,
            f.wall_ms,
            format!("{}{}/s", rate(f.per_s), f.unit),
            f.gpu_ms
                .map(|g| format!("{g:.2}"))
                .unwrap_or_else(|| "-".into()),
            f.cpu_ms
                .map(|c| format!("{c:.0}"))
                .unwrap_or_else(|| "-".into())
        );
    }
    s
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    check_args(args)?;
    let conventions = args.compute.conventions()?;
    let file = common::open(&args.file)?;
    let node = file.node(args.node)?;
    let asset = &node.asset;
    let model = Model::new(asset, &conventions)
        .with_context(|| format!("{}: node {}", args.file.display(), node.node_index))?;
    let mut engine = args.compute.engine()?;

    let mut options = RenderOptions::from_asset(asset);
    options.spp = args.spp;
    options.distance_skip = !args.no_skip;
    options.occupancy_skip = !args.no_skip;
    let (params, warnings) = resolve_orbit(
        asset,
        &CameraRequest {
            width: args.width,
            height: args.height,
            ..Default::default()
        },
    );
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let camera = Camera::orbit(&params, args.width, args.height);
    // Each stage: one warm-up (not counted) and `reps` timed runs.
    let bar = progress::bar((STAGES * args.reps) as u64, "bench");
    let options = BenchOptions {
        points: args.samples,
        reps: args.reps,
        camera,
        options,
    };
    let figures = bench(&mut engine, &model, &options, &|done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    let report = Report {
        file: args.file.display().to_string(),
        backend: figures.backend,
        timestamps: figures.timestamps,
        levels: model.levels,
        table_size: model.table_size,
        features: model.features,
        reps: args.reps,
        render: RenderSetup {
            width: args.width,
            height: args.height,
            spp: args.spp,
            skips: !args.no_skip,
            samples_evaluated: figures.samples_evaluated,
        },
        prepare_ms: figures.prepare_ms,
        stages: figures.stages,
    };
    let render = report.stages.last().map(|f| f.wall_ms).unwrap_or(0.0);
    let query = report
        .stages
        .iter()
        .find(|f| f.stage == "query")
        .map(|f| f.per_s)
        .unwrap_or(0.0);
    let summary = format!(
        "benchmarked {} in {}: query {}points/s, {}x{} frame {:.1} ms ({:.1} frames/s) on {}",
        args.file.display(),
        duration(start.elapsed()),
        rate(query),
        args.width,
        args.height,
        render,
        1e3 / render.max(1e-9),
        report.backend
    );
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        eprintln!("{summary}");
    } else {
        print!("{}", table(&report));
        println!("{summary}");
    }
    Ok(Status::Success)
}
