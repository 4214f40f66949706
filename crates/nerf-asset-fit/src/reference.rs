//! The reference renderer: ray casts the source mesh through its BVH with the engine's camera
//! model (SEMANTICS.md section 10, `Camera::ray_dir`, the same stratified sub-samples), so its
//! image is comparable pixel for pixel with the engine's render of a fitted asset: same pixel
//! centres, an opaque surface gives alpha 1 and the surface colour, a miss alpha 0 and the
//! background. It shares nothing with the neural path.
//!
//! The colour is the oracle's display-referred colour (its [`crate::Appearance`]); the
//! engine's tone curve is the identity at an asset's default colour settings, which is how
//! fitted assets are written, so none is applied here.

use glam::Vec3;
use nerf_asset_core::{Camera, Image, RenderStats};
use rayon::prelude::*;

use crate::mesh_oracle::MeshOracle;

/// How the reference frame is rendered.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceOptions {
    /// Samples per pixel, a perfect square (stratified as the engine's).
    pub spp: u32,
    /// Linear-display background, as the engine's `RenderOptions::background`.
    pub background: [f32; 3],
}

impl Default for ReferenceOptions {
    fn default() -> ReferenceOptions {
        ReferenceOptions {
            spp: 1,
            background: [1.0; 3],
        }
    }
}

/// A request the reference renderer cannot honour.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReferenceError {
    #[error("spp {0} is not a positive perfect square")]
    Spp(u32),
    #[error("frame size {0} x {1} is empty")]
    Empty(u32, u32),
}

/// Renders the mesh at `cam`. Depth is the hit distance along the ray (0 where nothing was hit),
/// averaged over the hitting sub-samples.
pub fn render_reference(
    oracle: &MeshOracle,
    cam: &Camera,
    o: &ReferenceOptions,
) -> Result<Image, ReferenceError> {
    let n = (o.spp as f64).sqrt().round() as u32;
    if n == 0 || n * n != o.spp {
        return Err(ReferenceError::Spp(o.spp));
    }
    let (w, h) = (cam.width, cam.height);
    if w == 0 || h == 0 {
        return Err(ReferenceError::Empty(w, h));
    }
    let bg = Vec3::from_array(o.background);
    let mut rgba = vec![0.0f32; w as usize * h as usize * 4];
    let mut depth = vec![0.0f32; w as usize * h as usize];
    rgba.par_chunks_mut(w as usize * 4)
        .zip(depth.par_chunks_mut(w as usize))
        .enumerate()
        .for_each(|(py, (row, drow))| {
            for px in 0..w {
                let mut c = Vec3::ZERO;
                let mut a = 0.0f32;
                let mut dsum = 0.0f32;
                for sy in 0..n {
                    for sx in 0..n {
                        let (fx, fy) = nerf_asset_core::ray::subpixel(px, py as u32, sx, sy, n);
                        let d = cam.ray_dir(fx, fy);
                        match oracle.ray_cast(cam.eye, d, 0.0, f32::INFINITY) {
                            Some(hit) => {
                                c += oracle
                                    .shade(hit.tri, hit.bary, d)
                                    .clamp(Vec3::ZERO, Vec3::ONE);
                                a += 1.0;
                                dsum += hit.t;
                            }
                            None => c += bg.clamp(Vec3::ZERO, Vec3::ONE),
                        }
                    }
                }
                let k = o.spp as f32;
                let i = px as usize * 4;
                row[i..i + 3].copy_from_slice(&(c / k).to_array());
                row[i + 3] = a / k;
                drow[px as usize] = if a > 0.0 { dsum / a } else { 0.0 };
            }
        });
    Ok(Image {
        width: w,
        height: h,
        rgba,
        depth: Some(depth),
        stats: RenderStats {
            rays: w as u64 * h as u64 * o.spp as u64,
            ..RenderStats::default()
        },
    })
}
