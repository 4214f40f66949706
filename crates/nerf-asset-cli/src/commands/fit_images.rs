//! `nerf-asset fit images`: trains an ADOBE_nerf_asset on posed images (a NeRF-synthetic or
//! instant-ngp `transforms.json`) by volume rendering; the trainer, the dataset and the
//! evaluation live in `nerf_asset_fit::images`; this parses, shows progress and writes.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Result;
use nerf_asset_fit::images::{Background, ImagesControl, ImagesProgress};
use nerf_asset_fit::request::ImagesRequest;

use super::fit::{cancelled, publish_fit, PresetArg};
use crate::exit::Status;
use crate::output;
use crate::progress::{self, bytes, duration};

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackgroundArg {
    White,
    Black,
    /// A random colour per training ray (alpha datasets); the asset and the scores use white.
    Random,
}

#[derive(clap::Args, Debug)]
pub struct ImagesArgs {
    /// The training frames: a NeRF-synthetic or instant-ngp transforms.json.
    pub transforms: PathBuf,
    /// The .gltf or .glb asset to write.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Held-out views scored through the engine (PSNR / SSIM), as `render --poses` renders.
    #[arg(long, value_name = "T.json")]
    pub test: Option<PathBuf>,
    /// Validation views, scored like --test and reported separately.
    #[arg(long, value_name = "V.json")]
    pub val: Option<PathBuf>,
    /// Score only the first N test / validation views (0: all).
    #[arg(long, default_value_t = 0)]
    pub views: usize,
    #[arg(long, value_enum, default_value_t = PresetArg::Small)]
    pub preset: PresetArg,
    /// Train for this many seconds (default: 60).
    #[arg(long, conflicts_with = "steps")]
    pub seconds: Option<f64>,
    /// Train for this many steps instead (deterministic for a seed and thread count).
    #[arg(long)]
    pub steps: Option<u64>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, value_enum, default_value_t = BackgroundArg::White)]
    pub background: BackgroundArg,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Write the fit's figures (options, timings, throughput, PSNR/SSIM) as JSON.
    #[arg(long, value_name = "R.json")]
    pub report: Option<PathBuf>,
    /// Overwrite OUT (and the report) if they exist.
    #[arg(long)]
    pub force: bool,
}

pub fn run_images(a: &ImagesArgs) -> Result<Status> {
    let start = Instant::now();
    output::require_gltf(&a.output)?;
    let overwrite = output::Overwrite::from_force(a.force);
    output::check_writable(&a.output, &[&a.transforms], overwrite)?;
    if let Some(r) = &a.report {
        output::check_writable(r, &[&a.transforms, &a.output], overwrite)?;
    }
    let request = ImagesRequest {
        test: a.test.clone(),
        val: a.val.clone(),
        views: a.views,
        preset: a.preset.into(),
        steps: a.steps,
        seconds: a.seconds,
        seed: a.seed,
        background: match a.background {
            BackgroundArg::White => Background::White,
            BackgroundArg::Black => Background::Black,
            BackgroundArg::Random => Background::Random,
        },
        threads: a.threads,
    };

    let bar = progress::bar(1000, "fit");
    let last_msg = Mutex::new(Instant::now());
    let on_progress = |p: &ImagesProgress| match *p {
        ImagesProgress::Step {
            step,
            fraction,
            loss,
            test_psnr,
            samples_per_second,
            ..
        } => {
            bar.set_position((fraction * 1000.0) as u64);
            let mut last = last_msg.lock().unwrap_or_else(|e| e.into_inner());
            if last.elapsed().as_millis() >= 200 {
                *last = Instant::now();
                let t = if test_psnr.is_finite() {
                    format!(", test PSNR {test_psnr:.1} dB")
                } else {
                    String::new()
                };
                bar.set_message(format!(
                    "step {step}, loss {loss:.5}{t}, {:.0} k samples/s",
                    samples_per_second / 1e3
                ));
            }
        }
        ImagesProgress::Bake(b) => {
            bar.set_message(format!("bake {:?} {}/{}", b.stage, b.done, b.total));
        }
    };
    let control = ImagesControl {
        cancel: Some(crate::cancel::token()),
        progress: Some(&on_progress),
    };
    let fit = request.run(&a.transforms, &control).map_err(cancelled)?;
    bar.finish_and_clear();
    crate::cancel::check()?;

    let report_json = a.report.as_deref().map(|r| {
        let json = request.report(
            &a.transforms,
            Some(&a.output),
            &fit,
            start.elapsed().as_secs_f64(),
        );
        (r, json)
    });
    publish_fit(&a.output, &fit.asset, report_json, overwrite)?;
    let (report, test_score) = (fit.report, fit.test);
    let size = std::fs::metadata(&a.output).map(|m| m.len()).unwrap_or(0);
    let held_out = match test_score {
        Some(t) => format!(
            ", test PSNR {:.2} dB / SSIM {:.4} on {} views",
            t.psnr, t.ssim, t.views
        ),
        None => String::new(),
    };
    println!(
        "wrote {} ({}) in {}: {} steps, {:.0} k samples/s on {} threads{held_out}",
        a.output.display(),
        bytes(size),
        duration(start.elapsed()),
        report.steps,
        report.samples_per_second / 1e3,
        report.threads,
    );
    Ok(Status::Success)
}
