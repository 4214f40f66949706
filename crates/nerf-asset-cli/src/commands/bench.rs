//! `nerf-asset bench`: per-stage throughput of one asset on one backend (encode, spatial,
//! vdep, query = spatial + vdep, density-node probe, occupancy) and the frame time of a
//! render from the asset's camera; medians over `--reps` timed runs after one warm-up.
//!
//! Wall time covers everything the caller waits for (for wgpu: upload, dispatch and
//! readback); for wgpu renders the GPU time of the compute passes (timestamp queries) is
//! reported separately where the adapter supports them.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use glam::Vec3;
use nerf_asset::{
    resolve_orbit, AnyBackend, Backend, BackendError, Camera, CameraRequest, Model, QueryOutput,
    RenderOptions,
};
use nerf_asset_tools::compare::uniform_points;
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

/// One measured stage.
#[derive(Debug, Clone, Serialize)]
pub struct StageFigure {
    pub stage: &'static str,
    /// Items per call (points, nodes or rays).
    pub items: u64,
    /// What an item is.
    pub unit: &'static str,
    /// Median wall time per call (ms).
    pub wall_ms: f64,
    /// Items per second at the median wall time.
    pub per_s: f64,
    /// Median GPU time per call from timestamp queries (ms), where measured.
    pub gpu_ms: Option<f64>,
    /// Process CPU time (user + system, all threads, a software GPU's included) per call,
    /// averaged over the timed runs (ms; Linux only, 10 ms clock resolution). On a shared
    /// machine this says what the work costs when wall time is inflated by other jobs.
    pub cpu_ms: Option<f64>,
    /// Wall time of every timed repetition (ms).
    pub runs_ms: Vec<f64>,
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

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    match s.len() {
        0 => 0.0,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Times `f` once untimed, then `reps` times; `f` returns an optional GPU time.
fn time_stage(
    stage: &'static str,
    items: u64,
    unit: &'static str,
    reps: usize,
    tick: &dyn Fn(),
    mut f: impl FnMut() -> Result<Option<Duration>, BackendError>,
) -> Result<StageFigure> {
    f().with_context(|| format!("bench stage {stage}"))?;
    let mut runs = Vec::with_capacity(reps);
    let mut gpu = Vec::new();
    let cpu0 = process_cpu();
    for _ in 0..reps {
        let t = Instant::now();
        let g = f().with_context(|| format!("bench stage {stage}"))?;
        runs.push(ms(t.elapsed()));
        gpu.extend(g.map(ms));
        tick();
    }
    let cpu_ms = match (cpu0, process_cpu()) {
        (Some(a), Some(b)) => Some(ms(b.saturating_sub(a)) / reps as f64),
        _ => None,
    };
    let wall_ms = median(&runs);
    Ok(StageFigure {
        stage,
        items,
        unit,
        wall_ms,
        per_s: items as f64 / (wall_ms / 1e3).max(1e-12),
        gpu_ms: (!gpu.is_empty()).then(|| median(&gpu)),
        cpu_ms,
        runs_ms: runs,
    })
}

/// User + system time of this process so far, from `/proc/self/stat` (fields 14 and 15, in
/// clock ticks of 1/100 s, the Linux USER_HZ).
fn process_cpu() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) may contain spaces: count fields after its closing paren.
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some(Duration::from_millis(ticks * 10))
}

struct Setup<'a> {
    args: &'a Args,
    model: &'a Model,
    camera: Camera,
    options: RenderOptions,
    tick: &'a dyn Fn(),
}

/// Every stage on one backend.
/// A stage's error, for the engine's fallback: a device fault is the backend error inside.
struct StageError(anyhow::Error);

impl nerf_asset::DeviceFault for StageError {
    fn device_fault(&self) -> Option<&BackendError> {
        (self.0.downcast_ref::<BackendError>()).filter(|b| b.is_device_fault())
    }
}

fn run_stages(b: &AnyBackend, s: &Setup<'_>) -> Result<(f64, Vec<StageFigure>, u64)> {
    let (args, model, tick) = (s.args, s.model, s.tick);
    let t = Instant::now();
    let prepared = b.prepare(model).context("preparing the model")?;
    let prepare_ms = ms(t.elapsed());
    let n = args.samples;
    let pts = uniform_points(1, n, model.bbox_min, model.bbox_max);
    let dirs: Vec<Vec3> = uniform_points(2, n, Vec3::splat(-1.0), Vec3::splat(1.0))
        .into_iter()
        .map(|d| if d.length() > 1e-3 { d } else { Vec3::X })
        .collect();
    let feats = QueryOutput::raw_features(&b.spatial(&prepared, &pts)?, model);
    let k = ((n as f64).cbrt().round() as usize).max(1);
    let reps = args.reps;
    let items = n as u64;
    let mut out = vec![
        time_stage("encode", items, "points", reps, tick, || {
            b.encode(&prepared, &pts).map(|_| None)
        })?,
        time_stage("spatial", items, "points", reps, tick, || {
            b.spatial(&prepared, &pts).map(|_| None)
        })?,
        time_stage("vdep", items, "points", reps, tick, || {
            b.view(&prepared, &feats, &dirs).map(|_| None)
        })?,
        time_stage("query", items, "points", reps, tick, || {
            b.query(&prepared, model, &pts, Some(&dirs)).map(|_| None)
        })?,
        time_stage(
            "density probe",
            (k * k * k) as u64,
            "nodes",
            reps,
            tick,
            || b.density_nodes(&prepared, [k, k, k]).map(|_| None),
        )?,
        time_stage("occupancy", items, "points", reps, tick, || {
            b.occupancy(&prepared, &pts).map(|_| None)
        })?,
    ];
    let rays = args.width as u64 * args.height as u64 * args.spp as u64;
    let mut evaluated = Vec::new();
    out.push(time_stage("render", rays, "rays", reps, tick, || {
        let (img, gpu) = b.render_timed(&prepared, &s.camera, &s.options)?;
        evaluated.push(img.stats.samples_evaluated as f64);
        Ok(gpu)
    })?);
    Ok((prepare_ms, out, median(&evaluated) as u64))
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
    // 7 stages, each one warm-up (not counted) and `reps` timed runs.
    let bar = progress::bar(7 * args.reps as u64, "bench");
    let tick = || bar.inc(1);
    let setup = Setup {
        args,
        model: &model,
        camera,
        options,
        tick: &tick,
    };
    // Through the engine: under `auto` a device fault reruns every stage on the CPU (one
    // note), so the figures are all one backend's.
    let (prepare_ms, stages, samples_evaluated) = engine
        .run(|backend| {
            bar.set_position(0);
            run_stages(backend, &setup).map_err(StageError)
        })
        .map_err(|e| e.0)?;
    bar.finish_and_clear();
    let backend = engine.backend();
    let timestamps = backend.has_timestamps();
    let report = Report {
        file: args.file.display().to_string(),
        backend: backend.name(),
        timestamps,
        levels: model.levels,
        table_size: model.table_size,
        features: model.features,
        reps: args.reps,
        render: RenderSetup {
            width: args.width,
            height: args.height,
            spp: args.spp,
            skips: !args.no_skip,
            samples_evaluated,
        },
        prepare_ms,
        stages,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median(&[]), 0.0);
    }

    #[test]
    fn process_cpu_time_grows_with_work() {
        let Some(a) = process_cpu() else { return };
        let t = Instant::now();
        let mut x = 0u64;
        while t.elapsed() < Duration::from_millis(60) {
            x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(7));
        }
        let b = process_cpu().unwrap();
        assert!(b >= a, "{a:?} -> {b:?}");
    }

    #[test]
    fn points_stay_in_the_box() {
        let (lo, hi) = (Vec3::new(-1.0, 0.0, 2.0), Vec3::new(1.0, 0.5, 3.0));
        let p = uniform_points(7, 1000, lo, hi);
        assert_eq!(p.len(), 1000);
        assert!(p.iter().all(|q| q.cmpge(lo).all() && q.cmple(hi).all()));
        assert_ne!(p[0], p[1]);
    }
}
