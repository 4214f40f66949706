//! `fit_mesh`: a mesh file distilled into a complete asset and scored on held-out views, the
//! one call behind `nerf-asset fit mesh` and the Python `fit_mesh` (front ends only parse,
//! show progress and write).

use std::path::Path;

use nerf_asset::{Conventions, Engine};
use nerf_asset_format::Asset;

use crate::coarse;
use crate::distill::{fit_surface, Appearance, FitControl, FitOptions, FitReport};
use crate::error::FitError;
use crate::eval;
use crate::mesh::Mesh;
use crate::mesh_oracle::{self, MeshOracle};

/// The held-out evaluation of a fit: `views` orbit views of `size` x `size` pixels
/// ([`eval::orbit_views`] around the asset's default orbit), the asset through the engine
/// against the mesh's reference render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldOut {
    pub views: u32,
    pub size: u32,
}

/// The held-out views' size goes through the engine's frame checks before any training (an
/// absurd size would otherwise allocate without bound after minutes of work).
fn check_held_out(h: HeldOut) -> Result<(), FitError> {
    nerf_asset::FrameRequest {
        camera: nerf_asset::core::camera::CameraRequest {
            width: h.size,
            height: h.size,
            ..Default::default()
        },
        ..Default::default()
    }
    .check()
    .map_err(|e| FitError::Options(format!("held-out views: {e}")))
}

/// Mean scores of the held-out views.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HeldOutScore {
    pub views: u32,
    pub size: u32,
    pub psnr: f64,
    pub ssim: f64,
    pub seconds: f64,
}

/// What [`fit_mesh`] produced.
#[derive(Debug, Clone)]
pub struct MeshFit {
    pub asset: Asset,
    pub report: FitReport,
    pub held_out: Option<HeldOutScore>,
}

/// Reads the mesh at `path`, distils it under `opt` and scores the result on `held_out`.
pub fn fit_mesh(
    path: &Path,
    opt: &FitOptions,
    held_out: Option<HeldOut>,
    control: &FitControl,
) -> Result<MeshFit, FitError> {
    if let Some(h) = held_out.filter(|h| h.views > 0) {
        check_held_out(h)?;
    }
    let mesh = Mesh::open(path)?;
    // Before training: a mesh whose coordinates f16 cannot store fails now, not after it.
    let coarse = coarse::coarse_mesh(&mesh.positions, &mesh.triangles, coarse::MAX_FACES)
        .map_err(|e| FitError::Source(format!("{}: the coarse mesh: {e}", path.display())))?;
    let appearance = match opt.appearance {
        Appearance::Unlit => mesh_oracle::Appearance::Unlit,
        Appearance::Lit => mesh_oracle::Appearance::Lit,
    };
    let oracle = MeshOracle::new(mesh, appearance);
    let (mut asset, report) = fit_surface(&oracle, opt, control)?;
    asset.mesh = Some(coarse);
    let held_out = match held_out {
        Some(h) if h.views > 0 => {
            let t = std::time::Instant::now();
            let mut scene = Engine::cpu().prepare(&asset, &Conventions::default())?;
            let views = eval::orbit_views(&scene.default_orbit(), h.views, h.size, h.size);
            let options = scene.default_options();
            let r = eval::evaluate_mesh(&mut scene, &oracle, &views, &options, false)?;
            Some(HeldOutScore {
                views: h.views,
                size: h.size,
                psnr: r.mean_psnr(),
                ssim: r.mean_ssim(),
                seconds: t.elapsed().as_secs_f64(),
            })
        }
        _ => None,
    };
    Ok(MeshFit {
        asset,
        report,
        held_out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coarse;
    use crate::distill::Budget;
    use crate::net::Preset;
    use crate::procedural::checker_sphere;

    #[test]
    fn an_absurd_held_out_size_is_refused_before_the_mesh_is_read() {
        // The path does not exist: the size check must answer first, naming the views.
        let e = fit_mesh(
            Path::new("never-read.glb"),
            &FitOptions::preset(Preset::Small),
            Some(HeldOut {
                views: 1,
                size: 100_000,
            }),
            &FitControl::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("held-out views"), "{e}");
        assert!(e.to_string().contains("100000"), "{e}");
    }

    #[test]
    fn a_procedural_glb_fits_validates_and_scores_on_held_out_views() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ball.glb");
        std::fs::write(&path, checker_sphere(0.5, 16, 32).to_glb()).unwrap();
        let mut opt = FitOptions::preset(Preset::Small);
        opt.budget = Budget::Steps(40);
        opt.batch = 2048;
        opt.density_shape = [48; 3];
        opt.distance_shape = [24; 3];
        let fit = fit_mesh(
            &path,
            &opt,
            Some(HeldOut { views: 2, size: 32 }),
            &FitControl::default(),
        )
        .unwrap();
        let v = nerf_asset_format::validate_asset(&fit.asset, 0);
        assert!(!v.has_errors(), "{:?}", v.errors().collect::<Vec<_>>());
        // The coarse mesh: the input (under the bound already) on the surface, in the bbox.
        let m = fit.asset.mesh.as_ref().expect("a coarse mesh");
        assert!(!m.faces.is_empty() && m.faces.len() / 3 <= coarse::MAX_FACES);
        let (lo, hi) = (
            fit.asset.optional.bbox_min_xzy.unwrap(),
            fit.asset.optional.bbox_max_xzy.unwrap(),
        );
        for p in m.verts.chunks(3) {
            let p = glam::Vec3::new(p[0].to_f32(), p[1].to_f32(), p[2].to_f32());
            // f16 keeps 11 bits: 0.5 within 2.5e-4.
            assert!((p.length() - 0.5).abs() < 1e-3, "{p} off the sphere");
            assert!(p.cmpge(lo.into()).all() && p.cmple(hi.into()).all(), "{p}");
        }
        assert!(m
            .faces
            .iter()
            .all(|&i| i >= 0 && (i as usize) < m.verts.len() / 3));
        let h = fit.held_out.unwrap();
        // 40 steps give a blurred ball: measured 15.1 dB / SSIM 0.24 (seeded, and the same
        // on any thread count); the floors leave 2 dB and 0.08 for other CPUs' libm.
        assert!(h.psnr > 13.0 && h.ssim > 0.16, "{h:?}");
        let missing = fit_mesh(
            &dir.path().join("missing.glb"),
            &opt,
            None,
            &FitControl::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(missing.contains("missing.glb"), "{missing}");
    }
}
