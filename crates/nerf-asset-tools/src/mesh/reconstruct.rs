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
use nerf_asset_core::{Backend, GridGeometry, Model};
use rayon::prelude::*;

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
    /// Most points per backend call.
    pub batch_points: usize,
    /// Evaluate the MLP only in blocks where the density grid can show something (SEMANTICS.md
    /// section 8 occupancy, dilated by one node); elsewhere the renderer skips the space, so
    /// it is outside. Off: the MLP is evaluated at every node (needed for an asset whose
    /// density grid was never baked).
    pub skip_empty: bool,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        ReconstructOptions {
            resolution: 256,
            target_faces: None,
            batch_points: 1 << 18,
            skip_empty: true,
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
        return Err(MeshError::Field("spatial MLP has no outputs".into()));
    }
    let field = |pts: &[Vec3]| -> Result<Vec<f32>, MeshError> {
        let s = backend.spatial(prepared, pts)?;
        if s.len() != pts.len() * stride {
            return Err(MeshError::Field(format!(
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
    let mask = density_mask(model, options.resolution);
    let mask: Option<&BlockMask<'_>> = if options.skip_empty {
        Some(&mask)
    } else {
        None
    };
    reconstruct_masked(
        model.bbox_min,
        model.bbox_max,
        options,
        field,
        mask,
        progress,
    )
}

/// Whether any node of a block (inclusive node range `lo..=hi`) may lie in occupied space.
type BlockMask<'a> = dyn Fn([usize; 3], [usize; 3]) -> bool + Sync + 'a;

/// The block mask of `model`'s density grid for a reconstruction grid of `n` nodes per axis:
/// true when a density node with `q >= q_tau` lies around any point of the block dilated by
/// one node (so every edge leaving an occupied node has both ends evaluated). The density
/// index range is widened by one more node per side to absorb f32 rounding: conservative.
fn density_mask(model: &Model, n: usize) -> impl Fn([usize; 3], [usize; 3]) -> bool + Sync + '_ {
    let geo = GridGeometry {
        shape: model.density.shape,
        order: model.conventions.grid_order,
        align: model.conventions.grid_align,
        bbox_min: model.bbox_min,
        bbox_max: model.bbox_max,
    };
    let (bbox_min, extent) = (model.bbox_min, model.bbox_max - model.bbox_min);
    let inv = 1.0 / (n.max(2) - 1) as f32;
    let q_tau = model.q_tau;
    let data = &model.density.data;
    move |lo: [usize; 3], hi: [usize; 3]| {
        if q_tau > 255 || data.len() != geo.len() {
            return q_tau <= 255;
        }
        let node = |i: [usize; 3]| {
            bbox_min + Vec3::new(i[0] as f32, i[1] as f32, i[2] as f32) * inv * extent
        };
        let gmin = geo.continuous_index(node(lo.map(|i| i.saturating_sub(1))));
        let gmax = geo.continuous_index(node(hi.map(|i| (i + 1).min(n - 1))));
        let range = |a: usize| {
            let first = (gmin[a].floor() as usize).saturating_sub(1);
            let last = (gmax[a].floor() as usize + 2).min(geo.shape[a] - 1);
            first..=last
        };
        for i in range(0) {
            for j in range(1) {
                for k in range(2) {
                    if u32::from(data[geo.index([i, j, k])]) >= q_tau {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Reconstructs the zero level set of `field` (positive = inside) over the bbox: the
/// backend-independent core of [`reconstruct`], also used with analytic fields in tests.
/// Every node is evaluated (`skip_empty` needs a density grid and does not apply).
pub fn reconstruct_field(
    bbox_min: Vec3,
    bbox_max: Vec3,
    options: &ReconstructOptions,
    field: impl FnMut(&[Vec3]) -> Result<Vec<f32>, MeshError>,
    progress: &mut dyn FnMut(Progress),
) -> Result<TriMesh, MeshError> {
    reconstruct_masked(bbox_min, bbox_max, options, field, None, progress)
}

fn reconstruct_masked(
    bbox_min: Vec3,
    bbox_max: Vec3,
    options: &ReconstructOptions,
    mut field: impl FnMut(&[Vec3]) -> Result<Vec<f32>, MeshError>,
    mask: Option<&BlockMask<'_>>,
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
        mask,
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

/// Nodes per block edge of the evaluation mask.
const BLOCK: usize = 8;

/// Samples `field` at the `n^3` nodes into the padded array, x fastest, holding the negated
/// field (the crate's convention: negative = inside) and `OUTSIDE` in the padding and in the
/// blocks `mask` rules out. Work goes by layers of `BLOCK` z-slabs; within a layer the active
/// blocks' points are evaluated in calls of at most `batch_points`.
fn sample(
    bbox_min: Vec3,
    extent: Vec3,
    n: usize,
    batch_points: usize,
    field: &mut FieldFn<'_>,
    mask: Option<&BlockMask<'_>>,
    progress: &mut dyn FnMut(Progress),
) -> Result<Vec<f32>, MeshError> {
    let p = padded(n);
    let mut sdf = vec![OUTSIDE; p * p * p];
    let inv = 1.0 / (n - 1) as f32;
    // SEMANTICS.md section 8 node positions (`grid_align: node`).
    let coord: Vec<Vec3> = (0..n)
        .map(|i| bbox_min + Vec3::splat(i as f32 * inv) * extent)
        .collect();
    let nb = n.div_ceil(BLOCK);
    let span = |b: usize| b * BLOCK..((b + 1) * BLOCK).min(n);
    let batch_points = batch_points.max(1);
    let mut pts = Vec::new();
    let mut dst = Vec::new();
    progress(Progress {
        stage: Stage::Sample,
        done: 0,
        total: n as u64,
    });
    for bz in 0..nb {
        let zs = span(bz);
        let active: Vec<(usize, usize)> = (0..nb * nb)
            .into_par_iter()
            .map(|b| (b / nb, b % nb))
            .filter(|&(by, bx)| {
                mask.is_none_or(|m| {
                    let (x, y) = (span(bx), span(by));
                    m(
                        [x.start, y.start, zs.start],
                        [x.end - 1, y.end - 1, zs.end - 1],
                    )
                })
            })
            .collect();
        pts.clear();
        dst.clear();
        for &(by, bx) in &active {
            for k in zs.clone() {
                for j in span(by) {
                    let row = ((k + 1) * p + (j + 1)) * p + 1;
                    for i in span(bx) {
                        pts.push(Vec3::new(coord[i].x, coord[j].y, coord[k].z));
                        dst.push(row + i);
                    }
                }
            }
        }
        for (chunk, idx) in pts.chunks(batch_points).zip(dst.chunks(batch_points)) {
            let values = field(chunk)?;
            if values.len() != chunk.len() {
                return Err(MeshError::Field(format!(
                    "field returned {} values for {} points",
                    values.len(),
                    chunk.len()
                )));
            }
            for (&d, &val) in idx.iter().zip(&values) {
                // NaN would poison the vertex interpolation: count it as outside.
                sdf[d] = if val.is_nan() { OUTSIDE } else { -val };
            }
        }
        progress(Progress {
            stage: Stage::Sample,
            done: zs.end as u64,
            total: n as u64,
        });
    }
    Ok(sdf)
}
