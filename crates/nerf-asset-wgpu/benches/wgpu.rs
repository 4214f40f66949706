//! Criterion bench of the wgpu backend: per-stage throughput (samples/s) on a full-size
//! random asset, and ms per frame of the renderer on the full-size analytic sphere.
//!
//! Wall times (criterion) include the per-call upload, dispatch and readback; the model itself
//! is uploaded once. Where the adapter supports timestamp queries the bench also prints the
//! median GPU time of the compute passes (`Wgpu::render_timed`, `Wgpu::spatial_timed`).
//!
//! Inputs:
//! - stages: `nerf_asset_testkit::shapes::random_asset(&Shapes::full(), 2026)` (8 x 524288 x 4
//!   f16 table, 32-24-16 / 36-24-24-4 MLPs); 65536 uniform points per call
//!   (`NERF_ASSET_BENCH_POINTS`).
//! - frames: `NERF_ASSET_BENCH_ASSET` if set, else `target/bench/sphere-full.gltf` if present
//!   (`nerf-asset synth sphere --full -o target/bench/sphere-full.gltf`), else the closed-form
//!   full-size solid box of `nerf_asset_testkit::shapes` (said so on stderr). Default camera,
//!   1 spp, both skips on. Sizes `NERF_ASSET_BENCH_SIZES` (default `800x800,1920x1080`).
//! - `NERF_ASSET_BENCH_SECONDS` sets criterion's measurement time (default 5).

use std::path::PathBuf;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::Vec3;
use nerf_asset_core::{
    resolve_orbit, Asset, Backend, Camera, CameraRequest, Conventions, Model, RenderOptions,
};
use nerf_asset_testkit::shapes::{random_asset, solid_box, Seeded, Shapes};
use nerf_asset_wgpu::Wgpu;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn points(m: &Model, n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = Seeded::new(seed);
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.uniform(m.bbox_min.x, m.bbox_max.x),
                rng.uniform(m.bbox_min.y, m.bbox_max.y),
                rng.uniform(m.bbox_min.z, m.bbox_max.z),
            )
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    Some(v[v.len() / 2])
}

fn group_settings(g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(env_or("NERF_ASSET_BENCH_SECONDS", 5)));
}

fn stages(c: &mut Criterion, gpu: &Wgpu) {
    let asset = random_asset(&Shapes::full(), 2026);
    let model = Model::new(&asset, &Conventions::default()).expect("model");
    let gm = gpu.prepare(&model).expect("prepare");
    let n = env_or("NERF_ASSET_BENCH_POINTS", 65536usize);
    let pts = points(&model, n, 7);
    let spatial = gpu.spatial(&gm, &pts).expect("spatial");
    let so = model.spatial_outputs();
    let feats: Vec<f32> = spatial.chunks(so).flat_map(|s| s[4..].to_vec()).collect();
    let dirs: Vec<Vec3> = points(&model, n, 8)
        .into_iter()
        .map(|d| d.try_normalize().unwrap_or(Vec3::Z))
        .collect();
    let shape = model.density.shape;
    let nodes: usize = shape.iter().product();

    let mut g = c.benchmark_group("wgpu-stages");
    group_settings(&mut g);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("encode", |b| b.iter(|| gpu.encode(&gm, &pts).unwrap()));
    g.bench_function("encode+spatial", |b| {
        b.iter(|| gpu.spatial(&gm, &pts).unwrap())
    });
    g.bench_function("vdep", |b| b.iter(|| gpu.view(&gm, &feats, &dirs).unwrap()));
    g.bench_function("occupancy", |b| {
        b.iter(|| gpu.occupancy(&gm, &pts).unwrap())
    });
    g.throughput(Throughput::Elements(nodes as u64));
    g.bench_function(format!("density-nodes-{}^3", shape[0]), |b| {
        b.iter(|| gpu.density_nodes(&gm, shape).unwrap())
    });
    g.finish();

    if gpu.has_timestamps() {
        let ns: Vec<f64> = (0..5)
            .filter_map(|_| gpu.spatial_timed(&gm, &pts).ok().and_then(|(_, ns)| ns))
            .collect();
        if let Some(ns) = median(ns) {
            eprintln!(
                "wgpu-stages/encode+spatial GPU time (timestamps, median of 5): {:.3} ms = {:.2} M samples/s",
                ns / 1e6,
                n as f64 / ns * 1e3
            );
        }
    } else {
        eprintln!("wgpu-stages: the adapter has no timestamp queries; wall time only");
    }
}

fn frame_asset() -> (Asset, String) {
    let path = std::env::var("NERF_ASSET_BENCH_ASSET")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/bench/sphere-full.gltf")
        });
    if path.exists() {
        let loaded = nerf_asset_format::Document::from_path(&path, &Default::default())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let asset = loaded
            .document
            .nodes
            .into_iter()
            .next()
            .unwrap_or_else(|| panic!("{}: no neural node", path.display()))
            .asset;
        return (asset, path.display().to_string());
    }
    eprintln!(
        "wgpu-frames: {} not found (make it with `nerf-asset synth sphere --full -o {}`): \
         using the full-size closed-form solid box instead",
        path.display(),
        path.display()
    );
    let mut s = Shapes::full();
    s.density_shape = [128; 3];
    s.distance_shape = [64; 3];
    (
        solid_box(&s, nerf_asset_core::reference::hash_vertex),
        "testkit::solid_box (full shapes)".into(),
    )
}

fn parse_size(s: &str) -> Option<(u32, u32)> {
    let (w, h) = s.trim().split_once('x')?;
    Some((w.parse().ok()?, h.parse().ok()?))
}

fn frames(c: &mut Criterion, gpu: &Wgpu) {
    let (asset, what) = frame_asset();
    let model = Model::new(&asset, &Conventions::default()).expect("model");
    let gm = gpu.prepare(&model).expect("prepare");
    let opts = RenderOptions::from_asset(&asset);
    let sizes: Vec<(u32, u32)> = std::env::var("NERF_ASSET_BENCH_SIZES")
        .map_or(vec![(800, 800), (1920, 1080)], |v| {
            v.split(',').filter_map(parse_size).collect()
        });
    eprintln!(
        "wgpu-frames: asset {what}; adapter {}",
        gpu.adapter().describe()
    );
    let mut g = c.benchmark_group("wgpu-frame");
    group_settings(&mut g);
    for (w, h) in sizes {
        let req = CameraRequest {
            width: w,
            height: h,
            ..Default::default()
        };
        let (orbit, _) = resolve_orbit(&asset, &req);
        let cam = Camera::orbit(&orbit, w, h);
        let mut gpu_ms = Vec::new();
        let mut last = None;
        g.throughput(Throughput::Elements(w as u64 * h as u64));
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("{w}x{h}")),
            &cam,
            |b, cam| {
                b.iter(|| {
                    let (img, t) = gpu.render_timed(&gm, cam, &opts).unwrap();
                    if let Some(d) = t.gpu {
                        gpu_ms.push(d.as_secs_f64() * 1e3);
                    }
                    last = Some((img.stats, t));
                })
            },
        );
        if let Some((stats, t)) = last {
            let rays = stats.rays.max(1) as f64;
            eprintln!(
                "wgpu-frame/{w}x{h}: {} launches, {} march rounds, {} syncs; {:.2} samples and {:.1} steps per ray",
                t.launches,
                t.rounds,
                t.syncs,
                stats.samples_evaluated as f64 / rays,
                stats.steps as f64 / rays
            );
        }
        match median(gpu_ms) {
            Some(ms) => eprintln!(
                "wgpu-frame/{w}x{h} GPU time (timestamps, median): {ms:.2} ms ({:.1} frames/s)",
                1e3 / ms
            ),
            None => eprintln!("wgpu-frame/{w}x{h}: no timestamp queries; wall time only"),
        }
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let gpu = match Wgpu::new() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("SKIPPED the wgpu bench: no adapter ({e})");
            return;
        }
    };
    eprintln!("adapter: {}", gpu.adapter().describe());
    let only = std::env::var("NERF_ASSET_BENCH_ONLY").unwrap_or_default();
    if only.is_empty() || only == "stages" {
        stages(c, &gpu);
    }
    if only.is_empty() || only == "frames" {
        frames(c, &gpu);
    }
}

criterion_group!(wgpu_bench, benches);
criterion_main!(wgpu_bench);
