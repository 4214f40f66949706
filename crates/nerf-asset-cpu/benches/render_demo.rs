//! Render time of README's first command on trained-like content: the demo torus
//! (`fixtures/demo/torus.gltf`: 3 levels x 2^19 x 4 table, 12 -> 16 -> 8 spatial and
//! 16 -> 12 -> 4 -> 4 vdep MLPs, about 9.8 network samples per ray), its own camera, 1 spp,
//! both skips, 2 threads, 800 x 800 (and 400 x 400). Throughput is network samples
//! (`RenderStats::samples_evaluated`) per second: the render phase's samples/s.
//! `cargo bench -p nerf-asset-cpu --bench render_demo`.
mod common;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nerf_asset_core::RenderOptions;
use nerf_asset_core::{resolve_orbit, Backend, Camera, CameraRequest, Conventions, Model};
use nerf_asset_format::{Document, Limits};

fn bench(c: &mut Criterion) {
    let cpu = common::cpu();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/demo/torus.gltf"
    );
    let mut doc = Document::from_path(path, &Limits::default())
        .expect("the demo fixture loads")
        .document;
    let asset = doc.nodes.remove(0).asset;
    let m = cpu
        .prepare(&Model::new(&asset, &Conventions::default()).unwrap())
        .unwrap();
    let o = RenderOptions::from_asset(&asset);
    let (p, _) = resolve_orbit(&asset, &CameraRequest::default());
    let mut g = c.benchmark_group("render_demo");
    g.sample_size(10);
    for side in [400u32, 800] {
        let cam = Camera::orbit(&p, side, side);
        let s = cpu.render(&m, &cam, &o).unwrap().stats;
        eprintln!(
            "demo torus {side}^2: rays {}, samples {} ({:.2}/ray), steps/ray {:.2}",
            s.rays,
            s.samples_evaluated,
            s.samples_evaluated as f64 / s.rays as f64,
            s.steps as f64 / s.rays as f64,
        );
        g.throughput(Throughput::Elements(s.samples_evaluated));
        g.bench_with_input(BenchmarkId::new("torus_1spp", side), &cam, |b, cam| {
            b.iter(|| cpu.render(&m, cam, &o).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
