//! Analytic scenes whose appearance is known in closed form: `sphere`, `two-spheres`,
//! `torus` and `highlight`.
//!
//! # Construction (shared by all four)
//! * **Geometry.** Level 0 of the hash grid is the *coarse level*. Its resolution `R` is the
//!   largest (starting from the shape's `res[0]`) for which writing a value at every vertex
//!   is collision-free under the conventions in force (`grid_mode`, `warp`, table size): no
//!   two vertices whose values differ share a table entry. Only "far-field" vertices (all
//!   carrying the same value vector) may share entries; this is what makes `tcnn` dense levels
//!   usable (their row ends alias the next row) and is verified in code
//!   ([`verify_coarse_level`]). Feature 0 at vertex `v` is `x0 = clamp(sdf(v) - bias, -a, a)`
//!   with `a = sqrt(3) h + 0.05` (`h` the vertex spacing in asset units), so every cell that
//!   can contain visible density has all 8 corners unclamped and the encoding *is* the
//!   trilinear interpolant of the signed distance. `bias` is the measured mean of that
//!   interpolant over the exact surface (trilinear interpolation overestimates a convex
//!   distance), so the interpolated zero set has the analytic mean radius.
//! * **Density.** The spatial MLP passes `x0` through ReLU hidden units as `x0 + a >= 0` and
//!   outputs `s0 = c0 - K x0` with `K =` [`DENSITY_SLOPE`] per asset unit and
//!   `c0 = ln(1 / dt)` (so `sigma dt = 1` exactly on the surface): sigma is `exp(15)` inside,
//!   `~0` outside, and the transition is thinner than a marching step.
//! * **Colour.** Diffuse logits are constants (`logit(colour)`), or affine in feature 1 for
//!   two-spheres. Without a view-dependent term the vdep MLP outputs a constant: `-30`
//!   (spec = 1e-13) under `additive`/`deferred`, `0` under `logit_sum` (so
//!   `sigmoid(s + v)` is the diffuse colour); every colour mode shows the same colour.
//! * **Other levels** are zero (small shapes, to compress well) or seeded noise of amplitude
//!   1e-3 (full shapes); every weight reading them is zero, so they change nothing.
//! * **Weights** are packed under the conventions' `weight_layout`, vertex values placed under
//!   its `grid_mode` and `warp`: the scene looks the same under any conventions.

use half::f16;
use nerf_asset_core::reference::{
    corner_vertex, corner_weight, level_coords, sigmoid, vertex_index,
};
use nerf_asset_core::{
    ColorMode, Conventions, FeatureActivation, GridMode, Model, UVec3, Vec3, Warp,
};
use nerf_asset_format::{Asset, Optional};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::assemble::{self, layer_dims, Logical};
use super::shape::SynthShape;
use crate::error::ToolsError;

/// Slope of the raw density against the signed distance, per asset unit.
pub const DENSITY_SLOPE: f32 = 1000.0;

/// `sphere`: radius 0.5 at the origin, constant diffuse colour, no view-dependent term.
pub const SPHERE_RADIUS: f32 = 0.5;
pub const SPHERE_COLOR: [f32; 3] = [0.8, 0.35, 0.2];

/// A coloured ball of the `two-spheres` scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ball {
    pub center: [f32; 3],
    pub radius: f32,
    pub color: [f32; 3],
}

/// `two-spheres`: a red ball on the +X side (slightly -Y, on the XY plane) and a blue ball on
/// the -X / +Y side raised in +Z, so that swapped axes, a flipped Z or a wrong azimuth sense
/// put the wrong colour in the wrong place.
pub const TWO_SPHERES: [Ball; 2] = [
    Ball {
        center: [0.5, -0.2, 0.0],
        radius: 0.25,
        color: [0.9, 0.15, 0.1],
    },
    Ball {
        center: [-0.4, 0.45, 0.25],
        radius: 0.25,
        color: [0.1, 0.3, 0.9],
    },
];

/// `torus`: around the Z axis, centred at the origin.
pub const TORUS_MAJOR: f32 = 0.45;
pub const TORUS_MINOR: f32 = 0.18;
pub const TORUS_COLOR: [f32; 3] = [0.85, 0.65, 0.2];

/// `highlight`: the sphere of radius 0.5 with base colour [`HIGHLIGHT_BASE`] and a
/// view-dependent highlight `H = relu(ALPHA act(n_x) - BETA sin(s d_x) + GAMMA)` where
/// `n_x = p_x / 0.5` (the x component of the surface normal, carried exactly by feature 1 since
/// it is linear in position), `d` the unit ray direction, `s = pi` under `dir_pi` else 1, `act`
/// the `feature_activation`. Colour: `min(base + sigmoid(KAPPA H + SPEC_OFFSET), 1)` under
/// `additive`/`deferred`, `sigmoid(logit(base) + KAPPA H)` under `logit_sum`. Seen from +X
/// (d ~ -X) it is a bright spot on the side facing the camera; from -X or +-Y it is absent.
pub const HIGHLIGHT_BASE: [f32; 3] = [0.25, 0.3, 0.6];
pub const HIGHLIGHT_ALPHA: f32 = 8.0;
pub const HIGHLIGHT_BETA: f32 = 4.0;
pub const HIGHLIGHT_GAMMA: f32 = -8.0;
pub const HIGHLIGHT_KAPPA: f32 = 3.5;
pub const HIGHLIGHT_SPEC_OFFSET: f32 = -10.0;

/// vdep output without a view-dependent term under `additive` / `deferred`.
const NO_SPEC_LOGIT: f32 = -30.0;
/// Steepness of the two-spheres colour selector per unit of distance difference.
const SELECTOR_SLOPE: f32 = 200.0;
/// Seed of the surface samples that measure the interpolation bias (fixed, so that
/// [`verify_coarse_level`] can re-derive every vertex value).
const BIAS_SEED: u64 = 0x5eed_b1a5;
const BIAS_SAMPLES: usize = 4096;
/// Lowest coarse resolution tried.
const MIN_COARSE_RES: u32 = 8;

/// The four analytic scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AnalyticKind {
    Sphere,
    TwoSpheres,
    Torus,
    Highlight,
}

fn logit(c: f32) -> f32 {
    (c / (1.0 - c)).ln()
}

fn ball_sdf(b: &Ball, p: Vec3) -> f32 {
    (p - Vec3::from(b.center)).length() - b.radius
}

impl AnalyticKind {
    pub const ALL: [AnalyticKind; 4] = [
        AnalyticKind::Sphere,
        AnalyticKind::TwoSpheres,
        AnalyticKind::Torus,
        AnalyticKind::Highlight,
    ];

    /// Exact signed distance to the scene's surface (negative inside).
    pub fn sdf(self, p: Vec3) -> f32 {
        match self {
            AnalyticKind::Sphere | AnalyticKind::Highlight => p.length() - SPHERE_RADIUS,
            AnalyticKind::TwoSpheres => {
                ball_sdf(&TWO_SPHERES[0], p).min(ball_sdf(&TWO_SPHERES[1], p))
            }
            AnalyticKind::Torus => {
                let q = glam::Vec2::new(glam::Vec2::new(p.x, p.y).length() - TORUS_MAJOR, p.z);
                q.length() - TORUS_MINOR
            }
        }
    }

    /// Whether feature 1 carries an attribute (colour selector or normal).
    fn has_attribute(self) -> bool {
        matches!(self, AnalyticKind::TwoSpheres | AnalyticKind::Highlight)
    }

    /// Feature 1 at a vertex that is not far field.
    fn attribute(self, p: Vec3) -> f32 {
        match self {
            AnalyticKind::TwoSpheres => (SELECTOR_SLOPE
                * (ball_sdf(&TWO_SPHERES[1], p) - ball_sdf(&TWO_SPHERES[0], p)))
            .clamp(-1.0, 1.0),
            AnalyticKind::Highlight => p.x / SPHERE_RADIUS,
            _ => 0.0,
        }
    }

    /// The closed-form colour of a sample at surface point `p` seen along unit direction `dir`
    /// (camera towards the sample) under `conventions`' `feature_activation`, `dir_pi` and
    /// `color_mode` (for `deferred` this is the per-pixel colour of a solid surface).
    pub fn expected_color(self, p: Vec3, dir: Vec3, conventions: &Conventions) -> [f32; 3] {
        match self {
            AnalyticKind::Sphere => SPHERE_COLOR,
            AnalyticKind::Torus => TORUS_COLOR,
            AnalyticKind::TwoSpheres => {
                if ball_sdf(&TWO_SPHERES[0], p) <= ball_sdf(&TWO_SPHERES[1], p) {
                    TWO_SPHERES[0].color
                } else {
                    TWO_SPHERES[1].color
                }
            }
            AnalyticKind::Highlight => {
                let d = dir.normalize_or_zero();
                let s = if conventions.dir_pi {
                    std::f32::consts::PI
                } else {
                    1.0
                };
                let n_x = p.x / SPHERE_RADIUS;
                let act = match conventions.feature_activation {
                    FeatureActivation::None => n_x,
                    FeatureActivation::Sigmoid => sigmoid(n_x),
                };
                let h = (HIGHLIGHT_ALPHA * act - HIGHLIGHT_BETA * (s * d.x).sin()
                    + HIGHLIGHT_GAMMA)
                    .max(0.0);
                HIGHLIGHT_BASE.map(|b| match conventions.color_mode {
                    ColorMode::LogitSum => sigmoid(logit(b) + HIGHLIGHT_KAPPA * h),
                    _ => (b + sigmoid(HIGHLIGHT_KAPPA * h + HIGHLIGHT_SPEC_OFFSET)).min(1.0),
                })
            }
        }
    }

    /// Numerical gradient of the sdf (unit length for an exact distance away from kinks).
    fn grad(self, p: Vec3) -> Vec3 {
        let e = 1e-4;
        let d = |v: Vec3| self.sdf(p + v) - self.sdf(p - v);
        Vec3::new(d(Vec3::X * e), d(Vec3::Y * e), d(Vec3::Z * e)) / (2.0 * e)
    }

    /// Seeded points on the exact surface (random points projected along the gradient).
    fn surface_samples(self, n: usize) -> Vec<Vec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(BIAS_SEED);
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let mut p = Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            for _ in 0..4 {
                p -= self.sdf(p) * self.grad(p);
            }
            if self.sdf(p).abs() < 1e-5 {
                out.push(p);
            }
        }
        out
    }
}

/// Where one level's vertices sit under the conventions in force (the coarse level here; every
/// level of [`super::demo`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct CoarseGeometry {
    pub(super) mode: GridMode,
    pub(super) res: u32,
    table_size: u32,
    warp: Warp,
    warp_bound: f32,
    bbox_min: Vec3,
    bbox_max: Vec3,
}

impl CoarseGeometry {
    /// Unit-cube coordinate of vertex coordinate `v` (inverse of `level_coords`).
    fn unit(&self, v: f32) -> f32 {
        let r = self.res as f32;
        match self.mode {
            GridMode::UniformHash => v / r,
            GridMode::Tcnn => (v - 0.5) / (r - 1.0).max(1.0),
        }
    }

    /// Asset-frame position of vertex `v` (the inverse warp; may lie outside the box).
    pub(super) fn position(&self, v: UVec3) -> Vec3 {
        let u = Vec3::new(
            self.unit(v.x as f32),
            self.unit(v.y as f32),
            self.unit(v.z as f32),
        );
        match self.warp {
            Warp::Bound => (u * 2.0 - Vec3::ONE) * self.warp_bound,
            Warp::Bbox => self.bbox_min + u * (self.bbox_max - self.bbox_min),
        }
    }

    pub(super) fn warp(&self, p: Vec3) -> Vec3 {
        let u = match self.warp {
            Warp::Bound => (p / self.warp_bound + Vec3::ONE) / 2.0,
            Warp::Bbox => (p - self.bbox_min) / (self.bbox_max - self.bbox_min),
        };
        u.clamp(Vec3::ZERO, Vec3::ONE)
    }

    /// Largest vertex spacing in asset units.
    pub(super) fn spacing(&self) -> f32 {
        let span = match self.warp {
            Warp::Bound => Vec3::splat(2.0 * self.warp_bound),
            Warp::Bbox => self.bbox_max - self.bbox_min,
        };
        let cells = match self.mode {
            GridMode::UniformHash => self.res as f32,
            GridMode::Tcnn => (self.res as f32 - 1.0).max(1.0),
        };
        span.max_element() / cells
    }

    pub(super) fn index(&self, v: UVec3) -> usize {
        vertex_index(self.mode, v, self.res, self.table_size) as usize
    }

    /// The table entries of the 8 corners around `p` and their trilinear weights, in corner
    /// order (SEMANTICS.md section 4).
    pub(super) fn corners(&self, p: Vec3) -> [(usize, f32); 8] {
        let (c, w) = level_coords(self.mode, self.warp(p), self.res);
        std::array::from_fn(|b| (self.index(corner_vertex(c, b)), corner_weight(w, b)))
    }

    /// Trilinear interpolant at `p` of a function given at vertex positions.
    fn interpolate(&self, p: Vec3, f: impl Fn(Vec3) -> f32) -> f32 {
        let (c, w) = level_coords(self.mode, self.warp(p), self.res);
        (0..8)
            .map(|b| corner_weight(w, b) * f(self.position(corner_vertex(c, b))))
            .sum()
    }
}

/// What the coarse level of an analytic asset is, as built and verified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoarseLevel {
    /// Its resolution (`hash_grid_res[0]`).
    pub res: u32,
    /// Vertices written, `(res + 1)^3`.
    pub vertices: u64,
    /// Vertices sharing a table entry with another vertex of the same (far-field) value.
    pub shared_entries: u64,
    /// The measured interpolation bias subtracted from the signed distance.
    pub sdf_bias: f32,
    /// The clamp `a` of feature 0.
    pub clamp: f32,
}

/// Per-vertex value vector (features 0 and 1) of the construction, as f16 bits.
fn vertex_value(kind: AnalyticKind, p: Vec3, a: f32, bias: f32) -> [u16; 2] {
    let d = kind.sdf(p) - bias;
    let v = if d >= a {
        [a, 0.0]
    } else {
        [d.max(-a), kind.attribute(p)]
    };
    v.map(|x| f16::from_f32(x).to_bits())
}

/// Tries resolution `res`: returns the level-0 table (features 0 and 1 as f16 bits, entry-major)
/// or why it does not work.
fn try_level(
    kind: AnalyticKind,
    g: &CoarseGeometry,
) -> Result<(Vec<[u16; 2]>, CoarseLevel), String> {
    let a = 3f32.sqrt() * g.spacing() + 0.05;
    let samples = kind.surface_samples(BIAS_SAMPLES);
    let bias = samples
        .iter()
        .map(|&p| g.interpolate(p, |q| kind.sdf(q)) as f64)
        .sum::<f64>() as f32
        / samples.len() as f32;
    let t = g.table_size as usize;
    let mut entries: Vec<Option<[u16; 2]>> = vec![None; t];
    let mut shared = 0u64;
    let n = g.res + 1;
    for x in 0..n {
        for y in 0..n {
            for z in 0..n {
                let v = UVec3::new(x, y, z);
                let p = g.position(v);
                let val = vertex_value(kind, p, a, bias);
                if kind == AnalyticKind::TwoSpheres
                    && kind.sdf(p) - bias < a
                    && f16::from_bits(val[1]).to_f32().abs() != 1.0
                {
                    return Err(format!(
                        "vertex {v} near both balls: the colour selector is not exact at resolution {}",
                        g.res
                    ));
                }
                let e = &mut entries[g.index(v)];
                match e {
                    None => *e = Some(val),
                    Some(old) if *old == val => shared += 1,
                    Some(_) => {
                        return Err(format!(
                        "vertex {v} collides with a vertex of a different value at resolution {}",
                        g.res
                    ))
                    }
                }
            }
        }
    }
    let table = entries.into_iter().map(|e| e.unwrap_or([0, 0])).collect();
    Ok((
        table,
        CoarseLevel {
            res: g.res,
            vertices: (n as u64).pow(3),
            shared_entries: shared,
            sdf_bias: bias,
            clamp: a,
        },
    ))
}

pub(super) fn geometry(
    model_like: (&Conventions, f32, Vec3, Vec3),
    res: u32,
    table_size: usize,
) -> CoarseGeometry {
    let (c, warp_bound, bbox_min, bbox_max) = model_like;
    CoarseGeometry {
        mode: c.grid_mode,
        res,
        table_size: table_size as u32,
        warp: c.warp,
        warp_bound,
        bbox_min,
        bbox_max,
    }
}

/// Builds an analytic asset (placeholder grids; bake them with [`crate::bake`]).
/// `noise_seed`: `Some` fills the other levels with seeded noise of amplitude 1e-3, `None`
/// leaves them zero.
pub fn build(
    kind: AnalyticKind,
    shape: &SynthShape,
    noise_seed: Option<u64>,
    conventions: &Conventions,
) -> Result<(Asset, CoarseLevel), ToolsError> {
    shape.validate()?;
    let err = |m: String| ToolsError::Synth(format!("{}: {m}", kind_name(kind)));
    let channels = if kind.has_attribute() { 2 } else { 1 };
    if shape.features < channels {
        return Err(err(format!("needs at least {channels} features per level")));
    }
    let hidden_min = shape.spatial_widths[..shape.spatial_widths.len() - 1]
        .iter()
        .min()
        .copied()
        .unwrap_or(usize::MAX);
    if hidden_min < channels {
        return Err(err(format!(
            "spatial hidden layers need at least {channels} units"
        )));
    }
    if kind == AnalyticKind::Highlight
        && (shape.spatial_features() < 1
            || shape.viewdir_pos_freq < 1
            || shape.vdep_widths.len() < 2)
    {
        return Err(err(
            "needs a spatial feature, a direction frequency and a hidden vdep layer".into(),
        ));
    }
    // Analytic assets keep the default bbox and warp bound (both absent from the file).
    let bbox_min = Vec3::from(nerf_asset_format::defaults::BBOX_MIN);
    let bbox_max = Vec3::from(nerf_asset_format::defaults::BBOX_MAX);
    let warp_bound = nerf_asset_format::defaults::WARP_BOUND;
    let mut failures = Vec::new();
    let mut found = None;
    for res in (MIN_COARSE_RES..=shape.res[0].max(MIN_COARSE_RES)).rev() {
        let g = geometry(
            (conventions, warp_bound, bbox_min, bbox_max),
            res,
            shape.table_size,
        );
        match try_level(kind, &g) {
            Ok(ok) => {
                found = Some(ok);
                break;
            }
            Err(e) => failures.push(e),
        }
    }
    let (level0, coarse) = found.ok_or_else(|| {
        err(format!(
            "no collision-free coarse level in [{MIN_COARSE_RES}, {}] for table size {}: {}",
            shape.res[0],
            shape.table_size,
            failures.last().cloned().unwrap_or_default()
        ))
    })?;

    // The table: level 0 from the construction, other levels zero or noise.
    let (t, f) = (shape.table_size, shape.features);
    let mut table = vec![f16::ZERO; shape.levels * t * f];
    for (e, val) in level0.iter().enumerate() {
        table[e * f] = f16::from_bits(val[0]);
        table[e * f + 1.min(f - 1)] = if f > 1 {
            f16::from_bits(val[1])
        } else {
            table[e * f]
        };
    }
    if let Some(seed) = noise_seed {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for v in table[t * f..].iter_mut() {
            *v = f16::from_f32(rng.gen_range(-1e-3..1e-3));
        }
    }
    let mut res = shape.res.clone();
    res[0] = coarse.res;

    // Channel values, offsets making them non-negative for the ReLU hidden units.
    let a = coarse.clamp;
    let x1_max = level0
        .iter()
        .map(|v| f16::from_bits(v[1]).to_f32().abs())
        .fold(0.0f32, f32::max);
    let offsets = [a, x1_max + 1.0];
    let dt = (bbox_max - bbox_min).length() / nerf_asset_core::model::MARCH_STEPS;
    let c0 = (1.0 / dt).ln();
    let n_out = *shape.spatial_widths.last().unwrap_or(&4);
    // Targets: out[o] = sum_j amat[o][j] x_j + cvec[o].
    let mut amat = vec![[0.0f32; 2]; n_out];
    let mut cvec = vec![0.0f32; n_out];
    amat[0][0] = -DENSITY_SLOPE;
    cvec[0] = c0;
    match kind {
        AnalyticKind::TwoSpheres => {
            for ch in 0..3 {
                let (la, lb) = (
                    logit(TWO_SPHERES[0].color[ch]),
                    logit(TWO_SPHERES[1].color[ch]),
                );
                cvec[1 + ch] = (la + lb) / 2.0;
                amat[1 + ch][1] = (la - lb) / 2.0;
            }
        }
        _ => {
            let col = match kind {
                AnalyticKind::Sphere => SPHERE_COLOR,
                AnalyticKind::Torus => TORUS_COLOR,
                _ => HIGHLIGHT_BASE,
            };
            for ch in 0..3 {
                cvec[1 + ch] = logit(col[ch]);
            }
            if kind == AnalyticKind::Highlight {
                amat[4][1] = 1.0;
            }
        }
    }
    let spatial = spatial_layers(shape, channels, &offsets, &amat, &cvec);
    let vdep = vdep_layers(kind, shape, conventions);
    let asset = assemble::asset(
        shape,
        res,
        table,
        &spatial,
        &vdep,
        conventions,
        Optional::default(),
    );
    Ok((asset, coarse))
}

/// The spatial MLP: channel `j` (feature j of level 0) rides hidden unit j as `x_j + offset_j`.
fn spatial_layers(
    shape: &SynthShape,
    channels: usize,
    offsets: &[f32; 2],
    amat: &[[f32; 2]],
    cvec: &[f32],
) -> Vec<Logical> {
    let dims = layer_dims(shape.encoded_len(), &shape.spatial_widths);
    let n = dims.len();
    dims.iter()
        .enumerate()
        .map(|(k, &(n_in, n_out))| {
            let mut l = Logical::zeros(n_in, n_out);
            // Input index of channel j: level 0, feature j, when k == 0; hidden unit j after.
            let last = k + 1 == n;
            for j in 0..channels {
                if last {
                    for (o, row) in amat.iter().enumerate().take(n_out) {
                        l.set(j, o, row[j]);
                    }
                } else {
                    l.set(j, j, 1.0);
                    if k == 0 {
                        l.b[j] = offsets[j];
                    }
                }
            }
            if last {
                for o in 0..n_out {
                    let shift: f32 = if n == 1 {
                        0.0
                    } else {
                        (0..channels).map(|j| amat[o][j] * offsets[j]).sum()
                    };
                    l.b[o] = cvec[o] - shift;
                }
            }
            l
        })
        .collect()
}

/// The vdep MLP: a constant, or the highlight unit `H` (hidden unit 0) and its colour map.
fn vdep_layers(kind: AnalyticKind, shape: &SynthShape, conventions: &Conventions) -> Vec<Logical> {
    let dims = layer_dims(shape.vdep_inputs(), &shape.vdep_widths);
    let n = dims.len();
    let logit_sum = conventions.color_mode == ColorMode::LogitSum;
    let nf = shape.spatial_features();
    dims.iter()
        .enumerate()
        .map(|(k, &(n_in, n_out))| {
            let mut l = Logical::zeros(n_in, n_out);
            let last = k + 1 == n;
            if kind == AnalyticKind::Highlight {
                if k == 0 {
                    // z[0] = act(feature 0) = act(n_x); z[nf] = sin(s d_x) (k = 0, first of
                    // both direction encodings).
                    l.set(0, 0, HIGHLIGHT_ALPHA);
                    l.set(nf, 0, -HIGHLIGHT_BETA);
                    l.b[0] = HIGHLIGHT_GAMMA;
                } else if !last {
                    l.set(0, 0, 1.0);
                } else {
                    for c in 0..3 {
                        l.set(0, c, HIGHLIGHT_KAPPA);
                        l.b[c] = if logit_sum {
                            0.0
                        } else {
                            HIGHLIGHT_SPEC_OFFSET
                        };
                    }
                }
            } else if last {
                for c in 0..3 {
                    l.b[c] = if logit_sum { 0.0 } else { NO_SPEC_LOGIT };
                }
            }
            l
        })
        .collect()
}

fn kind_name(kind: AnalyticKind) -> &'static str {
    match kind {
        AnalyticKind::Sphere => "sphere",
        AnalyticKind::TwoSpheres => "two-spheres",
        AnalyticKind::Torus => "torus",
        AnalyticKind::Highlight => "highlight",
    }
}

/// Re-derives every vertex value of the coarse level of an analytic asset and checks that the
/// table holds exactly it: the encoding then equals the trilinear interpolant of the
/// construction's vertex function, i.e. the level has no harmful hash collision under
/// `conventions`. Returns the level's figures.
pub fn verify_coarse_level(
    kind: AnalyticKind,
    asset: &Asset,
    conventions: &Conventions,
) -> Result<CoarseLevel, ToolsError> {
    let m = Model::new(asset, conventions)?;
    let g = geometry(
        (conventions, m.warp_bound, m.bbox_min, m.bbox_max),
        m.res[0],
        m.table_size,
    );
    let (level0, coarse) = try_level(kind, &g).map_err(ToolsError::Synth)?;
    let f = m.features;
    for (e, want) in level0.iter().enumerate() {
        let have = [
            m.table[e * f].to_bits(),
            m.table[e * f + 1.min(f - 1)].to_bits(),
        ];
        if f > 1 && have != *want || f == 1 && have[0] != want[0] {
            return Err(ToolsError::Synth(format!(
                "coarse level entry {e} holds {have:?}, the construction wants {want:?}"
            )));
        }
    }
    Ok(coarse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::eval;
    use nerf_asset_core::{DirEncoding, FeatureActivation, GridAlign, GridOrder};
    use nerf_asset_format::WeightLayout;

    /// A sample colour from the scalar evaluator under SEMANTICS.md section 7 (per sample;
    /// `deferred` of a single solid sample equals `additive`).
    fn sample_color(m: &Model, p: Vec3, d: Vec3) -> [f32; 3] {
        let s = eval::spatial(m, p);
        let v = eval::vdep(m, &s[4..], d);
        let mut c = [0.0; 3];
        for ch in 0..3 {
            c[ch] = match m.conventions.color_mode {
                ColorMode::LogitSum => sigmoid(s[1 + ch] + v[ch]),
                _ => (sigmoid(s[1 + ch]) + sigmoid(v[ch])).min(1.0),
            };
        }
        c
    }

    pub(crate) fn convention_variants() -> Vec<Conventions> {
        let d = Conventions::default();
        vec![
            d,
            Conventions {
                grid_mode: GridMode::Tcnn,
                weight_layout: WeightLayout::ImporterTransposed,
                ..d
            },
            Conventions {
                warp: Warp::Bbox,
                color_mode: ColorMode::LogitSum,
                feature_activation: FeatureActivation::Sigmoid,
                dir_encoding: DirEncoding::Interleaved,
                dir_pi: true,
                grid_order: GridOrder::F,
                grid_align: GridAlign::Cell,
                ..d
            },
        ]
    }

    #[test]
    fn analytic_scenes_evaluate_to_their_closed_forms() {
        let dirs = [
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.3, -0.8, -0.5).normalize(),
            Vec3::new(0.0, 0.0, -1.0),
        ];
        for c in convention_variants() {
            for kind in AnalyticKind::ALL {
                let (asset, coarse) = build(kind, &SynthShape::small_analytic(), None, &c).unwrap();
                let again = verify_coarse_level(kind, &asset, &c).unwrap();
                assert_eq!(again, coarse);
                let m = Model::new(&asset, &c).unwrap();
                for p in kind.surface_samples(64) {
                    let n = kind.grad(p).normalize();
                    // Inside by 0.02: sigma saturates; outside by 0.05: nothing.
                    let inside = eval::spatial(&m, p - 0.02 * n)[0];
                    let outside = eval::spatial(&m, p + 0.05 * n)[0];
                    assert!(inside >= 15.0, "{kind:?} {c:?}: s0 inside {inside}");
                    assert!(outside < -30.0, "{kind:?} {c:?}: s0 outside {outside}");
                    for d in dirs {
                        let got = sample_color(&m, p, d);
                        let want = kind.expected_color(p, d, &c);
                        for ch in 0..3 {
                            assert!(
                                (got[ch] - want[ch]).abs() < 2e-3,
                                "{kind:?} {c:?} at {p} dir {d}: {got:?} vs closed form {want:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn interpolated_surface_is_the_analytic_one() {
        // The zero set of s0 - c0 lies within 0.006 of the analytic surface (bias-corrected
        // trilinear interpolation on the coarse level).
        for c in convention_variants() {
            let (asset, coarse) = build(
                AnalyticKind::Sphere,
                &SynthShape::small_analytic(),
                None,
                &c,
            )
            .unwrap();
            let m = Model::new(&asset, &c).unwrap();
            let c0 = (1.0 / m.dt).ln();
            let mut worst = 0.0f32;
            for p in AnalyticKind::Sphere.surface_samples(256) {
                let x0 = (c0 - eval::spatial(&m, p)[0]) / DENSITY_SLOPE;
                worst = worst.max(x0.abs());
            }
            assert!(worst < 0.006, "{c:?}: res {} worst {worst}", coarse.res);
        }
    }

    #[test]
    fn coarse_level_is_collision_free_and_a_corrupted_one_is_caught() {
        let c = Conventions::default();
        let (mut asset, coarse) = build(
            AnalyticKind::TwoSpheres,
            &SynthShape::small_analytic(),
            None,
            &c,
        )
        .unwrap();
        // 2^19 entries hold at most a 16^3 strictly collision-free uniform_hash level; with
        // far-field sharing 17 works.
        assert!((16..=20).contains(&coarse.res), "{coarse:?}");
        let tcnn = Conventions {
            grid_mode: GridMode::Tcnn,
            ..c
        };
        let (_, dense) = build(
            AnalyticKind::Sphere,
            &SynthShape::small_analytic(),
            None,
            &tcnn,
        )
        .unwrap();
        assert_eq!(dense.res, SynthShape::small_analytic().res[0]);
        assert!(dense.shared_entries > 0, "tcnn dense rows alias: {dense:?}");
        // Under other conventions the same table is not the construction.
        assert!(verify_coarse_level(AnalyticKind::TwoSpheres, &asset, &tcnn).is_err());
        // A flipped entry is caught.
        let m = Model::new(&asset, &c).unwrap();
        let v = UVec3::splat(coarse.res / 2);
        let e = vertex_index(c.grid_mode, v, coarse.res, m.table_size as u32) as usize;
        asset.hash_grid.table[e * m.features] = f16::from_f32(0.123);
        assert!(verify_coarse_level(AnalyticKind::TwoSpheres, &asset, &c).is_err());
    }

    #[test]
    fn full_shapes_build() {
        let c = Conventions::default();
        let (asset, coarse) =
            build(AnalyticKind::Sphere, &SynthShape::full(), Some(1), &c).unwrap();
        assert_eq!(asset.hash_grid.shape, [8, 524288, 4]);
        assert_eq!(&asset.hash_grid.res[1..], &SynthShape::full().res[1..]);
        assert!(coarse.res >= 16, "{coarse:?}");
        // The noise in levels 1.. is ignored.
        let m = Model::new(&asset, &c).unwrap();
        let mut clean = asset.clone();
        let per = 524288 * 4;
        clean.hash_grid.table[per..]
            .iter_mut()
            .for_each(|v| *v = f16::ZERO);
        let mc = Model::new(&clean, &c).unwrap();
        for p in [Vec3::new(0.5, 0.0, 0.0), Vec3::new(0.1, -0.3, 0.35)] {
            assert_eq!(eval::spatial(&m, p), eval::spatial(&mc, p));
        }
    }
}
