//! `load`: a full-size asset (8 x 524288 x 4 hash grid, 512^3 density, 128^3 distance) from
//! bytes in memory, parse + decode + validate; `write`: encoding it to .gltf bytes.
//! Also prints the median per-phase split of the load.

use criterion::{criterion_group, criterion_main, Criterion};
use nerf_asset_format::{Document, Limits};
use nerf_asset_testkit::example::{example_asset, ExampleShape};
use std::time::Duration;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn bench(c: &mut Criterion) {
    let doc = Document::from_asset(example_asset(&ExampleShape::full(), 11, true));
    let bytes = doc.to_gltf_bytes().expect("valid asset");
    let limits = Limits::default();
    eprintln!(
        "full-size .gltf: {:.1} MiB",
        bytes.len() as f64 / (1 << 20) as f64
    );

    let mut g = c.benchmark_group("format");
    g.sample_size(10).measurement_time(Duration::from_secs(12));
    g.bench_function("load", |b| {
        b.iter(|| Document::from_slice(&bytes, &limits).expect("loads"))
    });
    g.bench_function("write_gltf", |b| {
        b.iter(|| doc.to_gltf_bytes().expect("writes"))
    });
    g.finish();

    let runs: Vec<_> = (0..9)
        .map(|_| {
            Document::from_slice(&bytes, &limits)
                .expect("loads")
                .timings
        })
        .collect();
    eprintln!(
        "load phases (median of 9): parse {:?}, decode {:?}, validate {:?}",
        median(runs.iter().map(|t| t.parse).collect()),
        median(runs.iter().map(|t| t.decode).collect()),
        median(runs.iter().map(|t| t.validate).collect()),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
