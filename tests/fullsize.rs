//! Full size (issue 16 item 4): the reference exporter's shapes (8 levels x 2^19 entries x 4
//! features, a 512^3 density grid, 128^3 distance grid), generated once under
//! target/fixtures-full/random-full.glb (the generator of `cargo xtask gen-fixtures --full`;
//! delete the file to regenerate) and compared CPU vs wgpu on a sample of points at every stage, density nodes
//! on a 24^3 sub-grid (the full grid is 134M network evaluations), and one small render.
//! The per-stage worst errors print as the compare table (`--nocapture`; BENCHMARKS.md).

use std::path::PathBuf;

use nerf_asset_core::{Backend, Camera, Conventions, Model, RenderOptions};
use nerf_asset_cpu::Cpu;
use nerf_asset_format::Document;
use nerf_asset_testkit::example::{example_asset, ExampleShape};
use nerf_asset_tests::assets;
use nerf_asset_tests::compare::content_fraction;
use nerf_asset_tests::gpu::wgpu_for;
use nerf_asset_tools::compare::{compare_asset, CompareOptions};

use crate::differential::{stages_agree_on, MIN_CONTENT};

/// The cached full-size asset (generated on first use, like `gen-fixtures --full`).
fn full_asset() -> nerf_asset_core::Asset {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fixtures-full");
    let path = dir.join("random-full.glb");
    if !path.exists() {
        std::fs::create_dir_all(&dir).unwrap();
        let doc = Document::from_asset(example_asset(&ExampleShape::full(), 7, true));
        // Published atomically, so a killed run leaves no half file; a concurrent run writes
        // the same bytes, so replacing its file is harmless.
        doc.write_path(&path, nerf_asset_format::Overwrite::Force)
            .unwrap();
    }
    let loaded = Document::from_path(&path, &Default::default())
        .unwrap_or_else(|e| panic!("{}: {e} (delete it to regenerate)", path.display()));
    loaded.document.nodes[0].asset.clone()
}

#[test]
fn full_size_asset_agrees_at_every_stage_and_in_a_render() {
    let Some(gpu) = wgpu_for("fullsize") else {
        return;
    };
    let cpu = Cpu::new();
    let asset = full_asset();
    assert_eq!(asset.hash_grid.shape, [8, 1 << 19, 4]);
    assert_eq!(asset.density.shape, [512; 3]);
    let conv = Conventions::default();
    let m = Model::new(&asset, &conv).unwrap();
    let (cm, gm) = (cpu.prepare(&m).unwrap(), gpu.prepare(&m).unwrap());
    let pts = assets::points(11, 4096, m.bbox_min, m.bbox_max, 0.1);
    stages_agree_on(
        &cpu,
        &gpu,
        &cm,
        &gm,
        &m,
        &pts,
        11,
        [24; 3],
        "full-size asset",
    )
    .unwrap_or_else(|e| panic!("{e}"));

    // The render must show something, or its agreement means nothing.
    let orbit = nerf_asset_core::resolve_orbit(&asset, &Default::default()).0;
    let cam = Camera::orbit(&orbit, 32, 24);
    let img = cpu
        .render(&cm, &cam, &RenderOptions::from_asset(&asset))
        .unwrap();
    let drawn = content_fraction(&img);
    assert!(
        drawn >= MIN_CONTENT,
        "the full-size render drew {:.1}%",
        drawn * 100.0
    );

    // Every stage's worst error against section 14 (compare's table), render 32 x 24.
    let o = CompareOptions {
        points: 4096,
        width: 32,
        height: 24,
        density_shape: Some([24; 3]),
        ..Default::default()
    };
    let (rows, _) = compare_asset(&cpu, &gpu, "random-full", &asset, &conv, &o).unwrap();
    let report = nerf_asset_tools::compare::CompareReport {
        backend_a: cpu.name(),
        backend_b: gpu.name(),
        options: nerf_asset_tools::compare::ReportOptions {
            points: o.points,
            width: o.width,
            height: o.height,
            seed: o.seed,
        },
        results: rows,
        images: vec![],
    };
    println!("{}", report.table());
    assert!(report.passed(), "{}", report.table());
}
