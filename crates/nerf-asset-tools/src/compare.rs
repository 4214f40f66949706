//! Stage-by-stage comparison of two backends over a set of assets (`cargo xtask compare`):
//! hash indices, encoding, spatial and vdep MLPs, occupancy, density nodes / baked grid and
//! rendered pixels, each with max / mean / p99.9 error against the SEMANTICS.md section 14
//! tolerance; a text table, a JSON report and actual/difference heatmap PNGs per fixture.
//!
//! Backend A is the reference (normally the CPU). Generic over [`Backend`], so any pair works;
//! [`compare_dir`] drives [`nerf_asset::AnyBackend`]s over a fixtures folder.

use std::path::{Path, PathBuf};

use glam::Vec3;
use nerf_asset::{AnyBackend, Backend};
use nerf_asset_core::{
    reference, resolve_orbit, Asset, Camera, CameraRequest, Conventions, GridMode, Model,
    RenderOptions,
};
use serde::Serialize;

use crate::images::{write_comparison, FloatImage};
use crate::ToolsError;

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
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            points: 2048,
            width: 48,
            height: 36,
            seed: 1,
            out: None,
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
    pub results: Vec<StageResult>,
}

impl CompareReport {
    pub fn passed(&self) -> bool {
        self.results.iter().all(|r| r.pass)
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

/// `|a - b|` per value and whether each is within `abs + rel |a|`.
fn float_row(fixture: &str, stage: &str, a: &[f32], b: &[f32], abs: f32, rel: f32) -> StageResult {
    let errs: Vec<f64> = a.iter().zip(b).map(|(x, y)| (x - y).abs() as f64).collect();
    let bad = a
        .iter()
        .zip(b)
        .filter(|(x, y)| (*x - *y).abs() > abs + rel * x.abs() || (*x - *y).is_nan())
        .count();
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

fn seeded_points(seed: u64, n: usize, lo: Vec3, hi: Vec3) -> Vec<Vec3> {
    // SplitMix64: deterministic without pulling a RNG crate into the tools.
    let mut s = seed;
    let mut next = move || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    };
    let ext = hi - lo;
    (0..n)
        .map(|_| lo - ext * 0.1 + Vec3::new(next(), next(), next()) * ext * 1.2)
        .collect()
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

/// Known driver problems (data, keyed by adapter name): render rows on these adapters are
/// reported but do not fail the comparison.
pub const KNOWN_RENDER_PROBLEMS: &[(&str, &str)] = &[(
    "llvmpipe",
    "llvmpipe caps loop iterations per invocation (65535, shared by nested loops): long rays stop early",
)];

/// Compares every stage of one asset on backends `a` (reference) and `b`.
pub fn compare_asset<A: Backend, B: Backend>(
    a: &A,
    b: &B,
    fixture: &str,
    asset: &Asset,
    conventions: &Conventions,
    o: &CompareOptions,
) -> Result<Vec<StageResult>, ToolsError> {
    let m = Model::new(asset, conventions)?;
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
    out.push(float_row(fixture, "encode", &ea, &eb, 1e-5, 1e-5));
    let (sa, sb) = (a.spatial(&ma, &pts)?, b.spatial(&mb, &pts)?);
    out.push(float_row(fixture, "spatial", &sa, &sb, 1e-4, 1e-4));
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
    out.push(float_row(fixture, "view", &va, &vb, 1e-4, 1e-4));

    let (oa, ob) = (a.occupancy(&ma, &pts)?, b.occupancy(&mb, &pts)?);
    let bad = oa.iter().zip(&ob).filter(|(x, y)| x != y).count();
    // Float points may land on either side of a node plane (SEMANTICS.md 14 pins identity only
    // on identical grid coordinates): allow 0.1% here.
    out.push(row(
        fixture,
        "occupancy",
        oa.iter()
            .zip(&ob)
            .map(|(x, y)| (x != y) as u8 as f64)
            .collect(),
        "<= 0.1% differ".into(),
        bad * 1000 <= oa.len(),
        format!("{bad} of {} differ", oa.len()),
    ));

    let shape = asset.density.shape;
    let (da, db) = (a.density_nodes(&ma, shape)?, b.density_nodes(&mb, shape)?);
    out.push(float_row(fixture, "density_nodes", &da, &db, 1e-4, 1e-4));
    let q =
        |v: f32| (v.clamp(0.0, m.density.max) / m.density.max.max(f32::MIN_POSITIVE) * 255.0) as u8;
    let lsb: Vec<f64> = da
        .iter()
        .zip(&db)
        .map(|(x, y)| q(*x).abs_diff(q(*y)) as f64)
        .collect();
    let off = lsb.iter().filter(|&&d| d > 0.0).count();
    let pass = lsb.iter().all(|&d| d <= 1.0) && off * 1000 <= lsb.len().max(1000);
    out.push(row(
        fixture,
        "baked_density",
        lsb,
        "1 LSB on <= 0.1%".into(),
        pass,
        format!("{off} nodes differ"),
    ));

    let (params, _) = resolve_orbit(
        asset,
        &CameraRequest {
            width: o.width,
            height: o.height,
            ..Default::default()
        },
    );
    let cam = Camera::orbit(&params, o.width, o.height);
    let ro = RenderOptions::from_asset(asset);
    let (ia, ib) = (a.render(&ma, &cam, &ro)?, b.render(&mb, &cam, &ro)?);
    let n = ia.rgba.len() / 4;
    let per_pixel: Vec<f64> = (0..n)
        .map(|p| {
            (0..4)
                .map(|c| (ia.rgba[4 * p + c] - ib.rgba[4 * p + c]).abs() as f64)
                .fold(0.0, f64::max)
        })
        .collect();
    let mean_all = ia
        .rgba
        .iter()
        .zip(&ib.rgba)
        .map(|(x, y)| (x - y).abs() as f64)
        .sum::<f64>()
        / ia.rgba.len().max(1) as f64;
    let within = per_pixel.iter().filter(|&&d| d <= 2.0 / 255.0).count();
    let mut pass = within as f64 >= 0.999 * n as f64 && mean_all <= 0.25 / 255.0;
    let mut note = format!(
        "{:.3}% within 2/255, mean {:.3}/255",
        100.0 * within as f64 / n.max(1) as f64,
        mean_all * 255.0
    );
    let bname = b.name();
    if !pass {
        if let Some((_, why)) = KNOWN_RENDER_PROBLEMS
            .iter()
            .find(|(k, _)| bname.contains(k) || a.name().contains(k))
        {
            pass = true;
            note += &format!("; known driver problem, not counted: {why}");
        }
    }
    if let Some(dir) = &o.out {
        let img = |i: &nerf_asset_core::Image| -> Vec<f32> { i.rgba.clone() };
        let (pa, pb) = (img(&ia), img(&ib));
        write_comparison(
            dir,
            &format!("{fixture}-render"),
            FloatImage {
                width: o.width,
                height: o.height,
                channels: 4,
                data: &pb,
            },
            FloatImage {
                width: o.width,
                height: o.height,
                channels: 4,
                data: &pa,
            },
            8.0 / 255.0,
        )
        .map_err(|e| ToolsError::Io {
            path: dir.display().to_string(),
            source: std::io::Error::other(e.to_string()),
        })?;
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
    Ok(out)
}

/// Every `.gltf` / `.glb` under `dir` (sorted), each node of each file under default conventions.
pub fn compare_dir(
    a: &AnyBackend,
    b: &AnyBackend,
    dir: &Path,
    o: &CompareOptions,
) -> Result<CompareReport, ToolsError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| ToolsError::Io {
            path: dir.display().to_string(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")))
        .collect();
    files.sort();
    let mut results = Vec::new();
    for f in &files {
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
        for (k, node) in loaded.document.nodes.iter().enumerate() {
            let name = if loaded.document.nodes.len() > 1 {
                format!("{stem}-node{k}")
            } else {
                stem.clone()
            };
            results.extend(compare_asset(
                a,
                b,
                &name,
                &node.asset,
                &Conventions::default(),
                o,
            )?);
        }
    }
    let report = CompareReport {
        backend_a: a.name(),
        backend_b: b.name(),
        results,
    };
    if let Some(out) = &o.out {
        std::fs::create_dir_all(out).map_err(|source| ToolsError::Io {
            path: out.display().to_string(),
            source,
        })?;
        let p = out.join("report.json");
        std::fs::write(&p, report.to_json()).map_err(|source| ToolsError::Io {
            path: p.display().to_string(),
            source,
        })?;
    }
    Ok(report)
}
