//! `fixtures/valid/checker-fit.gltf`: a trained network, so the backend comparison, the fuzz
//! seeds, the browser stage and the Python tests see what a producer writes (many samples per
//! ray, high-frequency colour), not only formula assets.
//!
//! Trained by `nerf_asset_fit` from its procedural checker sphere (`unlit`), with the small
//! preset's MLPs and a shrunk table (8 levels of 2^12 rows, resolutions 8..96) so the file
//! stays small (~500 KB), for a few hundred steps (~10 s). The two coarsest levels fit the
//! table unhashed: with every level hashed (2^11 rows from resolution 16) the collisions
//! left floaters all over the empty bbox.
//!
//! Deterministic: the seed is fixed, the trainer runs on its own pool of [`THREADS`] threads
//! (its results depend on the thread count, not on the machine: its AVX2 and generic paths
//! give the same bits), and the grids are baked on the CPU backend's generic path with one thread, as
//! the analytic fixtures are. Verified: the same bytes with 1 or 2 rayon threads, pinned to
//! one core, and with the CPU backend's SIMD off; what it still relies on is the toolchain and
//! libm's `expf` / `logf` (CI runs on this machine's image).

use anyhow::{Context, Result};
use nerf_asset_fit::distill::{self, Appearance, Budget, FitControl, FitOptions};
use nerf_asset_fit::export;
use nerf_asset_fit::net::{geometric_res, NetShape, Preset};
use nerf_asset_fit::procedural::checker_sphere;
use nerf_asset_fit::{coarse, mesh_oracle, Mesh, MeshOracle};
use nerf_asset_format::Asset;

/// The trainer's thread count (fixed: the fixture's bytes depend on it).
pub const THREADS: usize = 2;
pub const STEPS: u64 = 400;
pub const SEED: u64 = 0;

fn options() -> FitOptions {
    let mut opt = FitOptions::preset(Preset::Small);
    opt.shape = NetShape {
        table_size: 1 << 12,
        res: geometric_res(8, 8.0, 96.0),
        ..NetShape::small()
    };
    opt.budget = Budget::Steps(STEPS);
    opt.seed = SEED;
    opt.threads = THREADS;
    opt.appearance = Appearance::Unlit;
    opt.batch = 1 << 13;
    opt.density_shape = [64; 3];
    opt.distance_shape = [32; 3];
    opt
}

/// The fitted asset and the line its MANIFEST entry says it was made by.
pub fn asset() -> Result<(Asset, String)> {
    let mesh_src = checker_sphere(0.75, 24, 48);
    // The mesh reader takes files: the GLB goes through a temporary directory.
    let dir = tempfile::tempdir().context("a temporary directory for the mesh")?;
    let path = dir.path().join("checker-sphere.glb");
    std::fs::write(&path, mesh_src.to_glb())
        .with_context(|| format!("writing {}", path.display()))?;
    let mesh = Mesh::open(&path).with_context(|| format!("reading {}", path.display()))?;
    let coarse = coarse::coarse_mesh(&mesh.positions, &mesh.triangles, coarse::MAX_FACES)
        .context("the coarse mesh")?;
    let oracle = MeshOracle::new(mesh, mesh_oracle::Appearance::Unlit);
    let opt = options();
    let (net, frame, _) = distill::train(&oracle, &opt, &FitControl::default())
        .context("training the checker sphere")?;
    let cpu = nerf_asset_cpu::Cpu::with_threads(1)?.without_simd();
    let mut asset = export::export_on(&cpu, &net, &frame.export_options(&opt, None), &mut |_| {})
        .context("exporting the network and baking its grids")?;
    asset.mesh = Some(coarse);
    let s = &opt.shape;
    let made_by = format!(
        "nerf_asset_fit::distill::train on nerf_asset_fit::procedural::checker_sphere(0.75, 24, 48) (unlit): {} levels x {} rows x {} features, resolutions {:?}, MLPs {:?} / {:?}, {STEPS} steps of {} samples, seed {SEED}, {THREADS} trainer threads; grids {:?} / {:?} baked on the CPU backend (generic path, one thread); coarse mesh: the input welded",
        s.levels,
        s.table_size,
        s.features,
        s.res,
        s.spatial_widths,
        s.vdep_widths,
        opt.batch,
        opt.density_shape,
        opt.distance_shape,
    );
    Ok((asset, made_by))
}
