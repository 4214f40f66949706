//! Times a full-size bake (512^3 density, 128^3 distance) on the reference-shaped random
//! asset: `cargo run --release -p nerf-asset-tools --example bake_full -- [threads] [kind]`.

use std::time::Instant;

/// Process CPU time (user + system) in seconds, from /proc (Linux; 0 elsewhere): the machine
/// is shared, so CPU time says more than wall time about what a bake costs.
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let f: Vec<&str> = s.rsplit(')').next()?.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(0.0)
}

use nerf_asset_cpu::Cpu;
use nerf_asset_tools::bake::{bake, BakeOptions};
use nerf_asset_tools::synth::{build_unbaked, SynthKind, SynthSpec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let threads: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let kind: SynthKind = args
        .get(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(SynthKind::Random);
    let cpu = Cpu::with_threads(threads)?;
    let spec = SynthSpec::new(kind, true);
    let t = Instant::now();
    let (asset, _) = build_unbaked(&spec)?;
    println!("build {kind} full: {:.2} s", t.elapsed().as_secs_f64());
    let c0 = cpu_seconds();
    let (_, r) = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?
        .install(|| {
            bake(
                &cpu,
                &asset,
                &spec.conventions,
                &BakeOptions::default(),
                &mut |_| {},
            )
        })?;
    let cpu_s = cpu_seconds() - c0;
    let n: usize = r.density_shape.iter().product();
    println!(
        "bake {kind} {:?} density on {threads} threads (simd {}): {:.2} s ({:.2} M nodes/s); {:?} distance (EDT): {:.2} s; occupied {} nodes",
        r.density_shape,
        cpu.simd(),
        r.density_seconds,
        n as f64 / r.density_seconds / 1e6,
        r.distance_shape,
        r.distance_seconds,
        r.occupied_nodes
    );
    println!(
        "process CPU time {cpu_s:.1} s: {:.1} s on {threads} unshared threads",
        cpu_s / threads as f64
    );
    Ok(())
}
