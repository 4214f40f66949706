//! `nerf-asset eval ASSET --mesh MESH [--poses transforms.json | --views N]`: PSNR and SSIM of
//! the asset's renders against the mesh's reference render (or, with --poses and no --mesh,
//! the dataset's ground-truth images). The evaluation is the fit crate's; this parses and prints.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use nerf_asset_fit::eval::{self, EvalReport};
use nerf_asset_fit::{Appearance, Dataset, Mesh, MeshOracle};
use nerf_asset_tools::images::{BitDepth, FloatImage};

use super::common;
use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::output;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AppearanceArg {
    Unlit,
    Lit,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The asset (.gltf or .glb).
    pub file: PathBuf,
    /// The source mesh (.glb, .gltf or .obj) to render as the reference.
    #[arg(long, value_name = "MESH")]
    pub mesh: Option<PathBuf>,
    /// Evaluate at the cameras of this transforms.json (against its images without --mesh).
    #[arg(long, value_name = "transforms.json", conflicts_with = "views")]
    pub poses: Option<PathBuf>,
    /// With --poses: only these frames, e.g. 0,3,7.
    #[arg(
        long,
        value_delimiter = ',',
        requires = "poses",
        value_name = "I,J,..."
    )]
    pub frames: Option<Vec<usize>>,
    /// Held-out orbit views around the asset's default camera (without --poses).
    #[arg(long, default_value_t = 20)]
    pub views: u32,
    /// Orbit view width and height in pixels.
    #[arg(long, default_value_t = 400)]
    pub width: u32,
    #[arg(long, default_value_t = 400)]
    pub height: u32,
    /// Samples per pixel of both renders (a perfect square).
    #[arg(long, default_value_t = 1)]
    pub spp: u32,
    /// The mesh's colour: its base colour, or the fixed light rig.
    #[arg(long, value_enum, default_value_t = AppearanceArg::Unlit)]
    pub appearance: AppearanceArg,
    /// Write asset | reference | 4x difference images here, one PNG per view.
    #[arg(long, value_name = "DIR")]
    pub images: Option<PathBuf>,
    /// Print the table as JSON.
    #[arg(long)]
    pub json: bool,
    /// Overwrite existing images.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub compute: ComputeArgs,
}

pub fn run(args: &Args) -> Result<Status> {
    // The engine's frame checks (size, spp), with messages naming our flags.
    nerf_asset::FrameRequest {
        camera: nerf_asset::core::camera::CameraRequest {
            width: args.width,
            height: args.height,
            ..Default::default()
        },
        spp: Some(args.spp),
        ..Default::default()
    }
    .check()
    .map_err(super::shot::flag_error)?;
    if args.mesh.is_none() && args.poses.is_none() {
        bail!(
            "eval: give --mesh MESH (and --poses or --views), or --poses with ground-truth images"
        );
    }
    if args.poses.is_none() && args.views == 0 {
        bail!("--views: needs at least 1 view");
    }
    let dataset = args.poses.as_deref().map(Dataset::open).transpose()?;
    let oracle = match &args.mesh {
        Some(m) => {
            let appearance = match args.appearance {
                AppearanceArg::Unlit => Appearance::Unlit,
                AppearanceArg::Lit => Appearance::Lit,
            };
            Some(MeshOracle::new(Mesh::open(m)?, appearance))
        }
        None => None,
    };
    let file = common::open(&args.file)?;
    let engine = args.compute.engine()?;
    let node = file.into_node(None)?;
    let mut scene = engine
        .prepare_owned(node.asset, &args.compute.conventions()?)
        .with_context(|| format!("{}: node {}", args.file.display(), node.node_index))?;
    let mut options = scene.default_options();
    options.spp = args.spp;
    let views = match &dataset {
        Some(ds) => eval::dataset_views(ds, args.frames.as_deref())?,
        None => eval::orbit_views(&scene.default_orbit(), args.views, args.width, args.height),
    };
    let keep = args.images.is_some();
    if let Some(dir) = &args.images {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("could not create {}", dir.display()))?;
        for v in &views {
            output::check_writable(
                &dir.join(format!("{}.png", v.name)),
                &[&args.file],
                output::Overwrite::from_force(args.force),
            )?;
        }
    }
    let report = match (&oracle, &dataset) {
        (Some(o), _) => eval::evaluate_mesh(&mut scene, o, &views, &options, keep)?,
        (None, Some(ds)) => {
            eval::evaluate_dataset(&mut scene, ds, args.frames.as_deref(), &options, keep)?
        }
        (None, None) => bail!("eval: give --mesh MESH or --poses"),
    };
    if let Some(dir) = &args.images {
        write_images(
            dir,
            &views,
            &report,
            output::Overwrite::from_force(args.force),
        )?;
    }
    print(args, &report);
    Ok(Status::Success)
}

fn write_images(
    dir: &std::path::Path,
    views: &[eval::EvalView],
    report: &EvalReport,
    overwrite: output::Overwrite,
) -> Result<()> {
    for (v, (ours, theirs)) in views.iter().zip(&report.images) {
        let img = eval::side_by_side(ours, theirs);
        let rgb = nerf_asset_tools::images::rgba_to_rgb(&img.rgba);
        let png = nerf_asset::encode_png(
            FloatImage {
                width: img.width,
                height: img.height,
                channels: 3,
                data: &rgb,
            },
            BitDepth::Eight,
        )?;
        output::write_atomic(&dir.join(format!("{}.png", v.name)), &png, overwrite)?;
    }
    Ok(())
}

fn print(args: &Args, r: &EvalReport) {
    if args.json {
        let views: Vec<_> = r
            .views
            .iter()
            .map(|v| serde_json::json!({"view": v.name, "psnr": v.psnr.min(100.0), "ssim": v.ssim}))
            .collect();
        let doc = serde_json::json!({"views": views, "mean_psnr": r.mean_psnr(), "mean_ssim": r.mean_ssim()});
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
        return;
    }
    println!("{:<16} {:>9} {:>7}", "view", "PSNR dB", "SSIM");
    for v in &r.views {
        println!("{:<16} {:>9.2} {:>7.4}", v.name, v.psnr.min(100.0), v.ssim);
    }
    println!(
        "{:<16} {:>9.2} {:>7.4}",
        "mean",
        r.mean_psnr(),
        r.mean_ssim()
    );
    println!(
        "evaluated {} views of {}: PSNR {:.2} dB, SSIM {:.4}",
        r.views.len(),
        args.file.display(),
        r.mean_psnr(),
        r.mean_ssim()
    );
}
