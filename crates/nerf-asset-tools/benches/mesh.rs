//! Mesh benches: surface extraction alone (analytic field) and full reconstruction of a
//! reference-shaped asset on the CPU backend with 2 threads (the 20 s budget at 256).
//!
//! `cargo bench -p nerf-asset-tools --bench mesh`. With `MESH_BENCH_FULL=1` it first times
//! single runs at resolution 256 of the full-size analytic sphere (reference shapes, density
//! grid baked at 128^3 to keep the setup short), with and without the density-grid skip; a
//! criterion sample of 10 such runs would take minutes.

use criterion::{criterion_group, criterion_main, Criterion};
use glam::Vec3;
use nerf_asset_core::{Backend, Conventions, Model};
use nerf_asset_cpu::Cpu;
use nerf_asset_testkit::example::{example_asset, ExampleShape};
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
    if std::env::var_os("MESH_BENCH_FULL").is_some() {
        time_full_sphere(&cpu);
    }
    let n = 64usize;
    let options = ReconstructOptions {
        resolution: n,
        ..Default::default()
    };
    g.bench_function(format!("resolution_{n}"), |b| {
        b.iter(|| reconstruct(&cpu, &prepared, &model, &options, &mut |_| {}).unwrap())
    });
    g.finish();
}

fn time_full_sphere(cpu: &Cpu) {
    use nerf_asset_tools::bake::{bake, BakeOptions};
    use nerf_asset_tools::synth::{build_unbaked, AnalyticKind, SynthKind, SynthSpec};
    let spec = SynthSpec::new(SynthKind::Analytic(AnalyticKind::Sphere), true);
    let (asset, _) = build_unbaked(&spec).unwrap();
    let options = BakeOptions {
        density_shape: Some([128; 3]),
        distance_shape: Some([32; 3]),
        cancel: None,
    };
    let (asset, _) = bake(cpu, &asset, &spec.conventions, &options, &mut |_| {}).unwrap();
    let model = Model::new(&asset, &spec.conventions).unwrap();
    let prepared = cpu.prepare(&model).unwrap();
    for skip_empty in [true, false] {
        let options = ReconstructOptions {
            resolution: 256,
            skip_empty,
            ..Default::default()
        };
        let start = std::time::Instant::now();
        let mesh = reconstruct(cpu, &prepared, &model, &options, &mut |_| {}).unwrap();
        println!(
            "full-size sphere, resolution 256, {} threads, skip_empty {skip_empty}: {:.2} s, {} vertices, {} faces",
            cpu.threads(),
            start.elapsed().as_secs_f64(),
            mesh.vertex_count(),
            mesh.face_count()
        );
    }
}

criterion_group!(benches, extract, full_reconstruct);
criterion_main!(benches);
