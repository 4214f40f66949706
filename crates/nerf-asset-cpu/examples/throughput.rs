//! Quick throughput probe for development on a shared machine: reports wall time and the
//! process CPU time (from /proc/self/stat), so figures can be read per core even when
//! other jobs compete for the cores. `cargo run --release -p nerf-asset-cpu --example throughput -- [THREADS] [TABLE_SIZE] [--no-render]`.

use std::time::Instant;

use glam::Vec3;
use nerf_asset_core::{Backend, Camera, Conventions, Model};
use nerf_asset_cpu::Cpu;
use nerf_asset_testkit::shapes::{random_asset, Seeded, Shapes};

fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

/// Median over 5 rounds of `reps` calls (the host is noisy even when this VM is idle).
fn measure(name: &str, n: usize, reps: usize, mut f: impl FnMut()) {
    f();
    let mut rounds: Vec<(f64, f64)> = (0..5)
        .map(|_| {
            let (w0, c0) = (Instant::now(), cpu_seconds());
            for _ in 0..reps {
                f();
            }
            let total = (n * reps) as f64;
            (
                total / w0.elapsed().as_secs_f64() / 1e6,
                total / (cpu_seconds() - c0).max(0.01) / 1e6,
            )
        })
        .collect();
    rounds.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (wall, cpu) = rounds[2];
    println!(
        "{name:<22} wall {wall:>7.2} M/s   per cpu-second {cpu:>7.2} M/s   (median of 5; min {:.2}, max {:.2})",
        rounds[0].0, rounds[4].0
    );
}

fn main() {
    let threads: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2);
    let cpu = Cpu::with_threads(threads).unwrap();
    let mut shapes = Shapes::full();
    if let Some(t) = std::env::args().nth(2).and_then(|a| a.parse().ok()) {
        shapes.table_size = t;
    }
    let asset = random_asset(&shapes, 2026);
    let m = cpu
        .prepare(&Model::new(&asset, &Conventions::default()).unwrap())
        .unwrap();
    let c = m.core();
    let n = 1 << 16;
    let cam = Camera::look_at(Vec3::new(1.0, -1.0, 1.414), Vec3::ZERO, 50.0, 800, 800);
    let mut rng = Seeded::new(7);
    let (mut coh, mut dirs) = (Vec::new(), Vec::new());
    while coh.len() < n {
        let d = cam.ray_dir(rng.uniform(200.0, 600.0), rng.uniform(200.0, 600.0));
        let Some((t0, _)) = nerf_asset_core::ray::slab(cam.eye, d, c.bbox_min, c.bbox_max) else {
            continue;
        };
        for k in 0..256 {
            coh.push(cam.eye + (t0 + (k as f32 + 0.5) * c.dt) * d);
            dirs.push(d);
        }
    }
    let uni: Vec<Vec3> = (0..n)
        .map(|_| {
            Vec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            )
        })
        .collect();
    println!("threads {threads}, simd {}", cpu.simd());
    measure("encode coherent", n, 20, || {
        drop(cpu.encode(&m, &coh).unwrap())
    });
    measure("encode uniform", n, 20, || {
        drop(cpu.encode(&m, &uni).unwrap())
    });
    measure("spatial coherent", n, 20, || {
        drop(cpu.spatial(&m, &coh).unwrap())
    });
    measure("spatial uniform", n, 20, || {
        drop(cpu.spatial(&m, &uni).unwrap())
    });
    measure("query coherent", n, 20, || {
        drop(cpu.query(&m, m.core(), &coh, Some(&dirs)).unwrap())
    });

    if std::env::args().any(|a| a == "--no-render") {
        return;
    }
    let mut shapes = Shapes::full();
    shapes.density_shape = [128, 128, 128];
    shapes.distance_shape = [64, 64, 64];
    let asset =
        nerf_asset_testkit::shapes::solid_box(&shapes, nerf_asset_core::reference::hash_vertex);
    let m = cpu
        .prepare(&Model::new(&asset, &Conventions::default()).unwrap())
        .unwrap();
    let o = nerf_asset_core::RenderOptions::from_asset(&asset);
    let (p, _) = nerf_asset_core::resolve_orbit(&asset, &Default::default());
    let cam = Camera::orbit(&p, 800, 800);
    let mut stats = Default::default();
    measure("render 800^2 (rays)", 640_000, 3, || {
        stats = cpu.render(&m, &cam, &o).unwrap().stats;
    });
    let s: nerf_asset_core::RenderStats = stats;
    println!(
        "  samples/ray {:.2}, steps/ray {:.2}, distance jumps/ray {:.2}, occupancy skips/ray {:.2}",
        s.samples_evaluated as f64 / s.rays as f64,
        s.steps as f64 / s.rays as f64,
        s.skipped_distance as f64 / s.rays as f64,
        s.skipped_occupancy as f64 / s.rays as f64
    );
}
