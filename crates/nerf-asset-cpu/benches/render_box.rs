//! Render time on a full-size closed-form solid box (`nerf_asset_testkit::shapes::solid_box`),
//! default camera, 1 spp, 2 threads, at 200^2 .. 1600^2: a heavier workload (about 10
//! samples per ray) than the analytic sphere of the tools crate's `render` bench.
//! `cargo bench -p nerf-asset-cpu --bench render_box`.
mod common;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nerf_asset_core::{
    resolve_orbit, Backend, Camera, CameraRequest, Conventions, Model, RenderOptions,
};
use nerf_asset_testkit::shapes::{solid_box, Shapes};

fn bench(c: &mut Criterion) {
    let cpu = common::cpu();
    let mut shapes = Shapes::full();
    shapes.density_shape = [128, 128, 128];
    shapes.distance_shape = [64, 64, 64];
    let asset = solid_box(&shapes, nerf_asset_core::reference::hash_vertex);
    let m = cpu
        .prepare(&Model::new(&asset, &Conventions::default()).unwrap())
        .unwrap();
    let o = RenderOptions::from_asset(&asset);
    let mut g = c.benchmark_group("render_box");
    g.sample_size(10);
    for side in [200u32, 400, 800, 1600] {
        let (p, _) = resolve_orbit(&asset, &CameraRequest::default());
        let cam = Camera::orbit(&p, side, side);
        let img = cpu.render(&m, &cam, &o).unwrap();
        let s = img.stats;
        eprintln!(
            "render {side}^2: rays {}, samples/ray {:.2}, steps/ray {:.2}, occupancy skips {}, distance jumps {}",
            s.rays,
            s.samples_evaluated as f64 / s.rays as f64,
            s.steps as f64 / s.rays as f64,
            s.skipped_occupancy,
            s.skipped_distance
        );
        g.throughput(Throughput::Elements(s.rays));
        g.bench_with_input(BenchmarkId::new("box_1spp", side), &cam, |b, cam| {
            b.iter(|| cpu.render(&m, cam, &o).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
