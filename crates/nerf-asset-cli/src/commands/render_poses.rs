//! `nerf-asset render --poses transforms.json [--frames 0,3,7] -o DIR/`: one PNG per dataset
//! frame at its camera (the fit crate reads the dataset and converts its cameras; this file
//! only names, renders and writes).

use std::collections::HashSet;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use nerf_asset::{Control, RenderStats};
use nerf_asset_fit::eval::dataset_views;
use nerf_asset_fit::Dataset;
use nerf_asset_tools::images::BitDepth;

use super::common;
use super::render::{check_args, Args};
use crate::exit::Status;
use crate::output;
use crate::progress::{self, duration};
use nerf_asset_tools::turntable::encode_frame;

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    check_args(args)?;
    if args.depth.is_some() {
        bail!("--depth: not with --poses");
    }
    let poses = args.poses.as_deref().context("--poses")?;
    let ds = Dataset::open(poses)?;
    let views = dataset_views(&ds, args.frames.as_deref())?;
    let dir = &args.output;
    if dir.exists() && !dir.is_dir() {
        bail!("{}: with --poses, -o names a directory", dir.display());
    }
    let mut seen = HashSet::new();
    let outputs: Vec<_> = views
        .iter()
        .map(|v| dir.join(format!("{}.png", v.name)))
        .collect();
    for o in &outputs {
        if !seen.insert(o.clone()) {
            bail!(
                "{}: two frames would both be written as {} (their file_path names coincide)",
                poses.display(),
                o.display()
            );
        }
    }

    let file = common::open(&args.file)?;
    let engine = args.shot.compute.engine()?;
    let node = file.into_node(args.shot.node)?;
    let node_index = node.node_index;
    let settings = node.asset.without_payloads();
    // The directory is made once the dataset and the asset are known good.
    if !dir.exists() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("could not create {}", dir.display()))?;
    }
    for o in &outputs {
        output::check_writable(
            o,
            &[&args.file, poses],
            output::Overwrite::from_force(args.force),
        )?;
    }
    let conventions = args.shot.compute.conventions()?;
    let mut scene = engine
        .prepare_owned(node.asset, &conventions)
        .with_context(|| format!("{}: node {node_index}", args.file.display()))?;
    // Colour, background, spp and skips from the flags, resolved as any frame; the dataset
    // gives the camera and size.
    let frame = args.shot.frame().resolve(&settings)?;
    for w in frame.warnings.iter().filter(|w| !w.contains("camera")) {
        eprintln!("warning: {w}");
    }
    let options = frame.options;
    let depth = if args.bit_depth == 16 {
        BitDepth::Sixteen
    } else {
        BitDepth::Eight
    };
    let pixels: u64 = views
        .iter()
        .map(|v| v.camera.width as u64 * v.camera.height as u64)
        .sum();
    let bar = progress::bar(pixels, "render");
    let mut staged = output::Staged::new(output::Overwrite::from_force(args.force));
    let mut stats = RenderStats::default();
    let mut render_time = Duration::ZERO;
    let mut done_before = 0u64;
    for (v, out) in views.iter().zip(&outputs) {
        let on_progress = |done: usize, _total: usize| bar.set_position(done_before + done as u64);
        let control = Control::new()
            .cancel(crate::cancel::token())
            .progress(&on_progress);
        let t = Instant::now();
        let image = scene.render(&v.camera, &options, &control)?;
        render_time += t.elapsed();
        stats.add(&image.stats);
        done_before += v.camera.width as u64 * v.camera.height as u64;
        staged.write(
            out,
            &encode_frame(&image, args.alpha, depth, args.png_compression.into())?,
        )?;
    }
    bar.finish_and_clear();
    staged.publish()?;
    println!(
        "rendered {} frames of {} into {} ({} spp) in {} ({} total): {}rays/s; {}",
        views.len(),
        poses.display(),
        dir.display(),
        options.spp,
        duration(render_time),
        duration(start.elapsed()),
        progress::rate(stats.rays as f64, render_time),
        scene.name()
    );
    Ok(Status::Success)
}
