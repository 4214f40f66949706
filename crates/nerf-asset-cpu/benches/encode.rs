//! Hash-grid encoding throughput on a full-size random asset, 2 threads.
mod common;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nerf_asset_core::Backend;

fn bench(c: &mut Criterion) {
    let cpu = common::cpu();
    let m = common::full_random(&cpu);
    let (coh, _) = common::coherent(&m);
    let (uni, _) = common::uniform(common::N);
    let mut g = c.benchmark_group("encode");
    g.throughput(Throughput::Elements(common::N as u64));
    g.bench_function("coherent", |b| b.iter(|| cpu.encode(&m, &coh).unwrap()));
    g.bench_function("uniform", |b| b.iter(|| cpu.encode(&m, &uni).unwrap()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
