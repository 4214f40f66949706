//! `nerf-asset fit mesh`: distils a textured mesh into a complete ADOBE_nerf_asset (the
//! trainer, the mesh loader and the evaluation live in `nerf_asset_fit`; this parses, shows
//! progress and writes).

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Result;
use nerf_asset::format::Document;
use nerf_asset_fit::distill::{Appearance, FitControl, FitProgress};
use nerf_asset_fit::request::MeshRequest;
use nerf_asset_fit::{FitError, Preset};

use crate::exit::Status;
use crate::output;
use crate::progress::{self, bytes, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub source: Source,
}

#[derive(clap::Subcommand, Debug)]
pub enum Source {
    /// Distil a textured mesh (.glb, .gltf or .obj with .mtl) into an asset.
    Mesh(MeshArgs),
    /// Train on posed images (a NeRF-synthetic or instant-ngp transforms.json) by volume rendering.
    Images(super::fit_images::ImagesArgs),
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum PresetArg {
    /// 8 levels of 2^15 rows (resolutions 16..384): fast, for previews and CI.
    Small,
    /// The spec's default sizes (8 x 524288 x 4, resolutions 80..1186).
    Default,
}

impl From<PresetArg> for Preset {
    fn from(p: PresetArg) -> Preset {
        match p {
            PresetArg::Small => Preset::Small,
            PresetArg::Default => Preset::Default,
        }
    }
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum AppearanceArg {
    /// The base colour exactly; the view-dependent part frozen near zero.
    Unlit,
    /// A fixed light rig (one directional light plus ambient, Lambert + GGX) baked in.
    Lit,
}

#[derive(clap::Args, Debug)]
pub struct MeshArgs {
    /// The mesh: .glb, .gltf or .obj (with its .mtl and textures beside it).
    pub mesh: PathBuf,
    /// The .gltf or .glb asset to write.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    #[arg(long, value_enum, default_value_t = PresetArg::Small)]
    pub preset: PresetArg,
    /// Train for this many seconds (default: 60).
    #[arg(long, conflicts_with = "steps")]
    pub seconds: Option<f64>,
    /// Train for this many steps instead (deterministic for a seed).
    #[arg(long)]
    pub steps: Option<u64>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, value_enum, default_value_t = AppearanceArg::Unlit)]
    pub appearance: AppearanceArg,
    /// Samples per training step (default: the preset's, 16384 small / 32768 default).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Held-out orbit views scored against the mesh's reference render (0: none).
    #[arg(long, default_value_t = 20)]
    pub eval_views: u32,
    /// Width and height of the held-out views.
    #[arg(long, default_value_t = 200)]
    pub eval_size: u32,
    /// Write the fit's figures (options, timings, throughput, PSNR/SSIM) as JSON.
    #[arg(long, value_name = "R.json")]
    pub report: Option<PathBuf>,
    /// Overwrite OUT (and the report) if they exist.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    match &args.source {
        Source::Mesh(a) => run_mesh(a),
        Source::Images(a) => super::fit_images::run_images(a),
    }
}

pub(super) fn cancelled(e: FitError) -> anyhow::Error {
    match e {
        FitError::Cancelled => crate::cancel::Interrupted.into(),
        e => e.into(),
    }
}

fn run_mesh(a: &MeshArgs) -> Result<Status> {
    let start = Instant::now();
    output::require_gltf(&a.output)?;
    let overwrite = output::Overwrite::from_force(a.force);
    output::check_writable(&a.output, &[&a.mesh], overwrite)?;
    if let Some(r) = &a.report {
        output::check_writable(r, &[&a.mesh, &a.output], overwrite)?;
    }
    let request = MeshRequest {
        preset: a.preset.into(),
        steps: a.steps,
        seconds: a.seconds,
        seed: a.seed,
        appearance: match a.appearance {
            AppearanceArg::Unlit => Appearance::Unlit,
            AppearanceArg::Lit => Appearance::Lit,
        },
        batch: a.batch,
        threads: a.threads,
        eval_views: a.eval_views,
        eval_size: a.eval_size,
    };

    let bar = progress::bar(1000, "fit");
    let last_msg = Mutex::new(Instant::now());
    let on_progress = |p: &FitProgress| match *p {
        FitProgress::Step {
            step,
            fraction,
            loss,
            sample_psnr,
            samples_per_second,
            ..
        } => {
            bar.set_position((fraction * 1000.0) as u64);
            let mut last = last_msg.lock().unwrap_or_else(|e| e.into_inner());
            if last.elapsed().as_millis() >= 200 {
                *last = Instant::now();
                bar.set_message(format!(
                    "step {step}, loss {loss:.4}, sample PSNR {sample_psnr:.1} dB, {:.0} k samples/s",
                    samples_per_second / 1e3
                ));
            }
        }
        FitProgress::Bake(b) => {
            bar.set_message(format!("bake {:?} {}/{}", b.stage, b.done, b.total));
        }
    };
    let control = FitControl {
        cancel: Some(crate::cancel::token()),
        progress: Some(&on_progress),
    };
    let fit = request.run(&a.mesh, &control).map_err(cancelled)?;
    bar.finish_and_clear();
    crate::cancel::check()?;
    let (psnr, ssim) = fit
        .held_out
        .map_or((f64::NAN, f64::NAN), |h| (h.psnr, h.ssim));

    let report_json = a.report.as_deref().map(|r| {
        let json = request.report(
            &a.mesh,
            Some(&a.output),
            &fit,
            start.elapsed().as_secs_f64(),
        );
        (r, json)
    });
    publish_fit(&a.output, &fit.asset, report_json, overwrite)?;
    let report = fit.report;
    let size = std::fs::metadata(&a.output).map(|m| m.len()).unwrap_or(0);
    let held_out = if a.eval_views > 0 {
        format!(
            ", held-out PSNR {psnr:.2} dB / SSIM {ssim:.4} on {} views",
            a.eval_views
        )
    } else {
        String::new()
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

/// Writes a fit's asset to `output` and, when asked, its `--report` JSON, both through the
/// publish API under `overwrite` (the one ending of `fit mesh` and `fit images`).
pub(super) fn publish_fit(
    output: &std::path::Path,
    asset: &nerf_asset::format::Asset,
    report: Option<(&std::path::Path, serde_json::Value)>,
    overwrite: output::Overwrite,
) -> Result<()> {
    let doc = Document::from_asset(asset.clone());
    output::write_atomic(output, &doc.to_bytes_for(output)?, overwrite)?;
    if let Some((path, json)) = report {
        output::write_atomic(
            path,
            serde_json::to_string_pretty(&json)?.as_bytes(),
            overwrite,
        )?;
    }
    Ok(())
}
