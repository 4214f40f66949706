//! `nerf-asset render`: one frame to PNG (8 or 16-bit, optional depth), or a turntable to
//! GIF, MP4 (through an installed ffmpeg) or numbered PNGs.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use nerf_asset::{Control, FrameRequest, PngCompression, RenderStats, Scene};
use nerf_asset_tools::images::{self, BitDepth, FloatImage};
use nerf_asset_tools::turntable::{self, encode_frame, Format, Mp4Writer};

use super::common;
use super::shot::ShotArgs;
use crate::exit::Status;
use crate::output;
use crate::progress::{self, duration};
use crate::timings::Phases;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Output: .png for one frame; with --turntable, .gif, .mp4 or a pattern like frames_%04d.png.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    #[command(flatten)]
    pub shot: ShotArgs,
    /// Also write the expected termination distance as a 16-bit gray PNG (scaled to the farthest hit).
    #[arg(long, value_name = "D.png")]
    pub depth: Option<PathBuf>,
    /// Write RGBA (alpha = 1 - final transmittance) instead of RGB.
    #[arg(long)]
    pub alpha: bool,
    /// PNG bit depth.
    #[arg(long, default_value_t = 8)]
    pub bit_depth: u8,
    /// Render N frames orbiting the azimuth range.
    #[arg(long, value_name = "N")]
    pub turntable: Option<u32>,
    /// Render at the camera-to-world poses of a NeRF / instant-ngp transforms.json (Blender
    /// convention, in the asset frame): one PNG per frame in the directory OUT, named after
    /// the frame's file_path. The dataset's cameras replace the camera and size flags.
    #[arg(long, value_name = "transforms.json", conflicts_with = "turntable")]
    pub poses: Option<PathBuf>,
    /// With --poses: only these frames (indices into "frames"), e.g. 0,3,7.
    #[arg(
        long,
        value_delimiter = ',',
        requires = "poses",
        value_name = "I,J,..."
    )]
    pub frames: Option<Vec<usize>>,
    /// Turntable frames per second (GIF and MP4).
    #[arg(long, default_value_t = 24)]
    pub fps: u32,
    /// PNG compression: fast (default), balanced, or smallest (the smallest file, slower).
    #[arg(long, value_enum, default_value_t = Compression::Fast)]
    pub png_compression: Compression,
    /// Print where the time went, phase by phase, on stderr.
    #[arg(long)]
    pub timings: bool,
    /// Overwrite existing outputs.
    #[arg(long)]
    pub force: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    Fast,
    Balanced,
    Smallest,
}

impl From<Compression> for PngCompression {
    fn from(c: Compression) -> PngCompression {
        match c {
            Compression::Fast => PngCompression::Fast,
            Compression::Balanced => PngCompression::Balanced,
            Compression::Smallest => PngCompression::Smallest,
        }
    }
}

/// What the turntable output is, by OUT's name.
enum Sink {
    Png,
    Gif,
    Mp4,
    Frames,
}

fn sink(args: &Args) -> Result<Sink> {
    let out = &args.output;
    let ext = output::extension(out)?;
    let pattern = out.to_string_lossy().contains('%');
    Ok(match (args.turntable.is_some(), Format::of(out)) {
        (false, _) if ext == "png" && !pattern => Sink::Png,
        (false, _) => bail!(
            "{}: a single frame is written as .png (use --turntable N for .gif, .mp4 or frames_%04d.png)",
            out.display()
        ),
        (true, Some(Format::Gif)) => Sink::Gif,
        (true, Some(Format::Mp4)) => Sink::Mp4,
        (true, Some(Format::Frames)) => Sink::Frames,
        (true, None) => bail!("{}: {}", out.display(), turntable::FORMATS),
    })
}

pub(super) fn check_args(args: &Args) -> Result<()> {
    args.shot.check()?;
    if let Some(t) = args.turntable {
        if t == 0 {
            bail!("--turntable: needs at least 1 frame");
        }
    }
    if args.bit_depth != 8 && args.bit_depth != 16 {
        bail!("--bit-depth: {} is not 8 or 16", args.bit_depth);
    }
    if args.fps == 0 {
        bail!("--fps: must be at least 1");
    }
    Ok(())
}

pub fn run(args: &Args) -> Result<Status> {
    if args.poses.is_some() {
        return super::render_poses::run(args);
    }
    let start = Instant::now();
    check_args(args)?;
    let sink = sink(args)?;
    let mut outputs = vec![args.output.clone()];
    if let Some(d) = &args.depth {
        if args.turntable.is_some() {
            bail!("--depth: only for single frames (not with --turntable)");
        }
        if output::extension(d)? != "png" {
            bail!("{}: --depth is written as .png", d.display());
        }
        outputs.push(d.clone());
    }
    if let (Sink::Frames, Some(n)) = (&sink, args.turntable) {
        // Every frame up front: a clash found after rendering half the frames wastes the work.
        outputs = (0..n as usize)
            .map(|i| frame_path(&args.output, i))
            .collect::<Result<_>>()?;
    }
    let overwrite = output::Overwrite::from_force(args.force);
    for o in &outputs {
        output::check_writable(o, &[&args.file], overwrite)?;
    }
    if matches!(sink, Sink::Mp4) {
        turntable::ensure_ffmpeg().map_err(anyhow::Error::msg)?;
    }

    let mut phases = Phases::default();
    let t_open = Instant::now();
    // The backend's device probe (tens of ms under `auto`) overlaps the file's load.
    let (file, engine, waited) = std::thread::scope(|s| {
        let engine = s.spawn(|| args.shot.compute.engine_unannounced());
        let file = common::open(&args.file);
        let t_wait = Instant::now();
        let engine = engine
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (file, engine, t_wait.elapsed())
    });
    // A bad file is the one error, as without the overlap.
    let file = file?;
    let engine = engine?;
    args.shot.compute.announce(&engine);
    phases.load(t_open.elapsed() - waited, &file.timings);
    phases.add("backend", waited);
    let node = file.into_node(args.shot.node)?;
    let node_index = node.node_index;
    // The table and grids move into the scene; the frames need only the asset's settings.
    let settings = node.asset.without_payloads();
    let asset = &settings;
    let conventions = args.shot.compute.conventions()?;
    let t_prepare = Instant::now();
    let mut scene = engine
        .prepare_owned(node.asset, &conventions)
        .with_context(|| format!("{}: node {node_index}", args.file.display()))?;
    phases.add("prepare", t_prepare.elapsed());

    // The frame request is the facade's: `serve`'s /render resolves the same way.
    let mut request = FrameRequest {
        camera: args.shot.camera(),
        background: args.shot.background,
        exposure: args.shot.exposure,
        gamma: args.shot.gamma,
        color_temperature: args.shot.color_temperature,
        spp: Some(args.shot.spp),
        no_skip: args.shot.no_skip,
        depth: args.depth.is_some(),
    };
    let azimuths = match args.turntable {
        None => vec![None],
        Some(n) => turntable::azimuths(asset.camera_azim_minmax(), n)
            .into_iter()
            .map(Some)
            .collect(),
    };
    let depth = if args.bit_depth == 16 {
        BitDepth::Sixteen
    } else {
        BitDepth::Eight
    };
    let frames_total = azimuths.len();
    // Both backends report progress in pixels.
    let pixels = args.shot.width as u64 * args.shot.height as u64;
    let bar = progress::bar(pixels * frames_total as u64, "render");
    let mut stats = RenderStats::default();
    let mut gif_frames = Vec::new();
    let mut mp4: Option<(Mp4Writer, output::Temp)> = None;
    let mut render_time = Duration::ZERO;
    let mut warned = false;
    // PNG outputs (frame, depth, numbered frames) appear together at the end, or not at all.
    let mut staged = output::Staged::new(overwrite);
    for (i, azim) in azimuths.iter().enumerate() {
        if let Some(a) = azim {
            request = turntable::frame_request(&request, *a);
        }
        let frame = request.resolve(asset)?;
        let (camera, options, warnings) = (frame.camera, frame.options, frame.warnings);
        if !warned {
            for w in warnings {
                eprintln!("warning: {w}");
            }
            warned = true;
        }
        let t = Instant::now();
        let done_before = i as u64 * pixels;
        let on_progress = |done: usize, _total: usize| bar.set_position(done_before + done as u64);
        // Ctrl-C stops the frame within a tile (cpu) or a batch of dispatches (wgpu).
        let control = Control::new()
            .cancel(crate::cancel::token())
            .progress(&on_progress);
        let image = scene.render(&camera, &options, &control)?;
        render_time += t.elapsed();
        stats.add(&image.stats);
        let level = args.png_compression.into();
        let t_encode = Instant::now();
        match sink {
            Sink::Png => staged.write(
                &args.output,
                &encode_frame(&image, args.alpha, depth, level)?,
            )?,
            Sink::Frames => {
                let path = frame_path(&args.output, i)?;
                staged.write(&path, &encode_frame(&image, args.alpha, depth, level)?)?;
            }
            Sink::Gif => gif_frames.push(image.rgba),
            Sink::Mp4 => {
                let (enc, _) = match &mut mp4 {
                    Some(e) => e,
                    None => {
                        let tmp = output::Temp::new(&args.output, overwrite)?;
                        let enc = Mp4Writer::start(
                            tmp.path(),
                            args.shot.width,
                            args.shot.height,
                            args.fps,
                        )
                        .map_err(anyhow::Error::msg)?;
                        mp4.insert((enc, tmp))
                    }
                };
                enc.push(&image.rgba).map_err(anyhow::Error::msg)?;
            }
        }
        if let (Some(path), Some(d)) = (&args.depth, &image.depth) {
            let gray = images::depth_to_gray(d, 0.0);
            let png = nerf_asset::encode_png_with(
                FloatImage {
                    width: args.shot.width,
                    height: args.shot.height,
                    channels: 1,
                    data: &gray,
                },
                BitDepth::Sixteen,
                level,
            )?;
            staged.write(path, &png)?;
        }
        phases.add("encode", t_encode.elapsed());
    }
    phases.add("render", render_time);
    bar.finish_and_clear();
    let t_write = Instant::now();
    staged.publish()?;
    match sink {
        Sink::Gif => {
            let delay = turntable::gif_delay(args.fps);
            let bytes = images::encode_gif(args.shot.width, args.shot.height, &gif_frames, delay)?;
            output::write_atomic(&args.output, &bytes, overwrite)?;
        }
        Sink::Mp4 => {
            if let Some((enc, tmp)) = mp4 {
                enc.finish().map_err(anyhow::Error::msg)?;
                crate::cancel::check()?;
                tmp.publish()?;
            }
        }
        _ => {}
    }
    phases.add("write", t_write.elapsed());
    if args.timings {
        phases.print(start.elapsed());
    }
    print_summary(
        args,
        &scene,
        frames_total,
        &stats,
        render_time,
        start.elapsed(),
    );
    Ok(Status::Success)
}

fn frame_path(pattern: &Path, i: usize) -> Result<PathBuf> {
    turntable::frame_path(pattern, i)
        .with_context(|| format!("{}: bad frame pattern", pattern.display()))
}

fn print_summary(
    args: &Args,
    scene: &Scene,
    frames: usize,
    stats: &RenderStats,
    render: Duration,
    total: Duration,
) {
    let rays = stats.rays.max(1) as f64;
    let steps = stats.steps.max(1) as f64;
    println!(
        "rendered {} ({}x{}, {} spp{}) in {} ({} total): {}rays/s, {:.1} samples/ray, skipped {:.1}% of steps by occupancy, {} distance jumps; {}",
        args.output.display(),
        args.shot.width,
        args.shot.height,
        args.shot.spp,
        if frames > 1 { format!(", {frames} frames") } else { String::new() },
        duration(render),
        duration(total),
        progress::rate(stats.rays as f64, render),
        stats.samples_evaluated as f64 / rays,
        100.0 * stats.skipped_occupancy as f64 / steps,
        stats.skipped_distance,
        scene.name()
    );
}
