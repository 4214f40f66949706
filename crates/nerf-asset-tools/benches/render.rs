//! The renderer's benchmark (issue: 800 x 800 <= 1.0 s): the full-size analytic sphere
//! (reference shapes, 512^3 density grid), default camera, 1 spp, CPU backend with 2 threads,
//! at 200^2, 400^2, 800^2 and 1600^2, and at 800^2 without the skip blocks (what the march
//! cost before them).
//!
//! `cargo bench -p nerf-asset-tools --bench render`. The asset takes about a minute to
//! synthesize and bake, so it is cached as `target/bench/sphere-full.glb` (delete it to
//! rebuild). Before the criterion runs, each size is rendered once with the peak resident
//! memory reset (`/proc/self/clear_refs`), printing rays/s, samples per ray and the peak
//! memory the render added, to show time and memory growing linearly with the pixel count.

use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nerf_asset_core::{
    resolve_orbit, Backend, Camera, CameraRequest, Conventions, Model, RenderOptions,
};
use nerf_asset_cpu::Cpu;
use nerf_asset_format::{Asset, Document, Limits};
use nerf_asset_tools::synth::{synthesize, AnalyticKind, SynthKind, SynthSpec};

fn cached_sphere(cpu: &Cpu) -> Asset {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/bench");
    let path = dir.join("sphere-full.glb");
    if let Ok(loaded) = Document::from_path(&path, &Limits::default()) {
        return loaded.document.nodes[0].asset.clone();
    }
    let t = Instant::now();
    let spec = SynthSpec::new(SynthKind::Analytic(AnalyticKind::Sphere), true);
    let (asset, _) = synthesize(cpu, &spec, &mut |_| {}).expect("synthesize the sphere");
    eprintln!("synthesized the full-size sphere in {:.1?}", t.elapsed());
    std::fs::create_dir_all(&dir).expect("create target/bench");
    Document::from_asset(asset.clone())
        .write_path(&path, nerf_asset_format::Overwrite::Force)
        .expect("cache the sphere");
    asset
}

/// A `/proc/self/status` figure in KiB (`VmHWM`: peak resident memory since the last
/// [`reset_peak`]; `VmRSS`: resident now), 0 if unknown.
fn status_kib(field: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn bench(c: &mut Criterion) {
    let cpu = Cpu::with_threads(2).expect("2 threads");
    let asset = cached_sphere(&cpu);
    let m = cpu
        .prepare(&Model::new(&asset, &Conventions::default()).expect("model"))
        .expect("prepare");
    let o = RenderOptions::from_asset(&asset);
    let (p, _) = resolve_orbit(&asset, &CameraRequest::default());
    let sides = [200u32, 400, 800, 1600];
    for side in sides {
        let cam = Camera::orbit(&p, side, side);
        reset_peak();
        let before = status_kib("VmRSS:");
        let t = Instant::now();
        let img = cpu.render(&m, &cam, &o).expect("render");
        let wall = t.elapsed();
        let added = status_kib("VmHWM:").saturating_sub(before);
        let s = img.stats;
        eprintln!(
            "render {side}^2: {:.1} ms, {:.2} M rays/s, samples/ray {:.2}, steps/ray {:.2}, \
             peak memory added {:.1} MiB (image {:.1} MiB)",
            wall.as_secs_f64() * 1e3,
            s.rays as f64 / wall.as_secs_f64() / 1e6,
            s.samples_evaluated as f64 / s.rays as f64,
            s.steps as f64 / s.rays as f64,
            added as f64 / 1024.0,
            (img.rgba.len() * 4) as f64 / (1024.0 * 1024.0)
        );
    }
    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    for side in sides {
        let cam = Camera::orbit(&p, side, side);
        g.throughput(Throughput::Elements(side as u64 * side as u64));
        g.bench_with_input(
            BenchmarkId::new("sphere_full_1spp", side),
            &cam,
            |b, cam| b.iter(|| cpu.render(&m, cam, &o).expect("render")),
        );
    }
    // The same 800^2 frame without the skip blocks (the march before them: same pixels).
    let no_blocks = RenderOptions {
        block_skip: false,
        ..o.clone()
    };
    let cam = Camera::orbit(&p, 800, 800);
    g.throughput(Throughput::Elements(800 * 800));
    g.bench_with_input(
        BenchmarkId::new("sphere_full_1spp_no_blocks", 800),
        &cam,
        |b, cam| b.iter(|| cpu.render(&m, cam, &no_blocks).expect("render")),
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
