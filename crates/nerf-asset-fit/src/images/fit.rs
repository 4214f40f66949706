//! Training on posed images by volume rendering, then export.
//!
//! A step draws random pixels of random training frames (rays through pixel centres, lens
//! distortion undone by [`crate::PoseFrame::ray`]), marches each on SEMANTICS.md section 9's
//! lattice (the asset's dt, the engine's slab and midpoints) through the cells the
//! [`Occupancy`] grid holds occupied, runs the network on every sample ([`predict`]),
//! composites with the 1/255 early stop over the ray's background, takes the squared error
//! against the ground truth composited over the same background, and back-propagates through
//! the compositing ([`super::march`]) and the network ([`TrainKernels::backward_samples`]).
//! The ray count adapts so that a step marches about `samples_per_step` samples. The
//! occupancy grid is updated every 16 steps. Adam and the schedule are the mesh fit's.

use std::time::Instant;

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use nerf_asset_core::CancelToken;
use nerf_asset_format::Asset;
use nerf_asset_tools::bake::BakeProgress;

use crate::distill::{learning_rate, Budget};
use crate::error::FitError;
use crate::export::{self, march_step, ExportOptions};
use crate::kernels::{predict, AdamConfig, CpuKernels, SampleGrad, TrainKernels};
use crate::net::{NetShape, Network, Preset};

use super::data::{training_box, Background, BoxSource, FrameImage, ImageSet};
use super::march::{composite, composite_backward, lattice};
use super::occupancy::Occupancy;

/// Steps between occupancy updates.
pub const OCCUPANCY_EVERY: u64 = 16;

/// Options of an image fit.
#[derive(Debug, Clone)]
pub struct ImagesOptions {
    pub shape: NetShape,
    pub budget: Budget,
    pub seed: u64,
    /// Worker threads (0: rayon's default pool).
    pub threads: usize,
    /// Samples marched per step (the ray count adapts to it).
    pub samples_per_step: usize,
    pub learning_rate: f32,
    pub background: Background,
    pub occupancy_res: u32,
    pub density_shape: [usize; 3],
    pub distance_shape: [usize; 3],
    /// Held-out pixels scored for the progress's test PSNR (when test views are given).
    pub test_pixels: usize,
}

impl ImagesOptions {
    pub fn preset(preset: Preset) -> ImagesOptions {
        let (samples, occ, density, distance) = match preset {
            Preset::Small => (1 << 16, 64, [128; 3], [64; 3]),
            Preset::Default => (1 << 18, 128, [256; 3], [128; 3]),
        };
        ImagesOptions {
            shape: preset.shape(),
            budget: Budget::Steps(1000),
            seed: 0,
            threads: 0,
            samples_per_step: samples,
            learning_rate: 1e-2,
            background: Background::White,
            occupancy_res: occ,
            density_shape: density,
            distance_shape: distance,
            test_pixels: 4096,
        }
    }
}

/// One progress report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImagesProgress {
    Step {
        step: u64,
        total_steps: Option<u64>,
        fraction: f64,
        /// The batch's mean squared pixel error.
        loss: f64,
        /// PSNR of the latest score on held-out test pixels (NaN before the first, or
        /// without test views).
        test_psnr: f64,
        samples_per_second: f64,
    },
    Bake(BakeProgress),
}

/// Cancellation and progress of [`fit_images`].
#[derive(Default, Clone, Copy)]
pub struct ImagesControl<'a> {
    pub cancel: Option<&'a CancelToken>,
    pub progress: Option<&'a (dyn Fn(&ImagesProgress) + Sync)>,
}

impl std::fmt::Debug for ImagesControl<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ImagesControl")
            .field("cancel", &self.cancel)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

/// What an image fit did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImagesReport {
    pub steps: u64,
    pub rays: u64,
    /// Samples marched and run through the network.
    pub samples: u64,
    /// Samples before each ray's early stop (run backward).
    pub backward_samples: u64,
    /// Seconds spent training: the `--seconds` budget, without the held-out scoring.
    pub train_seconds: f64,
    /// Seconds spent scoring the held-out pixels for the progress (outside the budget).
    pub test_scoring_seconds: f64,
    pub samples_per_second: f64,
    pub final_loss: f64,
    pub final_train_psnr: f64,
    /// Last held-out pixel PSNR during training (NaN without test views).
    pub test_pixel_psnr: f64,
    pub occupied_fraction: f64,
    pub bake_seconds: f64,
    pub bbox_min: [f32; 3],
    pub bbox_max: [f32; 3],
    pub bbox_source: BoxSource,
    pub threads: usize,
}

/// The frame of an image fit: the dataset's world frame and its box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagesFrame {
    pub bbox: (Vec3, Vec3),
    pub source: BoxSource,
    pub dt: f32,
    pub warp_bound: f32,
}

impl ImagesFrame {
    pub fn of(set: &ImageSet) -> Result<ImagesFrame, FitError> {
        let (bbox, source) = training_box(&set.dataset).ok_or_else(|| {
            FitError::Source(format!(
                "{}: no aabb_scale, and no point is seen by every camera to bound the scene",
                set.dataset.path.display()
            ))
        })?;
        let warp_bound = bbox.0.abs().max(bbox.1.abs()).max_element();
        Ok(ImagesFrame {
            bbox,
            source,
            dt: march_step(bbox.0, bbox.1),
            warp_bound,
        })
    }
}

/// A ray with its ground truth and background.
#[derive(Debug, Clone, Copy)]
struct Ray {
    o: Vec3,
    d: Vec3,
    bg: [f32; 3],
    gt: [f32; 3],
}

fn draw_rays(images: &[FrameImage], bg: Background, n: usize, rng: &mut ChaCha8Rng) -> Vec<Ray> {
    (0..n)
        .map(|_| {
            let im = &images[rng.gen_range(0..images.len())];
            let k = &im.frame.intrinsics;
            let (x, y) = (rng.gen_range(0..k.width), rng.gen_range(0..k.height));
            let bg = match bg {
                Background::Random => [rng.gen(), rng.gen(), rng.gen()],
                b => b.fixed(),
            };
            let (o, d) = im.frame.ray(x as f64 + 0.5, y as f64 + 0.5);
            Ray {
                o,
                d,
                bg,
                gt: im.over(x, y, bg),
            }
        })
        .collect()
}

/// The samples of every ray (flattened) and each ray's range.
struct Marched {
    points: Vec<Vec3>,
    dirs: Vec<Vec3>,
    ranges: Vec<std::ops::Range<usize>>,
}

fn march_rays(rays: &[Ray], frame: &ImagesFrame, occ: &Occupancy) -> Marched {
    let per: Vec<Vec<Vec3>> = rays
        .par_iter()
        .map(|r| {
            let mut v = Vec::new();
            lattice(r.o, r.d, frame.bbox, frame.dt, |p| occ.occupied(p), &mut v);
            v
        })
        .collect();
    let mut m = Marched {
        points: Vec::with_capacity(per.iter().map(Vec::len).sum()),
        dirs: Vec::new(),
        ranges: Vec::with_capacity(rays.len()),
    };
    for (r, v) in rays.iter().zip(per) {
        let a = m.points.len();
        m.points.extend(&v);
        m.dirs.extend(std::iter::repeat_n(r.d, v.len()));
        m.ranges.push(a..m.points.len());
    }
    m
}

/// Renders rays with the network as the asset will render (the training occupancy in place
/// of the baked grids); returns the pixels.
fn render_rays(net: &Network, frame: &ImagesFrame, occ: &Occupancy, rays: &[Ray]) -> Vec<[f32; 3]> {
    let m = march_rays(rays, frame, occ);
    let (s, c) = predict(net, &m.points, &m.dirs);
    let so = net.shape.spatial_out();
    let s0: Vec<f32> = (0..m.points.len()).map(|i| s[i * so]).collect();
    rays.iter()
        .zip(&m.ranges)
        .map(|(r, rg)| composite(&s0[rg.clone()], &c[rg.clone()], frame.dt, r.bg).pixel())
        .collect()
}

fn mse_psnr(mse: f64) -> f64 {
    -10.0 * mse.max(1e-12).log10()
}

/// Trains a network on `set` (no export); `test` gives held-out views for the progress.
pub fn train_images(
    set: &ImageSet,
    test: Option<&ImageSet>,
    opt: &ImagesOptions,
    control: &ImagesControl,
) -> Result<(Network, ImagesFrame, Occupancy, ImagesReport), FitError> {
    if opt.threads > 0 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opt.threads)
            .build()
            .map_err(|e| FitError::Options(format!("cannot start {} threads: {e}", opt.threads)))?;
        return pool.install(|| train_here(set, test, opt, control));
    }
    train_here(set, test, opt, control)
}

fn train_here(
    set: &ImageSet,
    test: Option<&ImageSet>,
    opt: &ImagesOptions,
    control: &ImagesControl,
) -> Result<(Network, ImagesFrame, Occupancy, ImagesReport), FitError> {
    if opt.samples_per_step == 0 || opt.occupancy_res == 0 {
        return Err(FitError::Options(
            "0 samples per step or occupancy cells".into(),
        ));
    }
    match opt.budget {
        Budget::Steps(0) => return Err(FitError::Options("0 steps".into())),
        Budget::Seconds(s) if !(s > 0.0 && s.is_finite()) => {
            return Err(FitError::Options(format!("{s} seconds is not a budget")))
        }
        _ => {}
    }
    let frame = ImagesFrame::of(set)?;
    let mut net = Network::new(opt.shape.clone(), frame.warp_bound, false, opt.seed)?;
    let mut kernels = CpuKernels::new(&net);
    let adam = AdamConfig::default();
    let mut occ = Occupancy::new(frame.bbox, opt.occupancy_res, frame.dt);
    let mut rng = ChaCha8Rng::seed_from_u64(opt.seed ^ 0x1a6e_5e75);
    let mut occ_rng = ChaCha8Rng::seed_from_u64(opt.seed ^ 0x0cc0_0cc0);
    // Fixed held-out pixels, over the asset's background.
    let test_rays = test
        .map(|t| {
            let mut r = ChaCha8Rng::seed_from_u64(opt.seed ^ 0x7e57);
            draw_rays(
                &t.images,
                Background::from_fixed(opt.background),
                opt.test_pixels,
                &mut r,
            )
        })
        .unwrap_or_default();
    let start = Instant::now();
    let mut rays_per_step = (opt.samples_per_step / 256).max(64);
    let (mut step, mut n_rays, mut n_samples, mut n_bwd) = (0u64, 0u64, 0u64, 0u64);
    let mut last_loss = f64::NAN;
    let mut test_psnr = f64::NAN;
    let mut next_test = 0.0f64;
    // Scoring the held-out pixels is progress, not training: its time is kept off the budget
    // (early on, with the occupancy grid still full, it cost more than a 15 s budget).
    let mut scoring_seconds = 0.0f64;
    let training_seconds = |scoring: f64| start.elapsed().as_secs_f64() - scoring;
    let mut grads: Vec<SampleGrad> = Vec::new();
    loop {
        let fraction = match opt.budget {
            Budget::Steps(n) => step as f64 / n as f64,
            Budget::Seconds(s) => training_seconds(scoring_seconds) / s,
        };
        if !test_rays.is_empty() && (fraction >= next_test || fraction >= 1.0) {
            let scoring_start = Instant::now();
            let px = render_rays(&net, &frame, &occ, &test_rays);
            let se: f64 = px
                .iter()
                .zip(&test_rays)
                .map(|(p, r)| {
                    (0..3)
                        .map(|k| ((p[k] - r.gt[k]) as f64).powi(2))
                        .sum::<f64>()
                })
                .sum();
            test_psnr = mse_psnr(se / (3 * test_rays.len()) as f64);
            next_test += 0.1;
            scoring_seconds += scoring_start.elapsed().as_secs_f64();
        }
        if fraction >= 1.0 {
            break;
        }
        if control.cancel.is_some_and(CancelToken::is_cancelled) {
            return Err(FitError::Cancelled);
        }
        if step % OCCUPANCY_EVERY == 0 && step > 0 {
            occ.update(&net, &mut occ_rng);
        }
        step += 1;
        let rays = draw_rays(&set.images, opt.background, rays_per_step, &mut rng);
        let m = march_rays(&rays, &frame, &occ);
        let (s, c) = predict(&net, &m.points, &m.dirs);
        let so = net.shape.spatial_out();
        let s0: Vec<f32> = (0..m.points.len()).map(|i| s[i * so]).collect();
        grads.clear();
        grads.resize(m.points.len(), SampleGrad::default());
        let inv = 1.0 / (3 * rays.len()) as f32;
        // Per ray: forward, loss, backward (parallel over rays, results in ray order).
        let per: Vec<(f64, usize)> = {
            let mut slices: Vec<&mut [SampleGrad]> = Vec::with_capacity(rays.len());
            let mut rest = grads.as_mut_slice();
            for rg in &m.ranges {
                let (a, b) = rest.split_at_mut(rg.len());
                slices.push(a);
                rest = b;
            }
            slices
                .into_par_iter()
                .zip(rays.par_iter().zip(m.ranges.par_iter()))
                .map(|(g, (r, rg))| {
                    let (ss, cc) = (&s0[rg.clone()], &c[rg.clone()]);
                    let f = composite(ss, cc, frame.dt, r.bg);
                    let px = f.pixel();
                    let e = [0, 1, 2].map(|k| px[k] - r.gt[k]);
                    let d = e.map(|x| 2.0 * x * inv);
                    composite_backward(ss, cc, frame.dt, &f, d, g);
                    (e.iter().map(|&x| (x * x) as f64).sum::<f64>(), f.used)
                })
                .collect()
        };
        let se: f64 = per.iter().map(|p| p.0).sum();
        last_loss = se / (3 * rays.len()) as f64;
        if !last_loss.is_finite() {
            return Err(FitError::Diverged {
                step,
                loss: last_loss as f32,
            });
        }
        // Only the samples before each ray's early stop carry gradient.
        let (mut bp, mut bd, mut bg) = (Vec::new(), Vec::new(), Vec::new());
        for (rg, &(_, used)) in m.ranges.iter().zip(&per) {
            let r = rg.start..rg.start + used;
            bp.extend_from_slice(&m.points[r.clone()]);
            bd.extend_from_slice(&m.dirs[r.clone()]);
            bg.extend_from_slice(&grads[r]);
        }
        kernels.backward_samples(&net, &bp, &bd, &bg);
        kernels.adam_step(&mut net, &adam, learning_rate(opt.learning_rate, fraction));
        n_rays += rays.len() as u64;
        n_samples += m.points.len() as u64;
        n_bwd += bp.len() as u64;
        // Aim the next step at the sample budget (halving or doubling at most).
        let per_ray = (m.points.len() as f64 / rays.len() as f64).max(1.0);
        let want = (opt.samples_per_step as f64 / per_ray) as usize;
        rays_per_step = want
            .clamp(rays_per_step / 2, rays_per_step * 2)
            .clamp(64, 1 << 18);
        if let Some(p) = control.progress {
            let elapsed = training_seconds(scoring_seconds);
            p(&ImagesProgress::Step {
                step,
                total_steps: match opt.budget {
                    Budget::Steps(n) => Some(n),
                    Budget::Seconds(_) => None,
                },
                fraction: match opt.budget {
                    Budget::Steps(n) => step as f64 / n as f64,
                    Budget::Seconds(s) => (elapsed / s).min(1.0),
                },
                loss: last_loss,
                test_psnr,
                samples_per_second: n_samples as f64 / elapsed.max(1e-9),
            });
        }
    }
    let train_seconds = training_seconds(scoring_seconds);
    let report = ImagesReport {
        steps: step,
        rays: n_rays,
        samples: n_samples,
        backward_samples: n_bwd,
        train_seconds,
        test_scoring_seconds: scoring_seconds,
        samples_per_second: n_samples as f64 / train_seconds.max(1e-9),
        final_loss: last_loss,
        final_train_psnr: mse_psnr(last_loss),
        test_pixel_psnr: test_psnr,
        occupied_fraction: occ.occupied_fraction(),
        bake_seconds: 0.0,
        bbox_min: frame.bbox.0.to_array(),
        bbox_max: frame.bbox.1.to_array(),
        bbox_source: frame.source,
        threads: rayon::current_num_threads(),
    };
    Ok((net, frame, occ, report))
}

impl Background {
    fn from_fixed(b: Background) -> Background {
        match b {
            Background::Black => Background::Black,
            _ => Background::White,
        }
    }
}

/// Camera defaults from the poses: look at the box's centre from the median camera
/// distance, at the first frame's elevation and azimuth; the distance range spans the
/// cameras' (with margin), elevations and azimuths their full ranges.
fn camera_from_poses(asset: &mut Asset, set: &ImageSet, frame: &ImagesFrame) {
    let centre = (frame.bbox.0 + frame.bbox.1) / 2.0;
    let mut dists: Vec<f32> = set
        .images
        .iter()
        .map(|i| (i.frame.eye() - centre).length())
        .collect();
    dists.sort_by(f32::total_cmp);
    let Some(&median) = dists.get(dists.len() / 2) else {
        return;
    };
    if !(median.is_finite() && median > 0.0) {
        return;
    }
    let v = set.images[0].frame.eye() - centre;
    let elev = (v.z / v.length()).clamp(-1.0, 1.0).asin().to_degrees();
    let azim = v.y.atan2(v.x).to_degrees().rem_euclid(360.0);
    let o = &mut asset.optional;
    o.camera_lookat_xyz = Some(centre.to_array());
    o.camera_dist = Some(median);
    o.camera_dist_minmax = Some([dists[0] * 0.5, dists[dists.len() - 1] * 2.0]);
    o.camera_elev = Some(elev.clamp(-89.0, 89.0));
    o.camera_elev_minmax = Some([-89.0, 89.0]);
    o.camera_azim = Some(azim);
    o.camera_azim_minmax = Some([0.0, 360.0]);
}

/// Trains on `set` and exports the complete asset (grids baked from the network, camera
/// defaults from the poses, the background).
pub fn fit_images(
    set: &ImageSet,
    test: Option<&ImageSet>,
    opt: &ImagesOptions,
    control: &ImagesControl,
) -> Result<(Asset, ImagesReport), FitError> {
    let (net, frame, _, mut report) = train_images(set, test, opt, control)?;
    let t = Instant::now();
    let export_opt = ExportOptions {
        bbox_min: frame.bbox.0,
        bbox_max: frame.bbox.1,
        content_min: frame.bbox.0,
        content_max: frame.bbox.1,
        background: opt.background.fixed(),
        density_shape: opt.density_shape,
        distance_shape: opt.distance_shape,
        cancel: control.cancel.cloned(),
    };
    let mut on_bake = |b: BakeProgress| {
        if let Some(p) = control.progress {
            p(&ImagesProgress::Bake(b));
        }
    };
    let mut asset = export::export(&net, &export_opt, &mut on_bake).map_err(|e| match e {
        FitError::Tools(nerf_asset_tools::error::ToolsError::Backend(
            nerf_asset_core::BackendError::Cancelled,
        )) => FitError::Cancelled,
        e => e,
    })?;
    camera_from_poses(&mut asset, set, &frame);
    report.bake_seconds = t.elapsed().as_secs_f64();
    Ok((asset, report))
}
