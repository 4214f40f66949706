//! Stage-by-stage comparison of two backends over a set of assets (`cargo xtask compare`):
//! hash indices, encoding, spatial and vdep MLPs, occupancy, distance, density nodes / baked
//! grid and the render (pixels with alpha, depth, statistics), each with max / mean / p99.9 error against the SEMANTICS.md section 14
//! tolerance; a text table, a JSON report and actual/difference heatmap PNGs per fixture.
//!
//! Backend A is the reference (normally the CPU). Generic over [`Backend`], so any pair works;
//! [`compare_files`] drives them over a list of files (the CLI's `nerf-asset compare`, which
//! `cargo xtask compare` runs), [`compare_dir`] over a fixtures folder.

use std::path::{Path, PathBuf};

use glam::Vec3;
use nerf_asset::Backend;
use nerf_asset_core::agreement::{
    pixel_errors, PixelAgreement, Tolerance, DEPTH_DIAGONAL, ENCODE, MLP, PIXEL_FRACTION,
    PIXEL_TOLERANCE,
};
use nerf_asset_core::{
    reference, resolve_orbit, Asset, Camera, CameraRequest, Conventions, GridMode, Image, Model,
    RenderOptions, RenderStats,
};
use serde::Serialize;

use crate::bake::quantize_density;
use crate::images::{write_comparison, FloatImage};
use crate::ToolsError;
use nerf_asset_publish::Overwrite;

/// What to compare and where to write.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// Points per probe stage.
    pub points: usize,
    /// Render size per fixture.
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    /// Where heatmaps and `report.json` go (`None`: nothing written).
    pub out: Option<PathBuf>,
    /// Probe the density nodes (and their bake) on a grid of this shape instead of the
    /// asset's own (a full-size 512^3 grid is 134M network evaluations).
    pub density_shape: Option<[usize; 3]>,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            points: 2048,
            width: 48,
            height: 36,
            seed: 1,
            out: None,
            density_shape: None,
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct StageResult {
    pub fixture: String,
    pub stage: String,
    pub count: usize,
    pub max: f64,
    pub mean: f64,
    pub p999: f64,
    pub tolerance: String,
    pub pass: bool,
    /// Extra detail (worst input, mismatch count, known driver problem).
    pub note: String,
}

/// The whole comparison.
#[derive(Debug, Clone, Serialize)]
pub struct CompareReport {
    pub backend_a: String,
    pub backend_b: String,
    pub options: ReportOptions,
    pub results: Vec<StageResult>,
    /// Heatmap PNGs written (actual = B, expected = A, difference).
    pub images: Vec<String>,
}

/// The sizes a report was made with.
#[derive(Debug, Clone, Serialize)]
pub struct ReportOptions {
    pub points: usize,
    pub width: u32,
    pub height: u32,
    pub seed: u64,
}

impl CompareReport {
    pub fn passed(&self) -> bool {
        !self.results.is_empty() && self.results.iter().all(|r| r.pass)
    }

    /// Rows that failed.
    pub fn failures(&self) -> impl Iterator<Item = &StageResult> {
        self.results.iter().filter(|r| !r.pass)
    }

    /// The fixed-width table printed on stdout.
    pub fn table(&self) -> String {
        let mut s = format!("A = {}\nB = {}\n", self.backend_a, self.backend_b);
        s += &format!(
            "{:<28} {:<14} {:>7} {:>11} {:>11} {:>11}  {:<28} {}\n",
            "fixture", "stage", "count", "max", "mean", "p99.9", "tolerance", "pass"
        );
        for r in &self.results {
            s += &format!(
                "{:<28} {:<14} {:>7} {:>11.3e} {:>11.3e} {:>11.3e}  {:<28} {}{}\n",
                r.fixture,
                r.stage,
                r.count,
                r.max,
                r.mean,
                r.p999,
                r.tolerance,
                if r.pass { "ok" } else { "FAIL" },
                if r.note.is_empty() {
                    String::new()
                } else {
                    format!("  ({})", r.note)
                }
            );
        }
        s
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// (max, mean, p99.9) of a list of errors.
fn summary(mut e: Vec<f64>) -> (f64, f64, f64) {
    if e.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    e.sort_by(|a, b| a.total_cmp(b));
    let n = e.len();
    let mean = e.iter().sum::<f64>() / n as f64;
    let p = e[((n as f64 * 0.999).ceil() as usize).clamp(1, n) - 1];
    (e[n - 1], mean, p)
}

fn row(
    fixture: &str,
    stage: &str,
    errors: Vec<f64>,
    tolerance: String,
    pass: bool,
    note: String,
) -> StageResult {
    let count = errors.len();
    let (max, mean, p999) = summary(errors);
    StageResult {
        fixture: fixture.to_string(),
        stage: stage.to_string(),
        count,
        max,
        mean,
        p999,
        tolerance,
        pass,
        note,
    }
}

/// `|a - b|` per value and whether each is within `tol` of `a`.
fn float_row(fixture: &str, stage: &str, a: &[f32], b: &[f32], tol: Tolerance) -> StageResult {
    let errs: Vec<f64> = a.iter().zip(b).map(|(x, y)| (x - y).abs() as f64).collect();
    let bad = a
        .iter()
        .zip(b)
        .filter(|(x, y)| !tol.holds(**x, **y))
        .count();
    let (abs, rel) = (tol.abs, tol.rel);
    let pass = bad == 0 && a.len() == b.len();
    let note = if pass {
        String::new()
    } else {
        format!("{bad} of {} values outside", a.len())
    };
    row(
        fixture,
        stage,
        errs,
        format!("{abs:e} + {rel:e}|x|"),
        pass,
        note,
    )
}

/// Deterministic points uniformly in the box `[lo, hi]` (seeded ChaCha8, no state to share):
/// the probe points of `compare` and of the CLI's `bench`.
pub fn uniform_points(seed: u64, n: usize, lo: Vec3, hi: Vec3) -> Vec<Vec3> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| lo + Vec3::new(rng.gen(), rng.gen(), rng.gen()) * (hi - lo))
        .collect()
}

/// [`uniform_points`] in the box grown by 10% on each side, so clamping is probed too.
fn seeded_points(seed: u64, n: usize, lo: Vec3, hi: Vec3) -> Vec<Vec3> {
    let ext = hi - lo;
    uniform_points(seed, n, lo - ext * 0.1, hi + ext * 0.1)
}

fn hash_safe(m: &Model, p: Vec3) -> bool {
    let c = &m.conventions;
    let u = reference::warp(c.warp, p, m.warp_bound, m.bbox_min, m.bbox_max);
    m.res.iter().all(|&r| {
        let x = match c.grid_mode {
            GridMode::UniformHash => u * r as f32,
            GridMode::Tcnn => u * (r as f32 - 1.0) + Vec3::splat(0.5),
        };
        x.to_array().iter().all(|v| (v - v.round()).abs() >= 1e-4)
    })
}

/// Compares every stage of one asset on backends `a` (reference) and `b`.
pub fn compare_asset<A: Backend, B: Backend>(
    a: &A,
    b: &B,
    fixture: &str,
    asset: &Asset,
    conventions: &Conventions,
    o: &CompareOptions,
) -> Result<(Vec<StageResult>, Vec<String>), ToolsError> {
    let m = Model::new(asset, conventions)?;
    let mut files = Vec::new();
    let (ma, mb) = (a.prepare(&m)?, b.prepare(&m)?);
    let pts = seeded_points(o.seed, o.points, m.bbox_min, m.bbox_max);
    let mut out = Vec::new();

    let safe: Vec<Vec3> = pts.iter().copied().filter(|p| hash_safe(&m, *p)).collect();
    let mut mism = 0usize;
    let mut total = 0usize;
    for level in 0..m.levels {
        let (ha, hb) = (
            a.hash_indices(&ma, &safe, level)?,
            b.hash_indices(&mb, &safe, level)?,
        );
        total += ha.len();
        mism += ha.iter().zip(&hb).filter(|(x, y)| x != y).count();
    }
    let errs = vec![0.0; total.saturating_sub(mism)]
        .into_iter()
        .chain(vec![1.0; mism])
        .collect();
    out.push(row(
        fixture,
        "hash_indices",
        errs,
        "identical".into(),
        mism == 0,
        format!("{mism} of {total} point-levels differ"),
    ));

    let (ea, eb) = (a.encode(&ma, &pts)?, b.encode(&mb, &pts)?);
    out.push(float_row(fixture, "encode", &ea, &eb, ENCODE));
    let (sa, sb) = (a.spatial(&ma, &pts)?, b.spatial(&mb, &pts)?);
    out.push(float_row(fixture, "spatial", &sa, &sb, MLP));
    let feats: Vec<f32> = sa
        .chunks(m.spatial_outputs().max(1))
        .flat_map(|s| s[4..].to_vec())
        .collect();
    let dirs: Vec<Vec3> = seeded_points(
        o.seed ^ 0xd1,
        pts.len(),
        Vec3::splat(-1.0),
        Vec3::splat(1.0),
    )
    .into_iter()
    .map(|d| if d.length() > 1e-3 { d } else { Vec3::X })
    .collect();
    let (va, vb) = (a.view(&ma, &feats, &dirs)?, b.view(&mb, &feats, &dirs)?);
    out.push(float_row(fixture, "view", &va, &vb, MLP));

    // SEMANTICS.md 14 pins occupancy only on identical grid coordinates: points whose
    // continuous density-grid index lies within 1e-4 of a node plane may land on either
    // side (division and FMA differ); every other point must agree exactly.
    let geom = nerf_asset_core::GridGeometry {
        shape: m.density.shape,
        order: conventions.grid_order,
        align: conventions.grid_align,
        bbox_min: m.bbox_min,
        bbox_max: m.bbox_max,
    };
    let occ_pts: Vec<Vec3> = pts
        .iter()
        .copied()
        .filter(|p| {
            let g = geom.continuous_index(*p);
            g.to_array().iter().all(|v| (v - v.round()).abs() >= 1e-4)
        })
        .collect();
    let (oa, ob) = (a.occupancy(&ma, &occ_pts)?, b.occupancy(&mb, &occ_pts)?);
    let bad = oa.iter().zip(&ob).filter(|(x, y)| x != y).count();
    out.push(row(
        fixture,
        "occupancy",
        oa.iter()
            .zip(&ob)
            .map(|(x, y)| (x != y) as u8 as f64)
            .collect(),
        "identical".into(),
        bad == 0 && oa.len() == ob.len(),
        format!("{bad} of {} differ", oa.len()),
    ));

    // The distance skip's input: continuous in the point (trilinear), so float points agree
    // like the encoding does, scaled by the grid's distance_max.
    let (ga, gb) = (a.distance(&ma, &pts)?, b.distance(&mb, &pts)?);
    let dmax = m.distance.max.max(f32::MIN_POSITIVE);
    let distance = Tolerance {
        abs: ENCODE.abs * dmax,
        rel: ENCODE.rel,
    };
    out.push(float_row(fixture, "distance", &ga, &gb, distance));

    let shape = o.density_shape.unwrap_or(asset.density.shape);
    let (da, db) = (a.density_nodes(&ma, shape)?, b.density_nodes(&mb, shape)?);
    out.push(float_row(fixture, "density_nodes", &da, &db, MLP));
    // The bake's own quantization (each backend relative to its own maximum), as
    // `nerf-asset bake` would store it.
    let (qa, qb) = (quantize_density(&da)?.data, quantize_density(&db)?.data);
    let lsb: Vec<f64> = qa
        .iter()
        .zip(&qb)
        .map(|(x, y)| x.abs_diff(*y) as f64)
        .collect();
    let off = lsb.iter().filter(|&&d| d > 0.0).count();
    let pass = qa.len() == qb.len() && lsb.iter().all(|&d| d <= 1.0) && off * 1000 <= lsb.len();
    out.push(row(
        fixture,
        "baked_density",
        lsb,
        "1 LSB on <= 0.1%".into(),
        pass,
        format!("{off} of {} nodes differ", qa.len()),
    ));
    if let Some(dir) = &o.out {
        let slice = |q: &[u8]| density_slice(&m, shape, q);
        let (sa, sb) = (slice(&qa), slice(&qb));
        write_heatmaps(
            dir,
            &format!("{fixture}-density"),
            shape[0] as u32,
            shape[1] as u32,
            1,
            &sb,
            &sa,
            PIXEL_TOLERANCE,
            &mut files,
        )?;
    }

    let (params, _) = resolve_orbit(
        asset,
        &CameraRequest {
            width: o.width,
            height: o.height,
            ..Default::default()
        },
    );
    let cam = Camera::orbit(&params, o.width, o.height);
    let mut ro = RenderOptions::from_asset(asset);
    ro.depth = true;
    let (ia, ib) = (a.render(&ma, &cam, &ro)?, b.render(&mb, &cam, &ro)?);
    // SEMANTICS.md 14 over RGBA (alpha the same too): the one pixel check.
    let agreement = PixelAgreement::of(&ia.rgba, &ib.rgba, 4, 4);
    let per_pixel: Vec<f64> = pixel_errors(&ia.rgba, &ib.rgba, 4, 4)
        .into_iter()
        .map(f64::from)
        .collect();
    let mean_all = agreement.mean;
    let pass = agreement.passes();
    let note = format!(
        "{:.3}% within 2/255, mean {:.3}/255",
        100.0 * agreement.fraction_within(),
        mean_all * 255.0
    );
    if let Some(dir) = &o.out {
        write_heatmaps(
            dir,
            &format!("{fixture}-render"),
            o.width,
            o.height,
            4,
            &ib.rgba,
            &ia.rgba,
            8.0 / 255.0,
            &mut files,
        )?;
    }
    let mut r = row(
        fixture,
        "render",
        per_pixel,
        "2/255 on 99.9%, mean 0.25/255".into(),
        pass,
        note,
    );
    r.mean = mean_all;
    out.push(r);
    out.push(depth_row(
        fixture,
        &ia,
        &ib,
        (m.bbox_max - m.bbox_min).length(),
    ));
    out.push(stats_row(fixture, &ia.stats, &ib.stats));
    Ok((out, files))
}

/// SEMANTICS.md 14 depth: where A's alpha is at least 0.5, `|diff| <= 1e-3` of the bbox
/// diagonal on at least 99.9% of those pixels.
fn depth_row(fixture: &str, ia: &Image, ib: &Image, diagonal: f32) -> StageResult {
    let tol = DEPTH_DIAGONAL * diagonal;
    let (Some(da), Some(db)) = (&ia.depth, &ib.depth) else {
        return row(
            fixture,
            "render_depth",
            vec![],
            format!("{tol:.2e} on 99.9%"),
            false,
            "a backend returned no depth".into(),
        );
    };
    let errs: Vec<f64> = (0..da.len().min(db.len()))
        .filter(|&p| ia.rgba[4 * p + 3] >= 0.5)
        .map(|p| {
            let d = (da[p] - db[p]).abs() as f64;
            if d.is_nan() {
                f64::INFINITY
            } else {
                d
            }
        })
        .collect();
    let bad = errs.iter().filter(|&&e| e > tol as f64).count();
    let pass = da.len() == db.len() && bad as f64 <= (1.0 - PIXEL_FRACTION) * errs.len() as f64;
    row(
        fixture,
        "render_depth",
        errs.clone(),
        format!("{tol:.2e} on 99.9%"),
        pass,
        format!("{bad} of {} pixels with alpha >= 0.5 outside", errs.len()),
    )
}

/// SEMANTICS.md 14 render statistics: rays identical, the other totals within 0.1% (at
/// least 1: one flipped step decision on a frame with fewer than 1000 steps). The error is
/// the largest relative difference.
fn stats_row(fixture: &str, a: &RenderStats, b: &RenderStats) -> StageResult {
    let pairs = [
        (a.steps, b.steps),
        (a.samples_evaluated, b.samples_evaluated),
        (a.skipped_distance, b.skipped_distance),
        (a.skipped_occupancy, b.skipped_occupancy),
    ];
    let errs: Vec<f64> = pairs
        .iter()
        .map(|&(x, y)| x.abs_diff(y) as f64 / x.max(1) as f64)
        .collect();
    let pass = a.rays == b.rays
        && pairs
            .iter()
            .all(|&(x, y)| x.abs_diff(y) <= (x / 1000).max(1));
    row(
        fixture,
        "render_stats",
        errs,
        "rays equal, 0.1% (>= 1)".into(),
        pass,
        format!(
            "steps {}/{}, evaluated {}/{}, distance jumps {}/{}, occupancy skips {}/{}",
            a.steps,
            b.steps,
            a.samples_evaluated,
            b.samples_evaluated,
            a.skipped_distance,
            b.skipped_distance,
            a.skipped_occupancy,
            b.skipped_occupancy
        ),
    )
}

/// The middle z slice of a density grid of `shape` in storage order, as an x-by-y gray image.
fn density_slice(m: &Model, shape: [usize; 3], q: &[u8]) -> Vec<f32> {
    let k = shape[2] / 2;
    let mut v = Vec::with_capacity(shape[0] * shape[1]);
    for j in (0..shape[1]).rev() {
        for i in 0..shape[0] {
            let idx = reference::grid_index(m.conventions.grid_order, shape, i, j, k);
            v.push(q.get(idx).copied().unwrap_or(0) as f32 / 255.0);
        }
    }
    v
}

/// Writes `<case>-actual.png` (backend B), `-expected.png` (A) and `-difference.png` (a
/// heatmap, full scale `full_scale`) and records their paths.
#[allow(clippy::too_many_arguments)]
fn write_heatmaps(
    dir: &Path,
    case: &str,
    width: u32,
    height: u32,
    channels: usize,
    actual: &[f32],
    expected: &[f32],
    full_scale: f32,
    files: &mut Vec<String>,
) -> Result<(), ToolsError> {
    let img = |data| FloatImage {
        width,
        height,
        channels,
        data,
    };
    let written =
        write_comparison(dir, case, img(actual), img(expected), full_scale).map_err(|e| {
            ToolsError::Io {
                path: dir.display().to_string(),
                source: std::io::Error::other(e.to_string()),
            }
        })?;
    files.extend(
        [written.actual, written.expected, written.difference]
            .iter()
            .map(|p| p.display().to_string()),
    );
    Ok(())
}

/// Every `.gltf` / `.glb` directly under `dir`, sorted.
pub fn fixture_files(dir: &Path) -> Result<Vec<PathBuf>, ToolsError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| ToolsError::Io {
            path: dir.display().to_string(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")))
        .collect();
    files.sort();
    Ok(files)
}

/// Every node of every file under `conventions`; `progress(file)` is called before each file.
/// Writes `report.json` (and the heatmaps) under `o.out` when set.
pub fn compare_files<A: Backend, B: Backend>(
    a: &A,
    b: &B,
    files: &[PathBuf],
    conventions: &Conventions,
    o: &CompareOptions,
    progress: &mut dyn FnMut(&Path),
) -> Result<CompareReport, ToolsError> {
    let mut results = Vec::new();
    let mut images = Vec::new();
    for f in files {
        progress(f);
        let loaded =
            nerf_asset_format::Document::from_path(f, &Default::default()).map_err(|e| {
                ToolsError::Input {
                    path: f.display().to_string(),
                    location: "file".into(),
                    message: e.to_string(),
                }
            })?;
        let stem = f
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("fixture")
            .replace('.', "-");
        for node in &loaded.document.nodes {
            let name = if loaded.document.nodes.len() > 1 {
                format!("{stem}-node{}", node.node_index)
            } else {
                stem.clone()
            };
            let (rows, written) =
                compare_asset(a, b, &name, &node.asset, conventions, o).map_err(|e| {
                    ToolsError::Input {
                        path: f.display().to_string(),
                        location: format!("node {}", node.node_index),
                        message: e.to_string(),
                    }
                })?;
            results.extend(rows);
            images.extend(written);
        }
    }
    let report = CompareReport {
        backend_a: a.name(),
        backend_b: b.name(),
        options: ReportOptions {
            points: o.points,
            width: o.width,
            height: o.height,
            seed: o.seed,
        },
        results,
        images,
    };
    if let Some(out) = &o.out {
        std::fs::create_dir_all(out).map_err(|source| ToolsError::Io {
            path: out.display().to_string(),
            source,
        })?;
        let p = out.join("report.json");
        // Atomic (temporary file, fsync, rename): a failed run never leaves half a report;
        // the report directory holds the latest run's, so it is replaced.
        crate::images::write_atomic(&p, report.to_json().as_bytes(), Overwrite::Force).map_err(
            |e| ToolsError::Io {
                path: p.display().to_string(),
                source: std::io::Error::other(e.to_string()),
            },
        )?;
    }
    Ok(report)
}

/// [`compare_files`] over [`fixture_files`] of `dir`, default conventions.
pub fn compare_dir<A: Backend, B: Backend>(
    a: &A,
    b: &B,
    dir: &Path,
    o: &CompareOptions,
) -> Result<CompareReport, ToolsError> {
    let files = fixture_files(dir)?;
    compare_files(a, b, &files, &Conventions::default(), o, &mut |_| {})
}

#[cfg(test)]
mod tests {
    use super::*;
    use nerf_asset_core::BackendError;
    use nerf_asset_cpu::{Cpu, CpuModel};
    use nerf_asset_testkit::example::{example_asset, ExampleShape};

    /// The CPU backend with `skew` added to its spatial outputs and pixels: a backend that
    /// disagrees, to prove the comparison can fail.
    struct Skewed(Cpu, f32);

    impl Backend for Skewed {
        type Model = CpuModel;
        fn name(&self) -> String {
            "skewed cpu".into()
        }
        fn prepare(&self, m: &Model) -> Result<CpuModel, BackendError> {
            self.0.prepare(m)
        }
        fn render_controlled(
            &self,
            m: &CpuModel,
            c: &Camera,
            o: &RenderOptions,
            control: &nerf_asset_core::Control,
        ) -> Result<Image, BackendError> {
            let mut i = self.0.render_controlled(m, c, o, control)?;
            i.rgba.iter_mut().for_each(|v| *v += self.1);
            Ok(i)
        }
        fn hash_indices(
            &self,
            m: &CpuModel,
            p: &[Vec3],
            l: usize,
        ) -> Result<Vec<[u32; 8]>, BackendError> {
            self.0.hash_indices(m, p, l)
        }
        fn encode(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<f32>, BackendError> {
            self.0.encode(m, p)
        }
        fn spatial(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<f32>, BackendError> {
            let mut s = self.0.spatial(m, p)?;
            s.iter_mut().for_each(|v| *v += self.1);
            Ok(s)
        }
        fn view(&self, m: &CpuModel, f: &[f32], d: &[Vec3]) -> Result<Vec<f32>, BackendError> {
            self.0.view(m, f, d)
        }
        fn density_nodes(&self, m: &CpuModel, s: [usize; 3]) -> Result<Vec<f32>, BackendError> {
            self.0.density_nodes(m, s)
        }
        fn occupancy(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<bool>, BackendError> {
            self.0.occupancy(m, p)
        }
        fn distance(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<f32>, BackendError> {
            self.0.distance(m, p)
        }
    }

    fn options() -> CompareOptions {
        CompareOptions {
            points: 300,
            width: 12,
            height: 10,
            ..Default::default()
        }
    }

    fn verdicts(rows: &[StageResult]) -> Vec<(&str, bool)> {
        rows.iter().map(|r| (r.stage.as_str(), r.pass)).collect()
    }

    #[test]
    fn a_disagreeing_backend_fails_the_stages_it_skews() {
        let asset = example_asset(&ExampleShape::small(), 5, false);
        let c = Conventions::default();
        let (same, _) =
            compare_asset(&Cpu::new(), &Cpu::new(), "x", &asset, &c, &options()).unwrap();
        assert!(same.iter().all(|r| r.pass && r.max == 0.0), "{same:?}");

        let skew = Skewed(Cpu::new(), 0.05);
        let (rows, _) = compare_asset(&Cpu::new(), &skew, "x", &asset, &c, &options()).unwrap();
        assert_eq!(
            verdicts(&rows),
            [
                ("hash_indices", true),
                ("encode", true),
                ("spatial", false),
                ("view", true),
                ("occupancy", true),
                ("distance", true),
                ("density_nodes", true),
                ("baked_density", true),
                ("render", false),
                ("render_depth", true),
                ("render_stats", true),
            ]
        );
        let spatial = &rows[2];
        assert!((spatial.max - 0.05).abs() < 1e-3, "{spatial:?}");
        let report = CompareReport {
            backend_a: "a".into(),
            backend_b: "b".into(),
            options: ReportOptions {
                points: 1,
                width: 1,
                height: 1,
                seed: 1,
            },
            results: rows,
            images: vec![],
        };
        assert!(!report.passed());
        assert_eq!(report.failures().count(), 2);
        assert!(report.table().contains("FAIL"));
        let json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
        assert_eq!(json["results"][8]["stage"], "render");
        assert_eq!(json["results"][8]["pass"], false);
    }

    #[test]
    fn summary_gives_max_mean_and_p999() {
        let e: Vec<f64> = (1..=2000).map(|i| i as f64).collect();
        let (max, mean, p) = summary(e);
        assert_eq!((max, mean, p), (2000.0, 1000.5, 1998.0));
        assert_eq!(summary(vec![]), (0.0, 0.0, 0.0));
    }
}
