//! Mesh benches: surface extraction alone (analytic field) and full reconstruction of a
//! reference-shaped asset on the CPU backend with 2 threads (the 20 s budget at 256).
//!
//! `cargo bench -p nerf-asset-tools --bench mesh` (set `MESH_BENCH_FULL=1` to include the
//! resolution-256 case, 10 samples of ~10 s each).

use criterion::{criterion_group, criterion_main, Criterion};
use glam::Vec3;
use nerf_asset_core::{Backend, Conventions, Model};
use nerf_asset_cpu::Cpu;
use nerf_asset_format::example::{example_asset, ExampleShape};
use nerf_asset_tools::mesh::{reconstruct, reconstruct_field, ReconstructOptions};

fn extract(c: &mut Criterion) {
    let mut g = c.benchmark_group("mesh_extract");
    g.sample_size(10);
    for n in [64usize, 128] {
        let options = ReconstructOptions {
            resolution: n,
            ..Default::default()
        };
        g.bench_function(format!("analytic_sphere_{n}"), |b| {
            b.iter(|| {
                reconstruct_field(
                    Vec3::splat(-1.0),
                    Vec3::splat(1.0),
                    &options,
                    |pts: &[Vec3]| Ok(pts.iter().map(|p| 0.5 - p.length()).collect()),
                    &mut |_| {},
                )
                .unwrap()
            })
        });
    }
    g.finish();
}

fn full_reconstruct(c: &mut Criterion) {
    let asset = example_asset(&ExampleShape::full(), 1, false);
    let model = Model::new(&asset, &Conventions::default()).unwrap();
    let cpu = Cpu::with_threads(2).unwrap();
    let prepared = cpu.prepare(&model).unwrap();
    let mut g = c.benchmark_group("mesh_reconstruct_full_2_threads");
    g.sample_size(10);
    let mut sizes = vec![64usize];
    if std::env::var_os("MESH_BENCH_FULL").is_some() {
        sizes.push(256);
    }
    for n in sizes {
        let options = ReconstructOptions {
            resolution: n,
            ..Default::default()
        };
        g.bench_function(format!("resolution_{n}"), |b| {
            b.iter(|| reconstruct(&cpu, &prepared, &model, &options, &mut |_| {}).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, extract, full_reconstruct);
criterion_main!(benches);
