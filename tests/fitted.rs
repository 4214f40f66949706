//! The differential suite on a trained network: the committed fixture
//! fixtures/valid/checker-fit.gltf (the trainer's distillation of the procedural checker
//! sphere, written by `cargo xtask gen-fixtures`). Unlike the formula assets it has many
//! network samples per ray and high-frequency colour: every stage at random points, the
//! density nodes, and renders from random orbit cameras with the options varied, CPU vs
//! wgpu within SEMANTICS.md section 14.

use std::path::PathBuf;

use nerf_asset_core::{Backend, Camera, Conventions, Model, RenderOptions};
use nerf_asset_cpu::Cpu;
use nerf_asset_format::Document;
use nerf_asset_tests::assets;
use nerf_asset_tests::gpu::wgpu_for;
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

use crate::differential::{
    camera_strategy, cases, orbit_camera, render_agrees, stages_agree_on, RenderCase, MIN_CONTENT,
};

/// Random render cases (each a few frames of at most 65 x 16 pixels on lavapipe).
const RENDER_CASES: u32 = 12;

fn fitted_asset() -> nerf_asset_core::Asset {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/valid/checker-fit.gltf");
    let loaded = Document::from_path(&path, &Default::default()).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (cargo xtask gen-fixtures writes it)",
            path.display()
        )
    });
    loaded.document.nodes[0].asset.clone()
}

#[test]
fn fitted_fixture_agrees_at_every_stage() {
    let Some(gpu) = wgpu_for("fitted::stages") else {
        return;
    };
    let cpu = Cpu::new();
    let asset = fitted_asset();
    let conv = Conventions::default();
    let m = Model::new(&asset, &conv).unwrap();
    let (cm, gm) = (cpu.prepare(&m).unwrap(), gpu.prepare(&m).unwrap());
    let pts = assets::points(5, 4096, m.bbox_min, m.bbox_max, 0.1);
    stages_agree_on(
        &cpu,
        &gpu,
        &cm,
        &gm,
        &m,
        &pts,
        5,
        [32; 3],
        "fitted checker sphere",
    )
    .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn fitted_fixture_is_trained_content() {
    // What makes this fixture worth having: the default view shows the object and its rays
    // evaluate the network several times each (the formula assets: about one sample a ray).
    let cpu = Cpu::new();
    let asset = fitted_asset();
    let m = Model::new(&asset, &Conventions::default()).unwrap();
    let cm = cpu.prepare(&m).unwrap();
    let orbit = nerf_asset_core::resolve_orbit(&asset, &Default::default()).0;
    let img = cpu
        .render(
            &cm,
            &Camera::orbit(&orbit, 48, 48),
            &RenderOptions::from_asset(&asset),
        )
        .unwrap();
    let drawn = img.rgba.chunks(4).filter(|px| px[3] > 0.5).count();
    assert!(
        drawn >= 48 * 48 / 10,
        "the fitted sphere covers {drawn} of {} pixels",
        48 * 48
    );
    let per_ray = img.stats.samples_evaluated as f64 / drawn as f64;
    assert!(
        per_ray >= 3.0,
        "{per_ray:.2} network samples per drawn ray: not trained-like content"
    );
}

#[test]
fn fitted_fixture_renders_agree_on_random_cameras_and_options() {
    let Some(gpu) = wgpu_for("fitted::render") else {
        return;
    };
    let cpu = Cpu::new();
    let asset = fitted_asset();
    let conv = Conventions::default();
    let mut runner = TestRunner::new(cases(
        "fitted::render",
        RENDER_CASES,
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/proptest-regressions/fitted-render.txt"
        ),
    ));
    // Farther than the random assets' cameras: the fitted sphere fills its box.
    let camera = camera_strategy(2.0..5.0);
    let opts = (
        prop_oneof![Just(1u32), Just(4)],
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
    );
    runner
        .run(&(camera, opts), |(camera, (spp, ds, os, depth))| {
            let cam = orbit_camera(camera);
            let mut o = RenderOptions::from_asset(&asset);
            o.spp = spp;
            o.distance_skip = ds;
            o.occupancy_skip = os;
            o.depth = depth;
            render_agrees(
                &cpu,
                &gpu,
                &RenderCase {
                    asset: &asset,
                    conv: &conv,
                    cam: &cam,
                    o: &o,
                    name: "fitted-render",
                    min_content: MIN_CONTENT,
                    reject_empty: true,
                },
            )
        })
        .unwrap_or_else(|e| panic!("{e}"));
}
