//! Surface reconstruction from the density field (SEMANTICS.md section 8).
//!
//! The spatial MLP's raw output 0 is sampled at the `N^3` nodes of a node-aligned grid over
//! the bbox (`bbox_min + (i, j, k) / (N - 1) * extent`, the `grid_align: node` positions),
//! through [`Backend::spatial`] in batches of whole z-slabs, so every backend can do it. A
//! point is occupied when `exp(min(s0, 15)) > sigma_threshold`, i.e. `min(s0, 15) > tau` with
//! `tau = ln(sigma_threshold)`; the zero set of `s0 - tau` is extracted (of `min(s0, 15) - tau`
//! when `tau >= 15`: the same occupancy, and the unclamped value interpolates better).
//!
//! Extraction uses Naive Surface Nets from the `fast-surface-nets` crate: it is maintained,
//! fast (tens of millions of triangles per second), has no dependencies beyond glam/ndshape,
//! and being a dual method it emits one shared vertex per surface cell, so the mesh comes out
//! indexed. The sampled volume is padded with one layer of "outside" on every side, so a
//! surface that reaches the bbox is closed there and closed shapes give watertight meshes
//! (every edge in an even number of faces; exactly two unless a cell face is ambiguous, which
//! a smooth field at a fine resolution does not produce). Vertices lie inside the cell whose
//! corners straddle the surface, so within one cell diagonal of the true surface.
//!
//! Memory: 8 bytes per padded voxel (the field and the crate's vertex map), so resolution
//! 256 needs 140 MB and the cap [`MAX_RESOLUTION`] = 1024 about 8.7 GB.

use fast_surface_nets::ndshape::RuntimeShape;
use fast_surface_nets::{surface_nets, SurfaceNetsBuffer};
use glam::Vec3;
use nerf_asset_core::{Backend, Model};

use super::simplify::simplify;
use super::tri::TriMesh;
use super::MeshError;

/// Largest accepted `resolution` (nodes per axis); see the module docs for memory.
pub const MAX_RESOLUTION: usize = 1024;

/// SEMANTICS.md section 5: density is `exp(min(s0, 15))`, so s0 above 15 is all the same.
const S0_CLAMP: f32 = 15.0;

/// Value of the padding layer: far outside, so surfaces at the bbox close on its faces.
const OUTSIDE: f32 = 1.0e6;

/// A sampled scalar field: one value per point, positive inside.
type FieldFn<'a> = dyn FnMut(&[Vec3]) -> Result<Vec<f32>, MeshError> + 'a;

/// What [`reconstruct`] does.
#[derive(Debug, Clone, PartialEq)]
pub struct ReconstructOptions {
    /// Grid nodes per axis over the bbox, in `[2, MAX_RESOLUTION]`.
    pub resolution: usize,
    /// Simplify to at most this many faces (meshoptimizer); `None` keeps the full mesh.
    pub target_faces: Option<usize>,
    /// Points per backend call (rounded to whole z-slabs).
    pub batch_points: usize,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        ReconstructOptions {
            resolution: 256,
            target_faces: None,
            batch_points: 1 << 18,
        }
    }
}

/// Which part of the work a [`Progress`] report is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Evaluating the field; `done`/`total` count z-slabs.
    Sample,
    /// Surface nets, welding.
    Extract,
    /// Simplification to the target face count.
    Simplify,
}

/// A progress report: `done` of `total` units of `stage`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub stage: Stage,
    pub done: u64,
    pub total: u64,
}

/// Reconstructs the surface of `model` (prepared for `backend` as `prepared`).
pub fn reconstruct<B: Backend>(
    backend: &B,
    prepared: &B::Model,
    model: &Model,
    options: &ReconstructOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<TriMesh, MeshError> {
    let tau = model.sigma_threshold.ln();
    let stride = model.spatial_outputs();
    if stride == 0 {
        return Err(MeshError::Backend("spatial MLP has no outputs".into()));
    }
    let field = |pts: &[Vec3]| -> Result<Vec<f32>, MeshError> {
        let s = backend
            .spatial(prepared, pts)
            .map_err(|e| MeshError::Backend(e.to_string()))?;
        if s.len() != pts.len() * stride {
            return Err(MeshError::Backend(format!(
                "backend {} returned {} spatial values for {} points of stride {stride}",
                backend.name(),
                s.len(),
                pts.len()
            )));
        }
        // min(s0, 15) > tau and s0 > tau agree whenever tau < 15; the unclamped s0 is the
        // better interpolant (the clamp flattens the field just inside the surface).
        Ok(if tau < S0_CLAMP {
            s.chunks_exact(stride).map(|o| o[0] - tau).collect()
        } else {
            s.chunks_exact(stride)
                .map(|o| o[0].min(S0_CLAMP) - tau)
                .collect()
        })
    };
    reconstruct_field(model.bbox_min, model.bbox_max, options, field, progress)
}

/// Reconstructs the zero level set of `field` (positive = inside) over the bbox: the
/// backend-independent core of [`reconstruct`], also used with analytic fields in tests.
pub fn reconstruct_field(
    bbox_min: Vec3,
    bbox_max: Vec3,
    options: &ReconstructOptions,
    mut field: impl FnMut(&[Vec3]) -> Result<Vec<f32>, MeshError>,
    progress: &mut dyn FnMut(Progress),
) -> Result<TriMesh, MeshError> {
    let n = options.resolution;
    if !(2..=MAX_RESOLUTION).contains(&n) {
        return Err(MeshError::Option(format!(
            "resolution {n} outside [2, {MAX_RESOLUTION}]"
        )));
    }
    if options.target_faces == Some(0) {
        return Err(MeshError::Option("target faces must be at least 1".into()));
    }
    let extent = bbox_max - bbox_min;
    if !(extent.min_element() > 0.0 && extent.is_finite() && bbox_min.is_finite()) {
        return Err(MeshError::Option(format!(
            "bbox {bbox_min} .. {bbox_max} is empty or not finite"
        )));
    }
    let sdf = sample(
        bbox_min,
        extent,
        n,
        options.batch_points,
        &mut field,
        progress,
    )?;

    progress(Progress {
        stage: Stage::Extract,
        done: 0,
        total: 1,
    });
    let p = padded(n) as u32;
    let mut buffer = SurfaceNetsBuffer::default();
    surface_nets(
        &sdf,
        &RuntimeShape::<u32, 3>::new([p, p, p]),
        [0; 3],
        [p - 1; 3],
        &mut buffer,
    );
    drop(sdf);
    let cell = extent / (n - 1) as f32;
    let mut mesh = TriMesh {
        // Array coordinate a (padding included) is node a - 1; clamp the rounding at the bbox.
        positions: buffer
            .positions
            .iter()
            .map(|&a| {
                (bbox_min + (Vec3::from_array(a) - Vec3::ONE) * cell)
                    .clamp(bbox_min, bbox_max)
                    .to_array()
            })
            .collect(),
        // fast-surface-nets winds faces counter-clockwise seen from the positive (outside)
        // side of its field, as glTF front faces are (a test checks the signed volume).
        faces: buffer
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect(),
    };
    drop(buffer);
    mesh.quantize_f16();
    mesh.weld();
    progress(Progress {
        stage: Stage::Extract,
        done: 1,
        total: 1,
    });

    if let Some(target) = options.target_faces {
        if mesh.face_count() > target {
            progress(Progress {
                stage: Stage::Simplify,
                done: 0,
                total: 1,
            });
            mesh = simplify(&mesh, target)?;
            progress(Progress {
                stage: Stage::Simplify,
                done: 1,
                total: 1,
            });
        }
    }
    Ok(mesh)
}

/// Side of the padded sample array: node `i` of the grid is array index `i + 1`, with one
/// layer of padding below and two above. fast-surface-nets makes no quads for the edges that
/// leave its last cell layer (so chunks can be stitched); the second layer puts only
/// padding-to-padding edges there.
fn padded(n: usize) -> usize {
    n + 3
}

/// Samples `field` at the `n^3` nodes into the padded array, x fastest, holding the negated
/// field (the crate's convention: negative = inside) and `OUTSIDE` in the padding.
fn sample(
    bbox_min: Vec3,
    extent: Vec3,
    n: usize,
    batch_points: usize,
    field: &mut FieldFn<'_>,
    progress: &mut dyn FnMut(Progress),
) -> Result<Vec<f32>, MeshError> {
    let p = padded(n);
    let mut sdf = vec![OUTSIDE; p * p * p];
    let inv = 1.0 / (n - 1) as f32;
    // SEMANTICS.md section 8 node positions, computed per axis in the same order.
    let coord: Vec<Vec3> = (0..n)
        .map(|i| {
            let t = i as f32 * inv;
            bbox_min + Vec3::splat(t) * extent
        })
        .collect();
    let slabs_per_batch = (batch_points / (n * n)).max(1);
    let mut pts = Vec::with_capacity(slabs_per_batch * n * n);
    let mut k0 = 0;
    progress(Progress {
        stage: Stage::Sample,
        done: 0,
        total: n as u64,
    });
    while k0 < n {
        let k1 = (k0 + slabs_per_batch).min(n);
        pts.clear();
        for k in k0..k1 {
            for j in 0..n {
                for i in 0..n {
                    pts.push(Vec3::new(coord[i].x, coord[j].y, coord[k].z));
                }
            }
        }
        let values = field(&pts)?;
        if values.len() != pts.len() {
            return Err(MeshError::Backend(format!(
                "field returned {} values for {} points",
                values.len(),
                pts.len()
            )));
        }
        let mut v = values.iter();
        for k in k0..k1 {
            for j in 0..n {
                let row = ((k + 1) * p + (j + 1)) * p + 1;
                for (dst, &val) in sdf[row..row + n].iter_mut().zip(&mut v) {
                    // NaN would poison the vertex interpolation: count it as outside.
                    *dst = if val.is_nan() { OUTSIDE } else { -val };
                }
            }
        }
        k0 = k1;
        progress(Progress {
            stage: Stage::Sample,
            done: k0 as u64,
            total: n as u64,
        });
    }
    Ok(sdf)
}
