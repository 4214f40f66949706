//! Per-stage throughput of one asset on one engine (encode, spatial, vdep, query = spatial +
//! vdep, density-node probe, occupancy) and the frame time of a render; medians over timed
//! runs after one warm-up. `nerf-asset bench` prints these figures.
//!
//! Wall time covers everything the caller waits for (for wgpu: upload, dispatch and
//! readback); for wgpu renders the GPU time of the compute passes (timestamp queries) is
//! reported separately where the adapter supports them. The stages run through
//! [`Engine::run`]: under `auto` a device fault reruns every stage on the CPU (one note), so
//! the figures are all one backend's.

use std::time::{Duration, Instant};

use glam::Vec3;
use nerf_asset::{
    AnyBackend, Backend, BackendError, Camera, Engine, Model, QueryOutput, RenderOptions,
};
use serde::Serialize;

use crate::compare::uniform_points;
use crate::ToolsError;

/// Timed stages per bench (the render included).
pub const STAGES: usize = 7;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Points per stage call, uniform in the asset's box (the density probe uses the
    /// nearest cube, k^3).
    pub points: usize,
    /// Timed repetitions per stage, after one untimed warm-up.
    pub reps: usize,
    /// The render stage's camera and options.
    pub camera: Camera,
    pub options: RenderOptions,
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

/// The figures of one bench.
#[derive(Debug, Clone)]
pub struct Bench {
    /// The backend that ran every stage (after a fallback: the CPU).
    pub backend: String,
    /// Whether the GPU time of renders comes from timestamp queries.
    pub timestamps: bool,
    /// Model preparation (upload for wgpu), once.
    pub prepare_ms: f64,
    pub stages: Vec<StageFigure>,
    /// Median over the timed renders of the samples at which the MLPs were evaluated.
    pub samples_evaluated: u64,
}

/// Runs every stage of `model` on `engine`. `progress(done, total)` counts timed runs; it
/// starts again from 0 when a fallback reruns the stages.
pub fn bench(
    engine: &mut Engine,
    model: &Model,
    o: &BenchOptions,
    progress: &dyn Fn(usize, usize),
) -> Result<Bench, ToolsError> {
    if o.points == 0 || o.reps == 0 {
        return Err(ToolsError::Synth(
            "bench: points and reps must be at least 1".into(),
        ));
    }
    let (prepare_ms, stages, samples_evaluated) = engine.run(|b| {
        progress(0, STAGES * o.reps);
        let done = std::cell::Cell::new(0);
        let tick = || {
            done.set(done.get() + 1);
            progress(done.get(), STAGES * o.reps);
        };
        run_stages(b, model, o, &tick)
    })?;
    let backend = engine.backend();
    Ok(Bench {
        backend: backend.name(),
        timestamps: backend.has_timestamps(),
        prepare_ms,
        stages,
        samples_evaluated,
    })
}

fn run_stages(
    b: &AnyBackend,
    model: &Model,
    o: &BenchOptions,
    tick: &dyn Fn(),
) -> Result<(f64, Vec<StageFigure>, u64), ToolsError> {
    let t = Instant::now();
    let prepared = b.prepare(model)?;
    let prepare_ms = ms(t.elapsed());
    let n = o.points;
    let pts = uniform_points(1, n, model.bbox_min, model.bbox_max);
    let dirs: Vec<Vec3> = uniform_points(2, n, Vec3::splat(-1.0), Vec3::splat(1.0))
        .into_iter()
        .map(|d| if d.length() > 1e-3 { d } else { Vec3::X })
        .collect();
    let feats = QueryOutput::raw_features(&b.spatial(&prepared, &pts)?, model);
    let k = ((n as f64).cbrt().round() as usize).max(1);
    let reps = o.reps;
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
    let (w, h) = (o.camera.width as u64, o.camera.height as u64);
    let rays = w * h * o.options.spp as u64;
    let mut evaluated = Vec::new();
    out.push(time_stage("render", rays, "rays", reps, tick, || {
        let (img, gpu) = b.render_timed(&prepared, &o.camera, &o.options)?;
        evaluated.push(img.stats.samples_evaluated as f64);
        Ok(gpu)
    })?);
    Ok((prepare_ms, out, median(&evaluated) as u64))
}

/// The median of `v` (0 when empty).
pub fn median(v: &[f64]) -> f64 {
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
) -> Result<StageFigure, ToolsError> {
    let fail = |source| ToolsError::Stage { stage, source };
    f().map_err(fail)?;
    let mut runs = Vec::with_capacity(reps);
    let mut gpu = Vec::new();
    let cpu0 = process_cpu();
    for _ in 0..reps {
        let t = Instant::now();
        let g = f().map_err(fail)?;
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

    /// Every stage runs and is counted on the CPU engine, with one progress tick per timed run.
    #[test]
    fn every_stage_is_timed_on_the_cpu() {
        let shape = nerf_asset_testkit::example::ExampleShape::small();
        let asset = nerf_asset_testkit::example::example_asset(&shape, 1, false);
        let model = Model::new(&asset, &Default::default()).unwrap();
        let (params, _) = nerf_asset::resolve_orbit(&asset, &Default::default());
        let o = BenchOptions {
            points: 64,
            reps: 2,
            camera: Camera::orbit(&params, 8, 6),
            options: RenderOptions::from_asset(&asset),
        };
        let ticks = std::cell::Cell::new(Vec::new());
        let progress = |done, total| {
            let mut t = ticks.take();
            t.push((done, total));
            ticks.set(t);
        };
        let b = bench(&mut Engine::cpu(), &model, &o, &progress).unwrap();
        assert_eq!(b.stages.len(), STAGES);
        assert!(b
            .stages
            .iter()
            .all(|s| s.runs_ms.len() == 2 && s.per_s > 0.0));
        assert_eq!(b.stages[6].items, 8 * 6);
        assert_eq!(b.stages[4].items, 64);
        let t = ticks.take();
        assert_eq!(t.first(), Some(&(0, 14)));
        assert_eq!(t.last(), Some(&(14, 14)));
        assert!(!b.timestamps);
        assert!(b.samples_evaluated > 0);
    }
}
