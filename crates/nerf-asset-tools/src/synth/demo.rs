//! `demo`: the asset README's first command renders (`fixtures/demo/torus.gltf`), built to show
//! what a neural asset looks like: a glossy torus with a smooth silhouette, diffuse shading
//! under a key light and a specular highlight that moves over the surface with the camera.
//!
//! The analytic scenes ([`super::analytic`]) use one coarse level, so their silhouettes show
//! the trilinear cells at 800 x 800 and their colour is flat. This one uses every level of its
//! hash grid and the view-dependent MLP, still without training.
//!
//! # Construction
//! * **Features.** At every level a vertex holds (signed distance, normal x, y, z). The MLPs
//!   sum each feature over the levels, so a point's encoding is the sum of the levels'
//!   trilinear interpolants.
//! * **Level 0** is collision-free, as in [`super::analytic`]: the largest resolution (from
//!   the shape's `res[0]` down, among the divisors of `res[1]`) at which no two vertices of
//!   different values share an entry. Vertices within `a = sqrt(3) h + 0.05` of the surface
//!   hold the exact values; the others hold `(a, 0, 0, 0)` outside and `(-a, 0, 0, 0)` inside
//!   and may share entries.
//! * **Finer levels, coarse to fine.** Level `l` stores, at each vertex of its band
//!   `|sdf| < 2 sqrt(3) h_l + 0.02`, the residual between the exact values and the levels
//!   below interpolated there (as stored, in f16). Band vertices that hash to one entry share
//!   the weighted mean of their residuals (the weighted least-squares value of that entry,
//!   weight `1 / (1 + (sdf / h_l)^2)`, so that vertices next to the surface win); the next
//!   level corrects what that leaves. Vertices outside the band read whatever their entry
//!   holds, which is at most the level's largest distance residual: the build checks that
//!   this is below the band's clearance `sqrt(3) h_l + 0.02`, so those vertices cannot move
//!   the surface or put density in empty space.
//! * **Density**: `s0 = c0 - K x0` with `K =` [`DENSITY_SLOPE`] (half the analytic scenes'
//!   1000: the falloff spreads a silhouette over a pixel or two at the default camera, an
//!   antialiased edge at 1 spp) and `c0 = ln(1 / dt)`.
//! * **Diffuse**: wrapped Lambert shading of [`ALBEDO`] under the key light [`light`],
//!   `albedo (AMBIENT + (1 - AMBIENT) max(0, (n.L + WRAP) / (1 + WRAP)))`, as a piecewise-linear
//!   function of `n.L` in logit space (spatial hidden units `relu(n.L - t_k)`, exact at the
//!   knots `t_k`).
//! * **Highlight** (vdep MLP): a Blinn-Phong-like lobe around the half vector. Its input holds
//!   the normal (spatial features) and `sin(d), cos(d), sin(2d), cos(2d)`; `d ~= 4/3 sin(d) -
//!   1/6 sin(2d)` (3% off at |d_i| = 1) makes `g = HALF_SCALE (L - d)` affine in it. The first
//!   hidden layer takes `|u_j . (n - g)|` over six icosahedral axes `u_j` (their sum is a
//!   near-round norm, within 8% of 3 |n - g|), the second the ramps `relu(|n - g| - t_m)`,
//!   and the output is the logit of `HIGHLIGHT_PEAK exp(-|n - g|^2 / (2 HIGHLIGHT_WIDTH^2))`,
//!   piecewise linear at the knots. `|g|` is 1 at the default camera and falls off as the
//!   camera turns away from the light, so the lobe dims there as a grazing light's would.
//! * Built for the default conventions (`sin3cos3` without `dir_pi`, no feature activation,
//!   `additive` or `deferred` colour); `grid_mode`, `warp` and `weight_layout` may be any.

use half::f16;
use nerf_asset_core::{
    Backend, ColorMode, Conventions, DirEncoding, FeatureActivation, UVec3, Vec3,
};
use nerf_asset_format::{Asset, Optional};

use super::analytic::{geometry, CoarseGeometry};
use super::assemble::{self, layer_dims, Logical};
use super::shape::SynthShape;
use crate::bake::{self, BakeOptions, BakeProgress, BakeReport};
use crate::error::ToolsError;

/// The torus lies around the Z axis, centred at the origin.
pub const MAJOR_RADIUS: f32 = 0.45;
pub const MINOR_RADIUS: f32 = 0.2;
pub const ALBEDO: [f32; 3] = [0.85, 0.42, 0.12];
pub const AMBIENT: f32 = 0.2;
pub const WRAP: f32 = 0.25;
/// Slope of the raw density against the signed distance, per asset unit.
pub const DENSITY_SLOPE: f32 = 500.0;
/// Peak value of the highlight's `spec` and its width (in units of `|n - g|`, about radians).
pub const HIGHLIGHT_PEAK: f32 = 0.9;
pub const HIGHLIGHT_WIDTH: f32 = 0.14;
/// Scale of the unnormalized half vector `L - d`: `|g| = 1` at the default camera.
pub const HALF_SCALE: f32 = 0.52;
/// Background colour stored in the asset (dark, so that the highlight reads).
pub const BACKGROUND: [f32; 3] = [0.16, 0.17, 0.2];

/// Knots of the diffuse shading in `n.L`, and of the highlight profile in `|n - g|`.
const SHADE_KNOTS: [f32; 7] = [-0.25, -0.05, 0.15, 0.35, 0.55, 0.75, 0.9];
const HIGHLIGHT_KNOTS: usize = 4;
/// Offsets that keep the summed features non-negative in the ReLU hidden units.
const NORMAL_OFFSET: f32 = 2.0;
/// Lowest coarse resolution tried.
const MIN_COARSE_RES: u32 = 8;
/// The band's clearance beyond one cell diagonal (asset units).
const BAND_MARGIN: f32 = 0.02;

/// The key light: from the upper left of the default camera (azimuth 270, elevation 45).
pub fn light() -> Vec3 {
    Vec3::new(0.0, -1.0, 1.0).normalize()
}

/// Exact signed distance to the torus (negative inside).
pub fn sdf(p: Vec3) -> f32 {
    let q = glam::Vec2::new(glam::Vec2::new(p.x, p.y).length() - MAJOR_RADIUS, p.z);
    q.length() - MINOR_RADIUS
}

/// The unit gradient of [`sdf`] (the surface normal on the surface); zero on the core circle.
pub fn normal(p: Vec3) -> Vec3 {
    let rxy = glam::Vec2::new(p.x, p.y).length();
    let radial = if rxy > 0.0 {
        glam::Vec2::new(p.x, p.y) / rxy
    } else {
        glam::Vec2::X
    };
    let q = glam::Vec2::new(rxy - MAJOR_RADIUS, p.z);
    let len = q.length();
    if len == 0.0 {
        return Vec3::ZERO;
    }
    let q = q / len;
    Vec3::new(radial.x * q.x, radial.y * q.x, q.y)
}

/// The demo's shapes: 3 levels x 2^19 entries x 4 features: a coarse level searched from
/// resolution 24 down (16 under the default conventions) and levels at 48 and 96; 16 -> 8
/// spatial, 12 -> 4 -> 4 vdep, 2 direction frequencies, 48^3 density, 32^3 distance.
///
/// The finest level keeps the surface within 1e-3 of the torus (under half a pixel at the
/// default camera at 800 x 800) and the file under 1 MB; 48^3 density nodes bake in a few
/// seconds in a debug build and still skip three quarters of the march steps.
pub fn shape() -> SynthShape {
    SynthShape {
        levels: 3,
        table_size: 1 << 19,
        features: 4,
        res: vec![24, 48, 96],
        spatial_widths: vec![16, 8],
        vdep_widths: vec![12, 4, 4],
        viewdir_pos_freq: 2,
        density_shape: [48, 48, 48],
        distance_shape: [32, 32, 32],
    }
}

/// How each level came out.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoLevel {
    pub res: u32,
    /// Vertices holding values (level 0: within `a` of the surface; finer: the band).
    pub band_vertices: u64,
    /// Band vertices sharing their entry with another band vertex (always 0 on level 0).
    pub shared: u64,
    /// Largest |distance residual| stored (level 0: the clamp `a`).
    pub max_residual: f32,
}

fn value_bits(v: [f32; 4]) -> [u16; 4] {
    v.map(|x| f16::from_f32(x).to_bits())
}

/// Level 0: the largest collision-free resolution, as f16 entries.
fn coarse_level(
    g: &CoarseGeometry,
    table_size: usize,
) -> Result<(Vec<[u16; 4]>, DemoLevel), String> {
    let a = 3f32.sqrt() * g.spacing() + 0.05;
    let mut entries: Vec<Option<[u16; 4]>> = vec![None; table_size];
    let mut band = 0u64;
    let n = g.res + 1;
    for x in 0..n {
        for y in 0..n {
            for z in 0..n {
                let v = UVec3::new(x, y, z);
                let p = g.position(v);
                let d = sdf(p);
                let val = if d >= a {
                    [a, 0.0, 0.0, 0.0]
                } else if d <= -a {
                    [-a, 0.0, 0.0, 0.0]
                } else {
                    band += 1;
                    let nrm = normal(p);
                    [d, nrm.x, nrm.y, nrm.z]
                };
                let val = value_bits(val);
                let e = &mut entries[g.index(v)];
                match e {
                    None => *e = Some(val),
                    Some(old) if *old == val => {}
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
    let level = DemoLevel {
        res: g.res,
        band_vertices: band,
        shared: 0,
        max_residual: a,
    };
    Ok((
        entries.into_iter().map(|e| e.unwrap_or([0; 4])).collect(),
        level,
    ))
}

/// The levels below, interpolated at `p` (their f16 values, as the encoder reads them).
fn interpolate(levels: &[(CoarseGeometry, Vec<[u16; 4]>)], p: Vec3) -> [f32; 4] {
    let mut out = [0.0f32; 4];
    for (g, table) in levels {
        for (e, w) in g.corners(p) {
            for (o, &bits) in out.iter_mut().zip(&table[e]) {
                *o += w * f16::from_bits(bits).to_f32();
            }
        }
    }
    out
}

/// A finer level: each band vertex's residual against `below`, one mean per entry.
fn fine_level(
    g: &CoarseGeometry,
    table_size: usize,
    below: &[(CoarseGeometry, Vec<[u16; 4]>)],
) -> Result<(Vec<[u16; 4]>, DemoLevel), String> {
    let h = g.spacing();
    let clearance = 3f32.sqrt() * h + BAND_MARGIN;
    let band_width = 3f32.sqrt() * h + clearance;
    let mut sum = vec![[0.0f64; 4]; table_size];
    let mut weight = vec![0.0f64; table_size];
    let mut count = vec![0u32; table_size];
    let mut band = 0u64;
    let mut max_residual = 0.0f32;
    let n = g.res + 1;
    for x in 0..n {
        for y in 0..n {
            for z in 0..n {
                let v = UVec3::new(x, y, z);
                let p = g.position(v);
                let d = sdf(p);
                if d.abs() >= band_width {
                    continue;
                }
                band += 1;
                let nrm = normal(p);
                let have = interpolate(below, p);
                let want = [d, nrm.x, nrm.y, nrm.z];
                let e = g.index(v);
                let w = 1.0 / (1.0 + (d as f64 / h as f64).powi(2));
                for c in 0..4 {
                    sum[e][c] += w * (want[c] - have[c]) as f64;
                }
                weight[e] += w;
                max_residual = max_residual.max((want[0] - have[0]).abs());
                count[e] += 1;
            }
        }
    }
    if max_residual >= clearance - 0.005 {
        return Err(format!(
            "level of resolution {}: distance residual {max_residual} reaches the band's clearance {clearance}",
            g.res
        ));
    }
    let shared = count.iter().filter(|&&c| c > 1).map(|&c| c as u64).sum();
    let table = sum
        .iter()
        .zip(&weight)
        .map(|(s, &w)| {
            if w == 0.0 {
                [0; 4]
            } else {
                value_bits(s.map(|x| (x / w) as f32))
            }
        })
        .collect();
    Ok((
        table,
        DemoLevel {
            res: g.res,
            band_vertices: band,
            shared,
            max_residual,
        },
    ))
}

/// `logit` of a colour channel in (0, 1).
fn logit(c: f32) -> f32 {
    (c / (1.0 - c)).ln()
}

/// Piecewise-linear interpolation of `f` at `knots` as `f(k0) + sum w_k relu(x - k_k)`
/// (constant below the first knot, the last slope continued above the last): `(f(k0), w)`.
fn ramps(knots: &[f32], end: f32, f: impl Fn(f32) -> f32) -> (f32, Vec<f32>) {
    let mut xs = knots.to_vec();
    xs.push(end);
    let slopes: Vec<f32> = xs
        .windows(2)
        .map(|w| (f(w[1]) - f(w[0])) / (w[1] - w[0]))
        .collect();
    let w = (0..knots.len())
        .map(|k| slopes[k] - if k == 0 { 0.0 } else { slopes[k - 1] })
        .collect();
    (f(knots[0]), w)
}

/// The diffuse colour of a surface with unit normal `n` (before clamping).
pub fn expected_diffuse(n: Vec3) -> [f32; 3] {
    let x = n.dot(light());
    let shade = AMBIENT + (1.0 - AMBIENT) * ((x + WRAP) / (1.0 + WRAP)).max(0.0);
    ALBEDO.map(|a| a * shade)
}

/// The highlight's `spec` at unit normal `n` seen along unit direction `d` (camera towards the
/// sample), with the exact half vector scaled as the network scales it.
pub fn expected_spec(n: Vec3, d: Vec3) -> f32 {
    let rho = (n - HALF_SCALE * (light() - d)).length();
    HIGHLIGHT_PEAK * (-rho * rho / (2.0 * HIGHLIGHT_WIDTH * HIGHLIGHT_WIDTH)).exp()
}

/// The six axes of an icosahedron (a near-round polyhedral norm: `sum_j |u_j . x|` lies
/// between 2.75 |x| and 3.24 |x|, within 8% of `3 |x|`).
fn icosahedral_axes() -> [Vec3; 6] {
    let phi = (1.0 + 5f32.sqrt()) / 2.0;
    [
        Vec3::new(0.0, 1.0, phi),
        Vec3::new(0.0, 1.0, -phi),
        Vec3::new(1.0, phi, 0.0),
        Vec3::new(1.0, -phi, 0.0),
        Vec3::new(phi, 0.0, 1.0),
        Vec3::new(-phi, 0.0, 1.0),
    ]
    .map(Vec3::normalize)
}

fn spatial_layers(shape: &SynthShape, dt: f32, a0: f32) -> Vec<Logical> {
    let dims = layer_dims(shape.encoded_len(), &shape.spatial_widths);
    let (f, levels) = (shape.features, shape.levels);
    let l = light();
    let dist_offset = a0 + 0.2;
    let mut first = Logical::zeros(dims[0].0, dims[0].1);
    // Unit 0: the summed distance; units 1..3: the summed normal; units 4..: relu(n.L - t_k).
    for lv in 0..levels {
        first.set(lv * f, 0, 1.0);
        for j in 1..4 {
            first.set(lv * f + j, j, 1.0);
            for k in 0..SHADE_KNOTS.len() {
                first.set(lv * f + j, 4 + k, l[j - 1]);
            }
        }
    }
    first.b[0] = dist_offset;
    for j in 1..4 {
        first.b[j] = NORMAL_OFFSET;
    }
    for (k, t) in SHADE_KNOTS.iter().enumerate() {
        first.b[4 + k] = -t;
    }
    let mut last = Logical::zeros(dims[1].0, dims[1].1);
    last.set(0, 0, -DENSITY_SLOPE);
    last.b[0] = (1.0 / dt).ln() + DENSITY_SLOPE * dist_offset;
    for (c, albedo) in ALBEDO.iter().enumerate() {
        let shade = |x: f32| {
            logit(albedo * (AMBIENT + (1.0 - AMBIENT) * ((x + WRAP) / (1.0 + WRAP)).max(0.0)))
        };
        let (base, w) = ramps(&SHADE_KNOTS, 1.0, shade);
        last.b[1 + c] = base;
        for (k, wk) in w.iter().enumerate() {
            last.set(4 + k, 1 + c, *wk);
        }
    }
    for j in 0..3 {
        last.set(1 + j, 4 + j, 1.0);
        last.b[4 + j] = -NORMAL_OFFSET;
    }
    vec![first, last]
}

fn vdep_layers(shape: &SynthShape) -> Vec<Logical> {
    let dims = layer_dims(shape.vdep_inputs(), &shape.vdep_widths);
    let nf = shape.spatial_features();
    let l = light();
    let axes = icosahedral_axes();
    // z = [n (nf values, the normal first), sin d (3), cos d (3), sin 2d (3), cos 2d (3)].
    let mut first = Logical::zeros(dims[0].0, dims[0].1);
    for (j, u) in axes.iter().enumerate() {
        // a_j = u.n - HALF_SCALE u.L + HALF_SCALE u.d, d ~= 4/3 sin d - 1/6 sin 2d.
        for (sign, o) in [(1.0, 2 * j), (-1.0, 2 * j + 1)] {
            for i in 0..3 {
                first.set(i, o, sign * u[i]);
                first.set(nf + i, o, sign * HALF_SCALE * u[i] * 4.0 / 3.0);
                first.set(nf + 6 + i, o, -sign * HALF_SCALE * u[i] / 6.0);
            }
            first.b[o] = -sign * HALF_SCALE * u.dot(l);
        }
    }
    let mut second = Logical::zeros(dims[1].0, dims[1].1);
    let knots: Vec<f32> = (0..HIGHLIGHT_KNOTS)
        .map(|m| m as f32 * HIGHLIGHT_WIDTH)
        .collect();
    for (m, t) in knots.iter().enumerate() {
        for i in 0..2 * axes.len() {
            second.set(i, m, 1.0 / 3.0);
        }
        second.b[m] = -t;
    }
    let profile = |rho: f32| {
        logit(HIGHLIGHT_PEAK * (-rho * rho / (2.0 * HIGHLIGHT_WIDTH * HIGHLIGHT_WIDTH)).exp())
    };
    let (base, w) = ramps(&knots, HIGHLIGHT_KNOTS as f32 * HIGHLIGHT_WIDTH, profile);
    let mut last = Logical::zeros(dims[2].0, dims[2].1);
    for c in 0..3 {
        for (m, wm) in w.iter().enumerate() {
            last.set(m, c, *wm);
        }
        last.b[c] = base;
    }
    vec![first, second, last]
}

/// Builds the demo asset (placeholder grids; [`synthesize`] bakes them) and reports its levels.
pub fn build(
    shape: &SynthShape,
    conventions: &Conventions,
) -> Result<(Asset, Vec<DemoLevel>), ToolsError> {
    shape.validate()?;
    let err = |m: String| ToolsError::Synth(format!("demo: {m}"));
    if conventions.feature_activation != FeatureActivation::None
        || conventions.dir_encoding != DirEncoding::Sin3cos3
        || conventions.dir_pi
        || conventions.color_mode == ColorMode::LogitSum
    {
        return Err(err(
            "built for the default feature_activation, dir_encoding, dir_pi and an additive or deferred color_mode".into(),
        ));
    }
    if shape.features != 4
        || shape.spatial_widths != [16, 8]
        || shape.vdep_widths.len() != 3
        || shape.vdep_widths[0] < 12
        || shape.vdep_widths[1] < HIGHLIGHT_KNOTS
        || shape.viewdir_pos_freq < 2
        || shape.levels < 1
    {
        return Err(err(format!("unsupported shape {shape:?}")));
    }
    let bbox_min = Vec3::from(nerf_asset_format::defaults::BBOX_MIN);
    let bbox_max = Vec3::from(nerf_asset_format::defaults::BBOX_MAX);
    let frame = (
        conventions,
        nerf_asset_format::defaults::WARP_BOUND,
        bbox_min,
        bbox_max,
    );
    let t = shape.table_size;
    let mut failures = Vec::new();
    let mut coarse = None;
    // Only resolutions dividing the next level's: under `uniform_hash` the coarse vertices are
    // then vertices of every finer level, so the kinks of the coarse interpolant at its cell
    // faces lie on finer grid planes, where the finer levels can follow them.
    let next = shape.res.get(1).copied().unwrap_or(shape.res[0]);
    for res in (MIN_COARSE_RES..=shape.res[0].max(MIN_COARSE_RES))
        .rev()
        .filter(|r| next % r == 0)
    {
        let g = geometry(frame, res, t);
        match coarse_level(&g, t) {
            Ok((table, level)) => {
                coarse = Some((g, table, level));
                break;
            }
            Err(e) => failures.push(e),
        }
    }
    let (g0, table0, level0) = coarse.ok_or_else(|| {
        err(format!(
            "no collision-free coarse level: {}",
            failures.last().cloned().unwrap_or_default()
        ))
    })?;
    let a0 = level0.max_residual;
    let mut levels = vec![(g0, table0)];
    let mut report = vec![level0];
    for &res in &shape.res[1..] {
        let g = geometry(frame, res, t);
        let (table, level) = fine_level(&g, t, &levels).map_err(err)?;
        levels.push((g, table));
        report.push(level);
    }
    let mut table = Vec::with_capacity(shape.levels * t * 4);
    for (_, entries) in &levels {
        table.extend(entries.iter().flatten().map(|&b| f16::from_bits(b)));
    }
    let res = report.iter().map(|l| l.res).collect();
    let dt = (bbox_max - bbox_min).length() / nerf_asset_core::model::MARCH_STEPS;
    let optional = Optional {
        background_color: Some(BACKGROUND),
        ..Optional::default()
    };
    let asset = assemble::asset(
        shape,
        res,
        table,
        &spatial_layers(shape, dt, a0),
        &vdep_layers(shape),
        conventions,
        optional,
    );
    Ok((asset, report))
}

/// Builds the demo asset and bakes its grids with `backend`.
pub fn synthesize<B: Backend>(
    backend: &B,
    shape: &SynthShape,
    conventions: &Conventions,
    progress: &mut dyn FnMut(BakeProgress),
) -> Result<(Asset, Vec<DemoLevel>, BakeReport), ToolsError> {
    let (asset, levels) = build(shape, conventions)?;
    let (asset, report) = bake::bake(
        backend,
        &asset,
        conventions,
        &BakeOptions::default(),
        progress,
    )?;
    Ok((asset, levels, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::eval;
    use nerf_asset_core::reference::sigmoid;
    use nerf_asset_core::{GridMode, Model};
    use nerf_asset_format::WeightLayout;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Seeded points on the exact torus.
    fn surface(n: usize) -> Vec<Vec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        (0..n)
            .map(|_| {
                let (u, v) = (
                    rng.gen_range(0.0..std::f32::consts::TAU),
                    rng.gen_range(0.0..std::f32::consts::TAU),
                );
                let r = MAJOR_RADIUS + MINOR_RADIUS * v.cos();
                Vec3::new(r * u.cos(), r * u.sin(), MINOR_RADIUS * v.sin())
            })
            .collect()
    }

    /// The network against the closed forms: surface position (the zero set of `s0 - c0`),
    /// normal features, diffuse shading, the highlight, and no density away from the surface.
    fn check(conventions: &Conventions, max_surface_error: f32) {
        let (asset, levels) = build(&shape(), conventions).unwrap();
        assert_eq!(levels.len(), 3);
        assert!(levels[0].res >= 16, "{levels:?}");
        let m = Model::new(&asset, conventions).unwrap();
        let c0 = (1.0 / m.dt).ln();
        let (mut worst_dist, mut worst_normal, mut worst_diffuse, mut worst_spec) =
            (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for p in surface(400) {
            let s = eval::spatial(&m, p);
            worst_dist = worst_dist.max(((c0 - s[0]) / DENSITY_SLOPE).abs());
            let n = normal(p);
            worst_normal = worst_normal.max((Vec3::new(s[4], s[5], s[6]) - n).length());
            let want = expected_diffuse(n);
            for c in 0..3 {
                worst_diffuse = worst_diffuse.max((sigmoid(s[1 + c]) - want[c]).abs());
            }
            // Directions from the cameras the surface point can be seen by.
            for d in [
                Vec3::new(-0.5, 0.5, -0.707),
                Vec3::new(0.0, 0.7, -0.7),
                Vec3::new(-0.6, -0.6, -0.5),
            ] {
                let d = d.normalize();
                if n.dot(d) >= 0.0 {
                    continue;
                }
                let v = eval::vdep(&m, &s[4..], d);
                worst_spec = worst_spec.max((sigmoid(v[0]) - expected_spec(n, d)).abs());
            }
        }
        assert!(
            worst_dist < max_surface_error,
            "{conventions:?}: surface off by {worst_dist}"
        );
        assert!(
            worst_normal < 0.03,
            "{conventions:?}: normal off by {worst_normal}"
        );
        assert!(
            worst_diffuse < 0.02,
            "{conventions:?}: diffuse off by {worst_diffuse}"
        );
        // The half vector's d ~= 4/3 sin d - 1/6 sin 2d and the polyhedral norm.
        assert!(
            worst_spec < 0.15,
            "{conventions:?}: spec off by {worst_spec}"
        );
        // Away from the surface nothing is occupied.
        let tau = m.sigma_threshold.ln();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let mut tested = 0;
        while tested < 2000 {
            let p = Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            if sdf(p) > 0.02 {
                let s0 = eval::spatial(&m, p)[0];
                assert!(
                    s0 < tau,
                    "{conventions:?}: density {s0} at {p} (sdf {})",
                    sdf(p)
                );
                tested += 1;
            }
        }
    }

    #[test]
    fn demo_matches_its_closed_forms() {
        // Under half a pixel at the default camera (about 430 pixels per unit at 800 x 800).
        check(&Conventions::default(), 1e-3);
    }

    #[test]
    fn demo_builds_under_other_grid_conventions() {
        // Under one pixel: tcnn's vertices sit half a cell off, so the coarse level's cell
        // faces are not on the finer levels' grid planes.
        check(
            &Conventions {
                grid_mode: GridMode::Tcnn,
                weight_layout: WeightLayout::ImporterTransposed,
                ..Conventions::default()
            },
            2e-3,
        );
        let c = Conventions {
            dir_pi: true,
            ..Conventions::default()
        };
        assert!(build(&shape(), &c).is_err());
    }

    #[test]
    fn the_highlight_follows_the_half_vector() {
        // Seen along the light (d = -L) the brightest normal is L itself.
        let d = -light();
        assert!(expected_spec(light(), d) > 0.8 * HIGHLIGHT_PEAK);
        let side = Vec3::new(1.0, 0.0, 0.0);
        assert!(expected_spec(side, d) < 1e-3);
    }
}
