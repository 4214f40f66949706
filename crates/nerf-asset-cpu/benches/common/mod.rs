//! Shared bench inputs: a full-size seeded random asset and coherent / random point sets.
#![allow(dead_code)]

use glam::Vec3;
use nerf_asset_core::{Backend, Camera, Conventions, Model};
use nerf_asset_cpu::{Cpu, CpuModel};
use nerf_asset_testkit::shapes::{random_asset, Seeded, Shapes};

/// Points per measured batch.
pub const N: usize = 1 << 16;

pub fn cpu() -> Cpu {
    Cpu::with_threads(2).expect("thread pool")
}

/// Full-size random asset (8 x 524288 x 4 table, default MLPs), prepared.
pub fn full_random(cpu: &Cpu) -> CpuModel {
    let asset = random_asset(&Shapes::full(), 2026);
    cpu.prepare(&Model::new(&asset, &Conventions::default()).unwrap())
        .unwrap()
}

/// Ray-coherent points: 256 rays from the default camera, 256 consecutive march samples
/// (step dt = 2 sqrt(3) / 1000) each, starting where the ray enters the box. Also returns
/// the direction of each point's ray.
pub fn coherent(m: &CpuModel) -> (Vec<Vec3>, Vec<Vec3>) {
    let c = m.core();
    let cam = Camera::look_at(Vec3::new(1.0, -1.0, 1.414), Vec3::ZERO, 50.0, 800, 800);
    let mut rng = Seeded::new(7);
    let (mut pts, mut dirs) = (Vec::with_capacity(N), Vec::with_capacity(N));
    while pts.len() < N {
        let d = cam.ray_dir(rng.uniform(200.0, 600.0), rng.uniform(200.0, 600.0));
        let Some((t0, _)) = nerf_asset_core::ray::slab(cam.eye, d, c.bbox_min, c.bbox_max) else {
            continue;
        };
        for k in 0..256 {
            pts.push(cam.eye + (t0 + (k as f32 + 0.5) * c.dt) * d);
            dirs.push(d);
        }
    }
    (pts, dirs)
}

/// Uniformly random points in the box, random directions.
pub fn uniform(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = Seeded::new(8);
    let mut v = || {
        Vec3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        )
    };
    let pts: Vec<Vec3> = (0..n).map(|_| v()).collect();
    let dirs = (0..n).map(|_| v()).collect();
    (pts, dirs)
}
