//! One training step (forward + backward + scatter + Adam) of the small and default networks
//! on a batch of surface-distillation samples of the checkered ball.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};

use nerf_asset_fit::analytic::CheckerSphere;
use nerf_asset_fit::distill::{generate_batch, FitOptions, Frame};
use nerf_asset_fit::kernels::{AdamConfig, CpuKernels, TrainKernels};
use nerf_asset_fit::net::{Network, Preset};
use nerf_asset_fit::SurfaceOracle;

fn step(c: &mut Criterion) {
    let ball = CheckerSphere {
        highlight: 0.3,
        ..CheckerSphere::default()
    };
    let mut group = c.benchmark_group("train_step");
    group.sample_size(10);
    for (name, preset, lit) in [
        ("default_unlit", Preset::Default, false),
        ("default_lit", Preset::Default, true),
        ("small_unlit", Preset::Small, false),
    ] {
        let opt = FitOptions::preset(preset);
        let frame = Frame::new(ball.bounds(), &opt.shape, opt.margin).unwrap();
        let mut net = Network::new(opt.shape.clone(), frame.warp_bound, !lit, 1).unwrap();
        let mut batch = generate_batch(&ball, &frame, opt.batch, 1, 0);
        // In the order the trainer draws its batches.
        batch.sort_spatially(frame.bbox_min, frame.bbox_max);
        let mut k = CpuKernels::new(&net);
        // Warm the moments and the touched rows as a running fit has them.
        k.forward_backward(&net, &batch, &opt.loss);
        k.adam_step(&mut net, &AdamConfig::default(), 1e-2);
        group.throughput(Throughput::Elements(batch.len() as u64));
        group.bench_function(name, |b| {
            b.iter_batched(
                || (),
                |_| {
                    k.forward_backward(&net, &batch, &opt.loss);
                    k.adam_step(&mut net, &AdamConfig::default(), 1e-3);
                },
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
