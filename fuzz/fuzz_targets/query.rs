//! Parse, build a `Model`, run the CPU query (and occupancy) at a few points: whatever loads
//! must never panic, at any point (NaN and infinite ones included) and under either set of
//! conventions.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nerf_asset_core::{Backend, Conventions, GridMode, Model, Vec3, Warp, WeightLayout};
use nerf_asset_cpu::Cpu;
use nerf_asset_format::Document;

fuzz_target!(|data: &[u8]| {
    let Ok(loaded) = Document::from_slice(data, &nerf_asset_fuzz::small_limits()) else {
        return;
    };
    let alt = Conventions {
        weight_layout: WeightLayout::ImporterTransposed,
        warp: Warp::Bbox,
        grid_mode: GridMode::Tcnn,
        ..Conventions::default()
    };
    let conventions = if data.len() % 2 == 0 {
        Conventions::default()
    } else {
        alt
    };
    let cpu = Cpu::new();
    // Sound inputs must be answered; hostile ones (NaN, infinite, huge points; zero, NaN,
    // denormal directions) may be refused with an error, never with a panic.
    let pts = [
        Vec3::ZERO,
        Vec3::splat(-1.0),
        Vec3::splat(1.0),
        Vec3::new(0.3, -0.7, 0.9),
    ];
    let dirs = [Vec3::X, Vec3::NEG_Z, Vec3::ONE, Vec3::new(0.2, 0.5, -0.1)];
    let hostile_pts = [
        Vec3::splat(1e30),
        Vec3::new(f32::NAN, 0.0, 0.0),
        Vec3::new(f32::INFINITY, f32::NEG_INFINITY, 0.0),
    ];
    let hostile_dirs = [
        Vec3::ZERO,
        Vec3::new(f32::NAN, 1.0, 0.0),
        Vec3::splat(1e-30),
    ];
    for node in &loaded.document.nodes {
        // A model that does not prepare is an error, not a panic.
        let Ok(model) = Model::new(&node.asset, &conventions) else {
            continue;
        };
        let Ok(prepared) = cpu.prepare(&model) else {
            continue;
        };
        cpu.query(&prepared, &pts, Some(&dirs))
            .expect("query at sound points and directions");
        cpu.occupancy(&prepared, &pts)
            .expect("occupancy at sound points");
        let _ = cpu.query(&prepared, &hostile_pts, None);
        let _ = cpu.query(&prepared, &pts[..3], Some(&hostile_dirs));
        let _ = cpu.occupancy(&prepared, &hostile_pts);
    }
});
