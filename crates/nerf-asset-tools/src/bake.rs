//! `bake`: recompute the density and distance grids of an asset from its MLP (SEMANTICS.md
//! section 8), keeping every other field.
//!
//! Density: spatial output 0 at every node (node positions under `grid_align`, storage under
//! `grid_order`), quantized as the reference exporter does: `density_max` = the maximum,
//! `q = trunc(clamp(D / density_max * 255, 0, 255))`; nothing positive gives
//! `density_max = 1`, all q = 0. Distance: for every distance node, `max(0, e - h)` with `e`
//! the exact Euclidean distance to the nearest occupied density node ([`crate::edt`]) and `h`
//! the diagonal of one density cell, quantized `trunc(sqrt(d / distance_max) * 255)`;
//! nothing occupied gives `distance_max = 0`, all q = 0.
//!
//! The density nodes are evaluated through the backend's `spatial` probe in chunks of
//! storage order (rather than one `density_nodes` call) so that progress can be reported and
//! transient memory stays bounded; both compute the same values (tested).

use std::time::Instant;

use nerf_asset_core::model::q_tau;
use nerf_asset_core::reference::grid_index;
use nerf_asset_core::{Backend, CancelToken, Conventions, GridAlign, GridOrder, Model, Vec3};
use nerf_asset_format::{Asset, Grid};

use rayon::prelude::*;

use crate::edt;
use crate::error::ToolsError;

/// Nodes evaluated per backend call.
const CHUNK: usize = 1 << 18;

/// Overrides of a bake; `None` keeps the asset's shape.
#[derive(Debug, Clone, Default)]
pub struct BakeOptions {
    pub density_shape: Option<[usize; 3]>,
    pub distance_shape: Option<[usize; 3]>,
    /// Polled between chunks of density nodes: once cancelled, the bake stops with
    /// [`BackendError::Cancelled`](nerf_asset::BackendError::Cancelled).
    pub cancel: Option<CancelToken>,
}

/// Which part of a bake a progress report is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BakeStage {
    /// Density nodes evaluated so far (`done` of `total` nodes).
    Density,
    /// Distance transform passes (0..=1 of 1).
    Distance,
}

/// One progress report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BakeProgress {
    pub stage: BakeStage,
    pub done: u64,
    pub total: u64,
}

/// What a bake produced, for the CLI summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BakeReport {
    pub density_shape: [usize; 3],
    pub distance_shape: [usize; 3],
    pub density_max: f32,
    pub distance_max: f32,
    pub q_tau: u32,
    pub occupied_nodes: u64,
    pub density_seconds: f64,
    pub distance_seconds: f64,
}

/// Per-axis node coordinates of a grid: SEMANTICS.md section 8 (`grid_align`), computed in
/// the same f32 operations as `bbox_min + ijk / (N - 1) * extent` per component.
pub fn axis_coords(align: GridAlign, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    let extent = hi - lo;
    (0..n)
        .map(|i| {
            let u = match align {
                GridAlign::Node => i as f32 / (n.max(2) - 1) as f32,
                GridAlign::Cell => (i as f32 + 0.5) / n as f32,
            };
            lo + u * extent
        })
        .collect()
}

/// Node (i, j, k) stored at flat index `idx` under `order`.
pub fn unflatten(order: GridOrder, shape: [usize; 3], idx: usize) -> [usize; 3] {
    let [nx, ny, nz] = shape;
    match order {
        GridOrder::C => [idx / (ny * nz), idx / nz % ny, idx % nz],
        GridOrder::F => [idx % nx, idx / nx % ny, idx / (nx * ny)],
    }
}

/// Asset-frame positions of grid nodes, per axis, under `model`'s conventions.
pub struct NodeLattice {
    pub shape: [usize; 3],
    pub order: GridOrder,
    pub coords: [Vec<f32>; 3],
}

impl NodeLattice {
    pub fn new(model: &Model, shape: [usize; 3]) -> NodeLattice {
        let c = &model.conventions;
        NodeLattice::with(
            c.grid_align,
            c.grid_order,
            model.bbox_min,
            model.bbox_max,
            shape,
        )
    }

    /// The lattice of `shape` in the box `[lo, hi]` under the given order and alignment.
    pub fn with(
        align: GridAlign,
        order: GridOrder,
        lo: Vec3,
        hi: Vec3,
        shape: [usize; 3],
    ) -> NodeLattice {
        NodeLattice {
            shape,
            order,
            coords: [
                axis_coords(align, shape[0], lo.x, hi.x),
                axis_coords(align, shape[1], lo.y, hi.y),
                axis_coords(align, shape[2], lo.z, hi.z),
            ],
        }
    }

    /// Position of the node stored at flat index `idx`.
    #[inline]
    pub fn position(&self, idx: usize) -> Vec3 {
        let [i, j, k] = unflatten(self.order, self.shape, idx);
        Vec3::new(self.coords[0][i], self.coords[1][j], self.coords[2][k])
    }

    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The vector of node spacings' length (the diagonal of one cell).
    pub fn cell_diagonal(&self) -> f32 {
        let step = |c: &Vec<f32>| if c.len() > 1 { c[1] - c[0] } else { 0.0 };
        Vec3::new(
            step(&self.coords[0]),
            step(&self.coords[1]),
            step(&self.coords[2]),
        )
        .length()
    }
}

/// Spatial output 0 at the given flat node indices, evaluated through `backend.spatial`.
pub fn spatial0_at<B: Backend>(
    backend: &B,
    prepared: &B::Model,
    model: &Model,
    lattice: &NodeLattice,
    indices: &[usize],
) -> Result<Vec<f32>, ToolsError> {
    let pts: Vec<Vec3> = indices.par_iter().map(|&i| lattice.position(i)).collect();
    let out = backend.spatial(prepared, &pts)?;
    let stride = model.spatial_outputs();
    Ok(out.chunks_exact(stride).map(|s| s[0]).collect())
}

/// Raw spatial output 0 at every node of a density grid of `shape`, in storage order.
pub fn density_values<B: Backend>(
    backend: &B,
    prepared: &B::Model,
    model: &Model,
    shape: [usize; 3],
    cancel: Option<&CancelToken>,
    progress: &mut dyn FnMut(BakeProgress),
) -> Result<Vec<f32>, ToolsError> {
    let lattice = NodeLattice::new(model, shape);
    let total = lattice.len();
    let stride = model.spatial_outputs();
    let mut values = Vec::with_capacity(total);
    let mut pts = Vec::with_capacity(CHUNK.min(total));
    let mut start = 0;
    while start < total {
        if let Some(c) = cancel {
            c.check()?;
        }
        let end = (start + CHUNK).min(total);
        pts.clear();
        (start..end)
            .into_par_iter()
            .map(|i| lattice.position(i))
            .collect_into_vec(&mut pts);
        let out = backend.spatial(prepared, &pts)?;
        values.extend(out.chunks_exact(stride).map(|s| s[0]));
        start = end;
        progress(BakeProgress {
            stage: BakeStage::Density,
            done: end as u64,
            total: total as u64,
        });
    }
    Ok(values)
}

/// The reference exporter's density quantization (with SEMANTICS.md's nothing-positive case).
pub fn quantize_density(values: &[f32]) -> Result<Grid, ToolsError> {
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        return Err(ToolsError::Bake(format!(
            "spatial output 0 is {bad} at a density node"
        )));
    }
    let max = values
        .par_iter()
        .copied()
        .reduce(|| f32::NEG_INFINITY, f32::max);
    if max <= 0.0 {
        return Ok(Grid {
            shape: [0; 3],
            data: vec![0; values.len()],
            max: 1.0,
        });
    }
    let data = values
        .par_iter()
        .map(|&d| (d / max * 255.0).clamp(0.0, 255.0) as u8)
        .collect();
    Ok(Grid {
        shape: [0; 3],
        data,
        max,
    })
}

/// The distance grid of `shape` from a quantized density grid, under `model`'s conventions
/// (bbox, grid order and alignment) and the asset's `sigma_threshold`.
pub fn distance_grid(
    model: &Model,
    density: &Grid,
    sigma_threshold: f32,
    shape: [usize; 3],
) -> Grid {
    let q_tau = q_tau(density.max, sigma_threshold);
    let dens = NodeLattice::new(model, density.shape);
    let dist = NodeLattice::new(model, shape);
    let [nx, ny, nz] = density.shape;
    let order = model.conventions.grid_order;
    let mut occupied = vec![false; nx * ny * nz];
    occupied
        .par_chunks_mut(ny * nz)
        .enumerate()
        .for_each(|(i, row)| {
            for j in 0..ny {
                for k in 0..nz {
                    row[j * nz + k] =
                        density.data[grid_index(order, density.shape, i, j, k)] as u32 >= q_tau;
                }
            }
        });
    let n = shape.iter().product();
    if !occupied.iter().any(|&o| o) {
        return Grid {
            shape,
            data: vec![0; n],
            max: 0.0,
        };
    }
    let f64s = |c: &Vec<f32>| c.iter().map(|&v| v as f64).collect::<Vec<f64>>();
    let src = [
        f64s(&dens.coords[0]),
        f64s(&dens.coords[1]),
        f64s(&dens.coords[2]),
    ];
    let dst = [
        f64s(&dist.coords[0]),
        f64s(&dist.coords[1]),
        f64s(&dist.coords[2]),
    ];
    let d2 = edt::squared_distance(
        &occupied,
        [&src[0], &src[1], &src[2]],
        [&dst[0], &dst[1], &dst[2]],
    );
    let h = dens.cell_diagonal() as f64;
    let d: Vec<f32> = d2
        .par_iter()
        .map(|&s| (s.sqrt() - h).max(0.0) as f32)
        .collect();
    let max = d.par_iter().copied().reduce(|| 0.0, f32::max);
    let mut data = vec![0u8; n];
    if max > 0.0 {
        let [_, my, mz] = shape;
        // d is C order [a][b][c]; store under grid_order.
        let q: Vec<u8> = d
            .par_iter()
            .map(|&v| ((v / max).sqrt() * 255.0).clamp(0.0, 255.0) as u8)
            .collect();
        for (flat_c, &v) in q.iter().enumerate() {
            let (a, b, c) = (flat_c / (my * mz), flat_c / mz % my, flat_c % mz);
            data[grid_index(order, shape, a, b, c)] = v;
        }
    }
    Grid { shape, data, max }
}

/// Rebakes both grids of `asset` under `conventions`, keeping every other field.
pub fn bake<B: Backend>(
    backend: &B,
    asset: &Asset,
    conventions: &Conventions,
    options: &BakeOptions,
    progress: &mut dyn FnMut(BakeProgress),
) -> Result<(Asset, BakeReport), ToolsError> {
    let density_shape = options.density_shape.unwrap_or(asset.density.shape);
    let distance_shape = options.distance_shape.unwrap_or(asset.distance.shape);
    for (name, s) in [("density", density_shape), ("distance", distance_shape)] {
        if s.contains(&0) {
            return Err(ToolsError::Bake(format!(
                "{name} shape {s:?} has a zero dimension"
            )));
        }
        if s.iter()
            .try_fold(1usize, |a, &b| a.checked_mul(b))
            .is_none_or(|n| n > 1 << 30)
        {
            return Err(ToolsError::Bake(format!(
                "{name} shape {s:?} exceeds 2^30 voxels"
            )));
        }
    }
    let model = Model::new(asset, conventions)?;
    let prepared = backend.prepare(&model)?;
    let t0 = Instant::now();
    let values = density_values(
        backend,
        &prepared,
        &model,
        density_shape,
        options.cancel.as_ref(),
        progress,
    )?;
    let mut density = quantize_density(&values)?;
    drop(values);
    density.shape = density_shape;
    let density_seconds = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    progress(BakeProgress {
        stage: BakeStage::Distance,
        done: 0,
        total: 1,
    });
    let distance = distance_grid(&model, &density, asset.sigma_threshold, distance_shape);
    progress(BakeProgress {
        stage: BakeStage::Distance,
        done: 1,
        total: 1,
    });
    let q_tau = q_tau(density.max, asset.sigma_threshold);
    let report = BakeReport {
        density_shape,
        distance_shape,
        density_max: density.max,
        distance_max: distance.max,
        q_tau,
        occupied_nodes: density
            .data
            .par_iter()
            .filter(|&&q| q as u32 >= q_tau)
            .count() as u64,
        density_seconds,
        distance_seconds: t1.elapsed().as_secs_f64(),
    };
    let mut out = asset.clone();
    out.density = density;
    out.distance = distance;
    Ok((out, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{AnalyticKind, SynthKind, SynthSpec};
    use nerf_asset_cpu::Cpu;

    fn sphere(conventions: Conventions) -> (Asset, Model) {
        let spec = SynthSpec::new(SynthKind::Analytic(AnalyticKind::Sphere), false)
            .with_conventions(conventions);
        let (asset, _) = crate::synth::synthesize(&Cpu::new(), &spec, &mut |_| {}).unwrap();
        let model = Model::new(&asset, &conventions).unwrap();
        (asset, model)
    }

    #[test]
    fn sphere_bake_gives_the_analytic_occupancy() {
        for c in [
            Conventions::default(),
            Conventions {
                grid_order: GridOrder::F,
                grid_align: GridAlign::Cell,
                ..Conventions::default()
            },
        ] {
            let (asset, model) = sphere(c);
            let lattice = NodeLattice::new(&model, asset.density.shape);
            let cell = lattice.cell_diagonal();
            let q_tau = q_tau(asset.density.max, asset.sigma_threshold);
            let mut wrong = 0;
            for idx in 0..lattice.len() {
                let r = lattice.position(idx).length();
                let occ = asset.density.data[idx] as u32 >= q_tau;
                if (r < 0.5 - cell && !occ) || (r > 0.5 + cell && occ) {
                    wrong += 1;
                }
            }
            assert_eq!(wrong, 0, "{c:?}: nodes off the analytic occupancy");
            assert!(
                asset.distance.max > 0.4,
                "distance_max {}",
                asset.distance.max
            );
        }
    }

    #[test]
    fn chunked_bake_matches_density_nodes() {
        let spec = SynthSpec::new(SynthKind::Random, false).with_seed(3);
        let (asset, _) = crate::synth::build_unbaked(&spec).unwrap();
        let cpu = Cpu::new();
        let model = Model::new(&asset, &spec.conventions).unwrap();
        let prepared = cpu.prepare(&model).unwrap();
        let shape = [9, 7, 5];
        let ours = density_values(&cpu, &prepared, &model, shape, None, &mut |_| {}).unwrap();
        let theirs = cpu.density_nodes(&prepared, shape).unwrap();
        for (a, b) in ours.iter().zip(&theirs) {
            assert!(nerf_asset_core::agreement::MLP.holds(*a, *b), "{a} vs {b}");
        }
    }

    #[test]
    fn distance_grid_is_a_tight_lower_bound() {
        for c in [
            Conventions::default(),
            Conventions {
                grid_order: GridOrder::F,
                grid_align: GridAlign::Cell,
                ..Conventions::default()
            },
        ] {
            let spec = SynthSpec::new(SynthKind::Random, false)
                .with_seed(5)
                .with_conventions(c);
            let (asset, _) = crate::synth::synthesize(&Cpu::new(), &spec, &mut |_| {}).unwrap();
            let model = Model::new(&asset, &c).unwrap();
            let dens = NodeLattice::new(&model, asset.density.shape);
            let dist = NodeLattice::new(&model, asset.distance.shape);
            let q_tau = q_tau(asset.density.max, asset.sigma_threshold);
            let occupied: Vec<Vec3> = (0..dens.len())
                .filter(|&i| asset.density.data[i] as u32 >= q_tau)
                .map(|i| dens.position(i))
                .collect();
            assert!(!occupied.is_empty());
            let h = dens.cell_diagonal();
            let dmax = asset.distance.max;
            let mut positive = 0;
            for idx in 0..dist.len() {
                let p = dist.position(idx);
                let e = occupied
                    .iter()
                    .map(|o| (*o - p).length())
                    .fold(f32::INFINITY, f32::min);
                let q = asset.distance.data[idx] as f32 / 255.0;
                let decoded = dmax * q * q;
                assert!(
                    decoded <= e + 1e-5,
                    "{c:?} node {idx}: {decoded} > true {e}"
                );
                // Tight: truncation loses less than one step of sqrt(d / dmax).
                let want = (e - h).max(0.0);
                let q_hi = (q + 1.0 / 255.0).min(1.0);
                assert!(
                    want <= dmax * q_hi * q_hi + 1e-4,
                    "{c:?} node {idx}: {decoded} vs {want}"
                );
                positive += (decoded > 0.0) as usize;
            }
            assert!(positive > 0);
        }
    }

    #[test]
    fn empty_assets_bake_to_the_special_cases() {
        let g = quantize_density(&[-1.0, -2.0, 0.0]).unwrap();
        assert_eq!((g.max, g.data), (1.0, vec![0, 0, 0]));
        let g = quantize_density(&[1.0, 2.0, 0.5, -3.0]).unwrap();
        assert_eq!((g.max, g.data), (2.0, vec![127, 255, 63, 0]));
        assert!(quantize_density(&[f32::NAN]).is_err());
        // Nothing occupied: distance_max 0, all zero.
        let (asset, model) = sphere(Conventions::default());
        let mut empty = asset.density.clone();
        empty.data.iter_mut().for_each(|q| *q = 0);
        let d = distance_grid(&model, &empty, asset.sigma_threshold, [4, 4, 4]);
        assert_eq!(d.max, 0.0);
        assert!(d.data.iter().all(|&q| q == 0));
    }

    #[test]
    fn shapes_are_overridable_and_bad_ones_rejected() {
        let spec = SynthSpec::new(SynthKind::Random, false);
        let (asset, _) = crate::synth::build_unbaked(&spec).unwrap();
        let cpu = Cpu::new();
        let mut calls = 0;
        let opts = BakeOptions {
            density_shape: Some([10, 11, 12]),
            distance_shape: Some([3, 4, 5]),
            cancel: None,
        };
        let (out, report) =
            bake(&cpu, &asset, &spec.conventions, &opts, &mut |_| calls += 1).unwrap();
        assert_eq!(out.density.shape, [10, 11, 12]);
        assert_eq!(out.density.data.len(), 1320);
        assert_eq!(out.distance.shape, [3, 4, 5]);
        assert_eq!(report.density_shape, [10, 11, 12]);
        assert!(calls >= 3);
        assert_eq!(out.hash_grid, asset.hash_grid);
        assert_eq!(out.spatial_mlp, asset.spatial_mlp);
        assert_eq!(out.optional, asset.optional);
        let bad = BakeOptions {
            density_shape: Some([0, 4, 4]),
            distance_shape: None,
            cancel: None,
        };
        assert!(bake(&cpu, &asset, &spec.conventions, &bad, &mut |_| {}).is_err());
        let stop = CancelToken::new();
        stop.cancel();
        let stopped = BakeOptions {
            cancel: Some(stop),
            ..opts
        };
        assert!(matches!(
            bake(&cpu, &asset, &spec.conventions, &stopped, &mut |_| {}),
            Err(ToolsError::Backend(
                nerf_asset_core::BackendError::Cancelled
            ))
        ));
        assert!(bake(&cpu, &asset, &spec.conventions, &bad, &mut |_| {}).is_err());
    }
}
