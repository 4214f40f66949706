//! `nerf-asset query`: evaluate the network at points (and directions) and stream the results
//! (raw spatial output, sigma, diffuse, features, raw vdep output, final colour) to a table
//! file, `.csv`, `.json`, `.npy` or `.npz` by extension. The file formats are
//! [`crate::tables`]; this module names the query's columns ([`Columns::query`]) and runs it.
//!
//! Columns, in order (CSV header names; NPY has the same columns in this order; JSON fields and
//! NPZ arrays are the groups, named in brackets): `[point] x y z`, with directions
//! `[dir] dx dy dz` (normalized), `[spatial] s0 ..` (raw spatial output), `[sigma] sigma`,
//! `[diffuse] diffuse_r diffuse_g diffuse_b`, `[features] f0 ..` (features after
//! `feature_activation`), and with directions `[vdep] v0 ..` (raw vdep output) and
//! `[color] color_r color_g color_b` (SEMANTICS.md section 7 per-sample colour; under
//! `deferred` the additive value a lone sample would give).

use std::path::Path;

use nerf_asset_core::{Backend, Model};

use crate::error::ToolsError;
pub use crate::tables::{
    read_table, read_vec3s, write_vec3s, Columns, DataFormat, Table, TableWriter, Vec3Reader,
    MAX_JSON_INPUT,
};

/// Points evaluated per backend call.
pub const QUERY_CHUNK: usize = 1 << 16;

impl Columns {
    /// The query columns for a model (with or without directions).
    pub fn query(model: &Model, dirs: bool) -> Columns {
        let names = |p: &str, n: usize| (0..n).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        let mut groups = vec![("point".to_string(), s(&["x", "y", "z"]))];
        if dirs {
            groups.push(("dir".into(), s(&["dx", "dy", "dz"])));
        }
        groups.push(("spatial".into(), names("s", model.spatial_outputs())));
        groups.push(("sigma".into(), s(&["sigma"])));
        groups.push((
            "diffuse".into(),
            s(&["diffuse_r", "diffuse_g", "diffuse_b"]),
        ));
        groups.push(("features".into(), names("f", model.n_spatial_features)));
        if dirs {
            groups.push(("vdep".into(), names("v", model.vdep_outputs())));
            groups.push(("color".into(), s(&["color_r", "color_g", "color_b"])));
        }
        Columns { groups }
    }
}

/// What a query run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QuerySummary {
    pub points: u64,
    pub with_dirs: bool,
}

/// `nerf-asset query`: reads `points` (and `dirs`, one per point), evaluates them with
/// `backend` and streams the results to `out` (format by extension). `progress` gets the
/// number of points done.
pub fn run_query<B: Backend>(
    backend: &B,
    model: &Model,
    prepared: &B::Model,
    points: &Path,
    dirs: Option<&Path>,
    out: &Path,
    progress: &mut dyn FnMut(u64),
) -> Result<QuerySummary, ToolsError> {
    let mut pr = Vec3Reader::open(points)?;
    let mut dr = dirs.map(Vec3Reader::open).transpose()?;
    let columns = Columns::query(model, dr.is_some());
    let mut w = TableWriter::create(out, columns)?;
    let (ns, nf, nv) = (
        model.spatial_outputs(),
        model.n_spatial_features,
        model.vdep_outputs(),
    );
    let mut done = 0u64;
    let mut row = Vec::with_capacity(w.columns.width());
    loop {
        let pts = pr.next_chunk(QUERY_CHUNK)?;
        let ds = match &mut dr {
            Some(r) => Some(r.next_chunk(pts.len().max(1))?),
            None => None,
        };
        if let (Some(ds), Some(dpath)) = (&ds, dirs) {
            if ds.len() != pts.len() {
                let which = if ds.len() < pts.len() {
                    "fewer"
                } else {
                    "more"
                };
                return Err(ToolsError::input(
                    dpath,
                    format!("row {}", done + ds.len().min(pts.len()) as u64),
                    format!(
                        "has {which} directions than {} has points",
                        points.display()
                    ),
                ));
            }
        }
        if pts.is_empty() {
            break;
        }
        let q = backend.query(prepared, model, &pts, ds.as_deref())?;
        for (i, p) in pts.iter().enumerate() {
            row.clear();
            row.extend_from_slice(&p.to_array());
            if let Some(ds) = &ds {
                row.extend_from_slice(&ds[i].normalize_or_zero().to_array());
            }
            row.extend_from_slice(&q.spatial[i * ns..(i + 1) * ns]);
            row.push(q.sigma[i]);
            row.extend_from_slice(&q.diffuse[i]);
            row.extend_from_slice(&q.features[i * nf..(i + 1) * nf]);
            if ds.is_some() {
                row.extend_from_slice(&q.vdep[i * nv..(i + 1) * nv]);
                row.extend_from_slice(&q.color[i]);
            }
            w.write_row(&row)?;
        }
        done += pts.len() as u64;
        progress(done);
    }
    let with_dirs = dr.is_some();
    w.finish()?;
    Ok(QuerySummary {
        points: done,
        with_dirs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{AnalyticKind, SynthKind, SynthSpec};
    use nerf_asset_core::{ColorMode, Conventions, Vec3};
    use nerf_asset_cpu::Cpu;

    fn pts() -> Vec<Vec3> {
        vec![
            Vec3::new(0.1, -0.25, 0.3),
            Vec3::new(-0.7, 0.125, 1.0e-7),
            Vec3::new(0.333_333_34, 0.5, -0.9),
        ]
    }

    #[test]
    fn query_results_round_trip_and_match_the_backend() {
        let cpu = Cpu::new();
        let spec = SynthSpec::new(SynthKind::Random, false).with_seed(4);
        let (asset, _) = crate::synth::synthesize(&cpu, &spec, &mut |_| {}).unwrap();
        let model = Model::new(&asset, &spec.conventions).unwrap();
        let prepared = cpu.prepare(&model).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let pin = dir.path().join("p.csv");
        let din = dir.path().join("d.npy");
        let ds = vec![
            Vec3::X,
            Vec3::new(0.0, 3.0, 4.0),
            Vec3::new(-1.0, -1.0, 0.0),
        ];
        write_vec3s(&pin, &pts()).unwrap();
        write_vec3s(&din, &ds).unwrap();
        let want = cpu.query(&prepared, &model, &pts(), Some(&ds)).unwrap();
        let mut tables = Vec::new();
        for ext in ["csv", "json", "npy", "npz"] {
            let out = dir.path().join(format!("out.{ext}"));
            let s =
                run_query(&cpu, &model, &prepared, &pin, Some(&din), &out, &mut |_| {}).unwrap();
            assert_eq!(s.points, 3);
            let t = read_table(&out).unwrap();
            let cols = Columns::query(&model, true);
            assert_eq!(t.rows.len(), 3);
            assert!(t.rows.iter().all(|r| r.len() == cols.width()), "{ext}");
            for (i, r) in t.rows.iter().enumerate() {
                let ns = model.spatial_outputs();
                assert_eq!(&r[6..6 + ns], &want.spatial[i * ns..(i + 1) * ns], "{ext}");
                let color = &r[r.len() - 3..];
                for (c, w) in color.iter().zip(want.color[i]) {
                    assert!((c - w).abs() < 1e-6, "{ext}");
                }
            }
            tables.push(t.rows);
        }
        assert_eq!(tables[0], tables[1]);
        assert_eq!(tables[0], tables[2]);
        assert_eq!(tables[0], tables[3]);
        // The .npz holds one array per group, named and shaped as documented.
        let arrays = crate::tables::read_npz(&dir.path().join("out.npz")).unwrap();
        let cols = Columns::query(&model, true);
        let got: Vec<(&str, Vec<u64>)> = arrays
            .iter()
            .map(|a| (a.name.as_str(), a.shape.clone()))
            .collect();
        let (ns, nf, nv) = (
            model.spatial_outputs() as u64,
            model.n_spatial_features as u64,
            model.vdep_outputs() as u64,
        );
        assert_eq!(
            got,
            vec![
                ("point", vec![3, 3]),
                ("dir", vec![3, 3]),
                ("spatial", vec![3, ns]),
                ("sigma", vec![3]),
                ("diffuse", vec![3, 3]),
                ("features", vec![3, nf]),
                ("vdep", vec![3, nv]),
                ("color", vec![3, 3]),
            ]
        );
        assert_eq!(
            arrays.iter().map(|a| a.name.as_str()).collect::<Vec<_>>(),
            cols.group_names()
        );
        let sigma = &arrays[3].data;
        for (i, r) in tables[0].iter().enumerate() {
            assert_eq!(sigma[i], r[6 + ns as usize], "sigma of row {i}");
            assert!((sigma[i] - want.sigma[i]).abs() <= 1e-6 * want.sigma[i].abs().max(1.0));
        }
        // Without directions there are no vdep or colour columns.
        let out = dir.path().join("nodir.csv");
        run_query(&cpu, &model, &prepared, &pin, None, &out, &mut |_| {}).unwrap();
        let t = read_table(&out).unwrap();
        assert_eq!(t.names.unwrap(), Columns::query(&model, false).names());
        // Mismatched direction count is an error naming the directions file.
        let short = dir.path().join("short.csv");
        write_vec3s(&short, &ds[..2]).unwrap();
        let e = run_query(
            &cpu,
            &model,
            &prepared,
            &pin,
            Some(&short),
            &out,
            &mut |_| {},
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("short.csv") && e.contains("fewer"), "{e}");
    }

    #[test]
    fn analytic_colours_through_the_cpu_backend() {
        let cpu = Cpu::new();
        for c in [
            Conventions::default(),
            Conventions {
                color_mode: ColorMode::LogitSum,
                grid_mode: nerf_asset_core::GridMode::Tcnn,
                ..Conventions::default()
            },
        ] {
            for kind in [
                AnalyticKind::Sphere,
                AnalyticKind::TwoSpheres,
                AnalyticKind::Highlight,
            ] {
                let spec = SynthSpec::new(SynthKind::Analytic(kind), false).with_conventions(c);
                let (asset, _) = crate::synth::build_unbaked(&spec).unwrap();
                let model = Model::new(&asset, &c).unwrap();
                let prepared = cpu.prepare(&model).unwrap();
                // Points on the surfaces, seen head-on from outside.
                let mut p = Vec::new();
                let mut d = Vec::new();
                let balls: Vec<(Vec3, f32)> = match kind {
                    AnalyticKind::TwoSpheres => crate::synth::analytic::TWO_SPHERES
                        .iter()
                        .map(|b| (Vec3::from(b.center), b.radius))
                        .collect(),
                    _ => vec![(Vec3::ZERO, 0.5)],
                };
                for (center, r) in balls {
                    for n in [
                        Vec3::X,
                        -Vec3::Y,
                        Vec3::Z,
                        Vec3::new(1.0, 1.0, 0.5).normalize(),
                    ] {
                        p.push(center + r * n);
                        d.push(-n);
                    }
                }
                let q = cpu.query(&prepared, &model, &p, Some(&d)).unwrap();
                for i in 0..p.len() {
                    let want = kind.expected_color(p[i], d[i], &c);
                    for ch in 0..3 {
                        assert!(
                            (q.color[i][ch] - want[ch]).abs() < 2e-3,
                            "{kind:?} {c:?} at {}: {:?} vs {want:?}",
                            p[i],
                            q.color[i]
                        );
                    }
                    // sigma dt = 1 on the analytic surface, up to the interpolation error.
                    assert!(q.sigma[i] > 1.0, "{kind:?}: surface sigma {}", q.sigma[i]);
                }
            }
        }
    }
}
