//! Full per-point query (encode, spatial, vdep, colour) on a full-size random asset, 2 threads.
mod common;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nerf_asset_core::Backend;

fn bench(c: &mut Criterion) {
    let cpu = common::cpu();
    let m = common::full_random(&cpu);
    let (coh, coh_dirs) = common::coherent(&m);
    let (uni, uni_dirs) = common::uniform(common::N);
    let mut g = c.benchmark_group("query");
    g.throughput(Throughput::Elements(common::N as u64));
    g.bench_function("coherent", |b| {
        b.iter(|| cpu.query(&m, m.core(), &coh, Some(&coh_dirs)).unwrap())
    });
    g.bench_function("uniform", |b| {
        b.iter(|| cpu.query(&m, m.core(), &uni, Some(&uni_dirs)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
