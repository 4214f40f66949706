//! The harness fails when it should (issue 16 item 8): deliberately wrong backends, each the
//! CPU backend with one stage skewed just beyond its SEMANTICS.md section 14 tolerance, a
//! wrong hash prime or a swapped convention, must fail both the differential suite and the
//! `compare` tool. Both sides run on the CPU, so this needs no GPU and always runs.

use glam::{UVec3, Vec3};
use nerf_asset_core::{
    reference, Backend, BackendError, Camera, Control, Conventions, GridOrder, Image, Model,
    RenderOptions, Warp,
};
use nerf_asset_cpu::{Cpu, CpuModel};
use nerf_asset_tests::assets::{self, Spec};
use nerf_asset_tests::compare::{DEPTH_TOL_DIAGONAL, ENCODE_TOL, MLP_TOL, PIXEL_MEAN};
use nerf_asset_tools::compare::{compare_asset, CompareOptions};

use crate::differential::{
    distance_tol, render_agrees, sphere_asset, stages_agree, RenderCase, MIN_CONTENT,
};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Skew {
    /// Hash indices (and the encoding read through them) with the y prime off by 2.
    HashPrime,
    /// One value of the stage moved 1.5 x its tolerance.
    Encode,
    Spatial,
    View,
    Distance,
    DensityNodes,
    /// The first point's occupancy flipped.
    Occupancy,
    /// The model prepared under the other grid order / warp than asked.
    SwappedGridOrder,
    SwappedWarp,
    /// Every colour channel 1.5 x the mean tolerance off (each pixel still within 2/255).
    RenderColour,
    /// Every depth 1.5 x the depth tolerance off.
    RenderDepth,
    /// March steps 0.1% + 2 above the reference's (the bound is 0.1%, at least 1).
    RenderStats,
}

const ALL: [Skew; 12] = [
    Skew::HashPrime,
    Skew::Encode,
    Skew::Spatial,
    Skew::View,
    Skew::Distance,
    Skew::DensityNodes,
    Skew::Occupancy,
    Skew::SwappedGridOrder,
    Skew::SwappedWarp,
    Skew::RenderColour,
    Skew::RenderDepth,
    Skew::RenderStats,
];

struct Skewed(Cpu, Skew);

/// Moves `v[0]` by 1.5 x `abs + rel |v[0]|`.
fn nudge(v: &mut [f32], (abs, rel): (f32, f32)) {
    if let Some(x) = v.first_mut() {
        *x += 1.5 * (abs + rel * x.abs());
    }
}

/// Table indices like `reference::vertex_index` with a wrong y prime on hashed levels.
fn wrong_hash(m: &Model, p: Vec3, level: usize) -> [u32; 8] {
    let c = &m.conventions;
    let res = m.res[level];
    let t = m.table_size as u32;
    let u = reference::warp(c.warp, p, m.warp_bound, m.bbox_min, m.bbox_max);
    let (base, _) = reference::level_coords(c.grid_mode, u, res);
    std::array::from_fn(|b| {
        let v: UVec3 = reference::corner_vertex(base, b);
        if reference::level_is_dense(c.grid_mode, res, t) {
            reference::vertex_index(c.grid_mode, v, res, t)
        } else {
            let pr = reference::HASH_PRIMES;
            let h = v.x.wrapping_mul(pr[0])
                ^ v.y.wrapping_mul(pr[1].wrapping_add(2))
                ^ v.z.wrapping_mul(pr[2]);
            h % t
        }
    })
}

impl Backend for Skewed {
    type Model = CpuModel;
    fn name(&self) -> String {
        format!("cpu skewed: {:?}", self.1)
    }
    fn prepare(&self, m: &Model) -> Result<CpuModel, BackendError> {
        let mut m = m.clone();
        match self.1 {
            Skew::SwappedGridOrder => {
                m.conventions.grid_order = match m.conventions.grid_order {
                    GridOrder::C => GridOrder::F,
                    GridOrder::F => GridOrder::C,
                }
            }
            Skew::SwappedWarp => {
                m.conventions.warp = match m.conventions.warp {
                    Warp::Bound => Warp::Bbox,
                    Warp::Bbox => Warp::Bound,
                }
            }
            _ => {}
        }
        self.0.prepare(&m)
    }
    fn render_controlled(
        &self,
        m: &CpuModel,
        c: &Camera,
        o: &RenderOptions,
        control: &Control,
    ) -> Result<Image, BackendError> {
        let mut i = self.0.render_controlled(m, c, o, control)?;
        match self.1 {
            Skew::RenderColour => {
                for (k, v) in i.rgba.iter_mut().enumerate() {
                    if k % 4 != 3 {
                        *v += 1.5 * PIXEL_MEAN as f32 * 4.0 / 3.0;
                    }
                }
            }
            Skew::RenderDepth => {
                let diag = (m.core().bbox_max - m.core().bbox_min).length();
                if let Some(d) = &mut i.depth {
                    d.iter_mut()
                        .for_each(|v| *v += 1.5 * DEPTH_TOL_DIAGONAL * diag);
                }
            }
            Skew::RenderStats => i.stats.steps += i.stats.steps / 1000 + 2,
            _ => {}
        }
        Ok(i)
    }
    fn hash_indices(
        &self,
        m: &CpuModel,
        p: &[Vec3],
        l: usize,
    ) -> Result<Vec<[u32; 8]>, BackendError> {
        if self.1 == Skew::HashPrime {
            return Ok(p.iter().map(|&x| wrong_hash(m.core(), x, l)).collect());
        }
        self.0.hash_indices(m, p, l)
    }
    fn encode(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let mut v = self.0.encode(m, p)?;
        match self.1 {
            Skew::Encode => nudge(&mut v, ENCODE_TOL),
            // A wrong prime reads other table entries: the encoding moves by far more.
            Skew::HashPrime => nudge(&mut v, (0.1, 0.0)),
            _ => {}
        }
        Ok(v)
    }
    fn spatial(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let mut v = self.0.spatial(m, p)?;
        if self.1 == Skew::Spatial {
            nudge(&mut v, MLP_TOL);
        }
        Ok(v)
    }
    fn view(&self, m: &CpuModel, f: &[f32], d: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let mut v = self.0.view(m, f, d)?;
        if self.1 == Skew::View {
            nudge(&mut v, MLP_TOL);
        }
        Ok(v)
    }
    fn density_nodes(&self, m: &CpuModel, s: [usize; 3]) -> Result<Vec<f32>, BackendError> {
        let mut v = self.0.density_nodes(m, s)?;
        if self.1 == Skew::DensityNodes {
            nudge(&mut v, MLP_TOL);
        }
        Ok(v)
    }
    fn occupancy(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<bool>, BackendError> {
        let mut v = self.0.occupancy(m, p)?;
        if self.1 == Skew::Occupancy {
            if let Some(x) = v.first_mut() {
                *x = !*x;
            }
        }
        Ok(v)
    }
    fn distance(&self, m: &CpuModel, p: &[Vec3]) -> Result<Vec<f32>, BackendError> {
        let mut v = self.0.distance(m, p)?;
        if self.1 == Skew::Distance {
            nudge(&mut v, distance_tol(m.core()));
        }
        Ok(v)
    }
}

/// An asset where every skew shows: hashed levels (small table, fine levels), an
/// asymmetric box and warp bound (the warps differ), non-cubic grids (the orders differ).
fn spec() -> Spec {
    Spec {
        seed: 3,
        levels: 4,
        table_size: 257,
        base_res: 9,
        density_shape: [9, 6, 5],
        distance_shape: [5, 4, 6],
        bbox_min: [-1.2, -0.8, -1.0],
        bbox_max: [0.9, 1.1, 1.3],
        warp_bound: 1.5,
        ..Spec::default()
    }
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or("")
}

#[test]
fn every_skewed_backend_fails_the_differential_suite_and_compare() {
    let cpu = Cpu::new();
    let spec = spec();
    let asset = assets::build(&spec);
    let sphere = sphere_asset(&cpu);
    let conv = Conventions::default();
    let cam = Camera::look_at(Vec3::new(1.8, -1.2, 0.9), Vec3::ZERO, 45.0, 24, 18);
    let mut o = RenderOptions::from_asset(&sphere);
    o.depth = true;
    let case = RenderCase {
        asset: &sphere,
        conv: &conv,
        cam: &cam,
        o: &o,
        name: "skew-sphere",
        min_content: MIN_CONTENT,
        reject_empty: false,
    };
    let copts = CompareOptions {
        points: 300,
        width: 24,
        height: 18,
        ..Default::default()
    };

    // The honest CPU passes both (so the failures below are the skews').
    stages_agree(&cpu, &Cpu::new(), &spec, &conv, 9, 300, |_| {}).unwrap();
    render_agrees(&cpu, &Cpu::new(), &case).unwrap();
    for a in [&asset, &sphere] {
        let (rows, _) = compare_asset(&cpu, &Cpu::new(), "honest", a, &conv, &copts).unwrap();
        assert!(rows.iter().all(|r| r.pass), "{rows:?}");
    }

    let mut caught = Vec::new();
    for skew in ALL {
        let b = Skewed(Cpu::new(), skew);
        let render_skew = matches!(
            skew,
            Skew::RenderColour | Skew::RenderDepth | Skew::RenderStats
        );
        let diff = if render_skew {
            render_agrees(&cpu, &b, &case)
        } else {
            stages_agree(&cpu, &b, &spec, &conv, 9, 300, |_| {})
        };
        let diff = diff.expect_err(&format!("{skew:?} passed the differential suite"));
        let on = if render_skew { &sphere } else { &asset };
        let (rows, _) = compare_asset(&cpu, &b, "skew", on, &conv, &copts).unwrap();
        let failed: Vec<&str> = rows
            .iter()
            .filter(|r| !r.pass)
            .map(|r| r.stage.as_str())
            .collect();
        assert!(!failed.is_empty(), "{skew:?} passed compare: {rows:?}");
        caught.push(format!(
            "{skew:?}: differential: {} | compare: {}",
            first_line(&diff.to_string()),
            failed.join(", ")
        ));
    }
    // The note of issue 16: what each skew was caught by (`--nocapture` shows it).
    println!("{}", caught.join("\n"));
}
