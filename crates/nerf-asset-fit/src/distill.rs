//! Distillation of a [`SurfaceOracle`] (a textured mesh, an analytic shape) into a network,
//! then into a complete asset.
//!
//! Each step draws a batch from a pool of supervised samples: three quarters near the surface
//! (an area-weighted surface point plus Gaussian noise of two shell widths per axis), one
//! quarter uniform in the bbox; a quarter of the batch size of the pool is renewed every step,
//! so the oracle (a BVH query per sample) is not the bottleneck.
//!
//! Density profile (what `s[0]`, the raw density, is trained towards), with `sd` the signed
//! distance, `dt` the march step of SEMANTICS.md section 9 and `h` the shell half-width
//! (1.5 x the larger of `dt` and the finest grid cell):
//! `s0(sd) = ln(1 / dt) - ln(20) * sd / h`, i.e. optical depth 1 per march step at the
//! surface, 20 one shell width inside (opaque: transmittance below 1/255 within a step), and
//! falling by a factor 20 per shell width outside. Below -10 (sigma 4.5e-5) any value is
//! right (empty space), above the one-shell-width-inside value any value is right (solid
//! inside). Colour is trained on samples within three shell widths of the surface, towards
//! `colour(p, dir)`: `unlit` freezes the view-dependent MLP at a constant ~0 (sigmoid(-12))
//! so the diffuse colour is the base colour; `lit` trains it to carry what the rig adds.
//!
//! Schedule: Adam at 1e-2 for the first half, then decaying exponentially to 1e-3 at the end
//! (the end measured in steps, or in seconds with `--seconds`).

use std::time::Instant;

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use nerf_asset_core::CancelToken;
use nerf_asset_format::Asset;
use nerf_asset_tools::bake::BakeProgress;

use crate::error::FitError;
use crate::export::{self, march_step, ExportOptions};
use crate::kernels::{AdamConfig, Batch, CpuKernels, DensityTarget, LossWeights, TrainKernels};
use crate::net::{NetShape, Network, Preset};
use crate::oracle::SurfaceOracle;

/// Raw density below which space is empty (sigma = exp(-10) = 4.5e-5).
pub const EMPTY_S0: f32 = -10.0;

/// How colour is distilled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Appearance {
    /// The base colour exactly; the view-dependent part frozen near zero.
    Unlit,
    /// View-dependent colour learnt by the vdep MLP.
    Lit,
}

impl std::str::FromStr for Appearance {
    type Err = FitError;
    fn from_str(s: &str) -> Result<Self, FitError> {
        match s {
            "unlit" => Ok(Appearance::Unlit),
            "lit" => Ok(Appearance::Lit),
            _ => Err(FitError::Options(format!(
                "unknown appearance {s:?} (expected unlit or lit)"
            ))),
        }
    }
}

/// When training stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    Steps(u64),
    Seconds(f64),
}

/// Options of a fit.
#[derive(Debug, Clone)]
pub struct FitOptions {
    pub shape: NetShape,
    pub budget: Budget,
    pub seed: u64,
    pub appearance: Appearance,
    /// Worker threads (0: rayon's default pool).
    pub threads: usize,
    /// Samples per step.
    pub batch: usize,
    pub learning_rate: f32,
    pub loss: LossWeights,
    pub background: [f32; 3],
    pub density_shape: [usize; 3],
    pub distance_shape: [usize; 3],
    /// Bbox margin on every side, as a fraction of the largest extent of the bounds.
    pub margin: f32,
}

impl FitOptions {
    /// The preset's network and batch, 2000 steps, seed 0, unlit, white background.
    pub fn preset(preset: Preset) -> FitOptions {
        let (batch, density, distance) = match preset {
            Preset::Small => (1 << 14, [128; 3], [64; 3]),
            Preset::Default => (1 << 15, [256; 3], [128; 3]),
        };
        FitOptions {
            shape: preset.shape(),
            budget: Budget::Steps(2000),
            seed: 0,
            appearance: Appearance::Unlit,
            threads: 0,
            batch,
            learning_rate: 1e-2,
            loss: LossWeights {
                density: 0.05,
                colour: 1.0,
            },
            background: [1.0, 1.0, 1.0],
            density_shape: density,
            distance_shape: distance,
            margin: 0.05,
        }
    }
}

/// One progress report (sent after every step, and once per bake stage).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FitProgress {
    Step {
        step: u64,
        /// Known with a step budget.
        total_steps: Option<u64>,
        /// Fraction of the budget used, in [0, 1].
        fraction: f64,
        loss: f64,
        /// PSNR of the batch's sample colours against their targets (a training figure).
        sample_psnr: f64,
        samples_per_second: f64,
    },
    Bake(BakeProgress),
}

/// Cancellation and progress for [`fit_surface`].
#[derive(Default, Clone, Copy)]
pub struct FitControl<'a> {
    pub cancel: Option<&'a CancelToken>,
    pub progress: Option<&'a (dyn Fn(&FitProgress) + Sync)>,
}

impl std::fmt::Debug for FitControl<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FitControl")
            .field("cancel", &self.cancel)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

/// What a fit did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FitReport {
    pub steps: u64,
    pub samples: u64,
    pub train_seconds: f64,
    /// Forward + backward + update only (sample generation excluded).
    pub kernel_seconds: f64,
    pub samples_per_second: f64,
    pub kernel_samples_per_second: f64,
    pub final_loss: f64,
    pub final_sample_psnr: f64,
    pub bake_seconds: f64,
    pub bbox_min: [f32; 3],
    pub bbox_max: [f32; 3],
    pub threads: usize,
}

/// The asset frame geometry a fit derives from the oracle's bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub content_min: Vec3,
    pub content_max: Vec3,
    pub bbox_min: Vec3,
    pub bbox_max: Vec3,
    pub warp_bound: f32,
    pub dt: f32,
    /// Shell half-width `h` of the density profile.
    pub shell: f32,
}

impl Frame {
    /// What [`export`](crate::export::export) needs to place a network fitted in this frame
    /// with `opt`'s grids and background.
    pub fn export_options(&self, opt: &FitOptions, cancel: Option<CancelToken>) -> ExportOptions {
        ExportOptions {
            bbox_min: self.bbox_min,
            bbox_max: self.bbox_max,
            content_min: self.content_min,
            content_max: self.content_max,
            background: opt.background,
            density_shape: opt.density_shape,
            distance_shape: opt.distance_shape,
            cancel,
        }
    }

    pub fn new(bounds: (Vec3, Vec3), shape: &NetShape, margin: f32) -> Result<Frame, FitError> {
        let (lo, hi) = bounds;
        if !(lo.is_finite() && hi.is_finite()) || hi.cmplt(lo).any() {
            return Err(FitError::Source(format!(
                "the surface bounds {lo} .. {hi} are empty or not finite"
            )));
        }
        let extent = (hi - lo).max_element();
        if extent <= 0.0 {
            return Err(FitError::Source("the surface has zero extent".into()));
        }
        let m = Vec3::splat(extent * margin.max(0.0) + extent * 1e-3);
        let (bmin, bmax) = (lo - m, hi + m);
        let warp_bound = bmin.abs().max(bmax.abs()).max_element();
        let dt = march_step(bmin, bmax);
        let finest = 2.0 * warp_bound / *shape.res.iter().max().unwrap_or(&1) as f32;
        Ok(Frame {
            content_min: lo,
            content_max: hi,
            bbox_min: bmin,
            bbox_max: bmax,
            warp_bound,
            dt,
            shell: 1.5 * dt.max(finest),
        })
    }

    /// The density target of a sample at signed distance `sd` (see the module doc).
    pub fn density_target(&self, sd: f32) -> DensityTarget {
        let k = 20f32.ln();
        let surf = (1.0 / self.dt).ln();
        let inside = (surf + k).min(14.0);
        let t = surf - k * sd / self.shell;
        if t >= inside {
            DensityTarget::AtLeast(inside)
        } else if t <= EMPTY_S0 {
            DensityTarget::AtMost(EMPTY_S0)
        } else {
            DensityTarget::Exact(t)
        }
    }
}

/// A pool of supervised samples, renewed in slices.
struct Pool {
    data: Batch,
    cursor: usize,
}

const GEN_CHUNK: usize = 1024;

fn unit_dir(rng: &mut ChaCha8Rng) -> Vec3 {
    let z: f32 = rng.gen_range(-1.0..1.0);
    let a: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(r * a.cos(), r * a.sin(), z)
}

/// `n` fresh samples, generated in fixed chunks with one RNG stream each (deterministic for
/// `seed` and `round`).
pub fn generate_batch<O: SurfaceOracle + ?Sized>(
    oracle: &O,
    frame: &Frame,
    n: usize,
    seed: u64,
    round: u64,
) -> Batch {
    let chunks: Vec<Batch> = (0..n.div_ceil(GEN_CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(round * 1_000_003 + c as u64 + 1);
            let m = GEN_CHUNK.min(n - c * GEN_CHUNK);
            let mut b = Batch::default();
            let ext = frame.bbox_max - frame.bbox_min;
            for i in 0..m {
                let p = if i % 4 != 3 {
                    let s = oracle.sample_surface(&mut rng);
                    let g = Vec3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng));
                    (s + 2.0 * frame.shell * g).clamp(frame.bbox_min, frame.bbox_max)
                } else {
                    frame.bbox_min + ext * Vec3::new(rng.gen(), rng.gen(), rng.gen())
                };
                let d = unit_dir(&mut rng);
                let (sd, colour) = oracle.distance_and_colour(p, d, 3.0 * frame.shell);
                b.points.push(p);
                b.dirs.push(d);
                b.density.push(frame.density_target(sd));
                b.colour
                    .push(colour.map_or([0.0; 3], |c| c.clamp(Vec3::ZERO, Vec3::ONE).to_array()));
                b.colour_weight
                    .push(if colour.is_some() { 1.0 } else { 0.0 });
            }
            b
        })
        .collect();
    let mut out = Batch::default();
    for c in chunks {
        out.points.extend(c.points);
        out.dirs.extend(c.dirs);
        out.density.extend(c.density);
        out.colour.extend(c.colour);
        out.colour_weight.extend(c.colour_weight);
    }
    out
}

/// A standard normal deviate (Box-Muller).
fn gauss(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f32 = rng.gen_range(f32::MIN_POSITIVE..1.0);
    let u2: f32 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

impl Pool {
    fn renew<O: SurfaceOracle + ?Sized>(
        &mut self,
        oracle: &O,
        frame: &Frame,
        n: usize,
        seed: u64,
        round: u64,
    ) {
        let fresh = generate_batch(oracle, frame, n, seed, round);
        let len = self.data.len();
        for i in 0..n {
            let j = (self.cursor + i) % len;
            self.data.points[j] = fresh.points[i];
            self.data.dirs[j] = fresh.dirs[i];
            self.data.density[j] = fresh.density[i];
            self.data.colour[j] = fresh.colour[i];
            self.data.colour_weight[j] = fresh.colour_weight[i];
        }
        self.cursor = (self.cursor + n) % len;
    }

    fn draw(&self, rng: &mut ChaCha8Rng, n: usize, frame: &Frame, out: &mut Batch) {
        out.clear();
        let len = self.data.len();
        for _ in 0..n {
            let j = rng.gen_range(0..len);
            out.points.push(self.data.points[j]);
            out.dirs.push(self.data.dirs[j]);
            out.density.push(self.data.density[j]);
            out.colour.push(self.data.colour[j]);
            out.colour_weight.push(self.data.colour_weight[j]);
        }
        out.sort_spatially(frame.bbox_min, frame.bbox_max);
    }
}

/// The learning rate at `fraction` of the budget: constant, then from halfway an exponential
/// decay to a tenth.
pub fn learning_rate(lr0: f32, fraction: f64) -> f32 {
    let f = ((fraction - 0.5) / 0.5).clamp(0.0, 1.0) as f32;
    lr0 * 0.1f32.powf(f)
}

/// Trains a network on `oracle` under `opt` (no export).
pub fn train<O: SurfaceOracle + ?Sized>(
    oracle: &O,
    opt: &FitOptions,
    control: &FitControl,
) -> Result<(Network, Frame, FitReport), FitError> {
    if opt.threads > 0 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opt.threads)
            .build()
            .map_err(|e| FitError::Options(format!("cannot start {} threads: {e}", opt.threads)))?;
        return pool.install(|| train_here(oracle, opt, control));
    }
    train_here(oracle, opt, control)
}

fn train_here<O: SurfaceOracle + ?Sized>(
    oracle: &O,
    opt: &FitOptions,
    control: &FitControl,
) -> Result<(Network, Frame, FitReport), FitError> {
    if opt.batch == 0 {
        return Err(FitError::Options("batch size 0".into()));
    }
    match opt.budget {
        Budget::Steps(0) => return Err(FitError::Options("0 steps".into())),
        Budget::Seconds(s) if !(s > 0.0 && s.is_finite()) => {
            return Err(FitError::Options(format!("{s} seconds is not a budget")))
        }
        _ => {}
    }
    let frame = Frame::new(oracle.bounds(), &opt.shape, opt.margin)?;
    let mut net = Network::new(
        opt.shape.clone(),
        frame.warp_bound,
        opt.appearance == Appearance::Unlit,
        opt.seed,
    )?;
    let mut kernels = CpuKernels::new(&net);
    let adam = AdamConfig::default();
    let start = Instant::now();
    let pool_len = opt.batch * 16;
    let mut pool = Pool {
        data: generate_batch(oracle, &frame, pool_len, opt.seed, 0),
        cursor: 0,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(opt.seed ^ 0x05ee_df17);
    let mut batch = Batch::default();
    let mut step = 0u64;
    let mut kernel_seconds = 0.0;
    let mut last = crate::kernels::StepStats::default();
    loop {
        let fraction = match opt.budget {
            Budget::Steps(n) => step as f64 / n as f64,
            Budget::Seconds(s) => start.elapsed().as_secs_f64() / s,
        };
        if fraction >= 1.0 {
            break;
        }
        if control.cancel.is_some_and(CancelToken::is_cancelled) {
            return Err(FitError::Cancelled);
        }
        step += 1;
        pool.renew(oracle, &frame, opt.batch / 4, opt.seed, step);
        pool.draw(&mut rng, opt.batch, &frame, &mut batch);
        let t = Instant::now();
        last = kernels.forward_backward(&net, &batch, &opt.loss);
        if !last.loss.is_finite() {
            return Err(FitError::Diverged {
                step,
                loss: last.loss as f32,
            });
        }
        kernels.adam_step(&mut net, &adam, learning_rate(opt.learning_rate, fraction));
        kernel_seconds += t.elapsed().as_secs_f64();
        if let Some(p) = control.progress {
            let elapsed = start.elapsed().as_secs_f64();
            p(&FitProgress::Step {
                step,
                total_steps: match opt.budget {
                    Budget::Steps(n) => Some(n),
                    Budget::Seconds(_) => None,
                },
                fraction: match opt.budget {
                    Budget::Steps(n) => step as f64 / n as f64,
                    Budget::Seconds(s) => (elapsed / s).min(1.0),
                },
                loss: last.loss,
                sample_psnr: last.colour_psnr(),
                samples_per_second: (step * opt.batch as u64) as f64 / elapsed.max(1e-9),
            });
        }
    }
    let train_seconds = start.elapsed().as_secs_f64();
    let samples = step * opt.batch as u64;
    let report = FitReport {
        steps: step,
        samples,
        train_seconds,
        kernel_seconds,
        samples_per_second: samples as f64 / train_seconds.max(1e-9),
        kernel_samples_per_second: samples as f64 / kernel_seconds.max(1e-9),
        final_loss: last.loss,
        final_sample_psnr: last.colour_psnr(),
        bake_seconds: 0.0,
        bbox_min: frame.bbox_min.to_array(),
        bbox_max: frame.bbox_max.to_array(),
        threads: rayon::current_num_threads(),
    };
    Ok((net, frame, report))
}

/// Trains on `oracle` and exports the complete asset (grids baked from the network).
pub fn fit_surface<O: SurfaceOracle + ?Sized>(
    oracle: &O,
    opt: &FitOptions,
    control: &FitControl,
) -> Result<(Asset, FitReport), FitError> {
    let (net, frame, mut report) = train(oracle, opt, control)?;
    let t = Instant::now();
    let export_opt = frame.export_options(opt, control.cancel.cloned());
    let mut on_bake = |b: BakeProgress| {
        if let Some(p) = control.progress {
            p(&FitProgress::Bake(b));
        }
    };
    let asset = export::export(&net, &export_opt, &mut on_bake).map_err(|e| match e {
        FitError::Tools(nerf_asset_tools::error::ToolsError::Backend(
            nerf_asset_core::BackendError::Cancelled,
        )) => FitError::Cancelled,
        e => e,
    })?;
    report.bake_seconds = t.elapsed().as_secs_f64();
    Ok((asset, report))
}
