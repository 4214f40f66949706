//! `nerf-asset compare`: every stage of every asset on two backends (hash indices, encoding,
//! spatial and vdep MLPs, occupancy, density nodes, baked density grid, rendered pixels)
//! against the SEMANTICS.md section 14 tolerances; a table (or JSON) on stdout, with `-o DIR`
//! also `report.json` and per-fixture actual/expected/difference PNGs. Exit 1 on any failure.
//! `cargo xtask compare` runs this over `fixtures/valid`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use nerf_asset_tools::compare::{compare_files, fixture_files, CompareOptions};

use crate::compute::{read_conventions, BackendArg};
use crate::exit::Status;
use crate::progress::{self, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Asset files, or folders whose .gltf/.glb files are all compared.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    // Hidden alias: the old spelling --out.
    /// Folder for report.json and the heatmap PNGs (created; files in it are replaced).
    #[arg(short = 'o', long = "output", alias = "out", value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The reference backend.
    #[arg(long, value_enum, default_value_t = BackendArg::Cpu)]
    pub backend_a: BackendArg,
    /// The backend checked against it.
    #[arg(long, value_enum, default_value_t = BackendArg::Wgpu)]
    pub backend_b: BackendArg,
    /// Render width per asset.
    #[arg(long, default_value_t = 64)]
    pub width: u32,
    /// Render height per asset.
    #[arg(long, default_value_t = 64)]
    pub height: u32,
    /// Random points per probe stage.
    #[arg(long, default_value_t = 2048)]
    pub points: usize,
    /// Seed of the probe points and directions.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Conventions JSON applied to every asset (default: SEMANTICS.md's defaults).
    #[arg(long, value_name = "FILE")]
    pub conventions: Option<PathBuf>,
    /// Print the report as JSON instead of the table (the summary goes to stderr).
    #[arg(long)]
    pub json: bool,
}

fn check_args(args: &Args) -> Result<()> {
    if args.width == 0 || args.height == 0 || args.width > 4096 || args.height > 4096 {
        bail!(
            "--width/--height: {}x{} must be within 1x1 ..= 4096x4096",
            args.width,
            args.height
        );
    }
    if args.points == 0 || args.points > 1 << 22 {
        bail!("--points: {} must be in 1..=4194304", args.points);
    }
    Ok(())
}

/// The inputs with folders expanded to their asset files.
fn files(args: &Args) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in &args.inputs {
        if p.is_dir() {
            let found = fixture_files(p)?;
            if found.is_empty() {
                bail!("{}: no .gltf or .glb files in this folder", p.display());
            }
            out.extend(found);
        } else if p.exists() {
            out.push(p.clone());
        } else {
            bail!("{}: no such file or folder", p.display());
        }
    }
    Ok(out)
}

fn engine(which: &str, choice: BackendArg) -> Result<nerf_asset::Engine> {
    let engine =
        nerf_asset::Engine::new(choice.into()).with_context(|| format!("--backend-{which}"))?;
    if choice == BackendArg::Auto {
        eprintln!("note: --backend-{which}: {}", engine.note());
    }
    Ok(engine)
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    check_args(args)?;
    let files = files(args)?;
    let conventions = match &args.conventions {
        Some(p) => read_conventions(p)?,
        None => Default::default(),
    };
    let (a, b) = (engine("a", args.backend_a)?, engine("b", args.backend_b)?);
    let options = CompareOptions {
        points: args.points,
        width: args.width,
        height: args.height,
        seed: args.seed,
        out: args.out.clone(),
        density_shape: None,
    };
    let bar = progress::bar(files.len() as u64, "compare");
    let mut started = 0u64;
    let report = compare_files(
        a.backend(),
        b.backend(),
        &files,
        &conventions,
        &options,
        &mut |f| {
            bar.set_position(started);
            bar.set_message(f.display().to_string());
            started += 1;
        },
    )?;
    bar.finish_and_clear();
    let failed = report.failures().count();
    let summary = format!(
        "compare: {} of {} stage checks passed over {} files in {}{}",
        report.results.len() - failed,
        report.results.len(),
        files.len(),
        duration(start.elapsed()),
        args.out
            .as_ref()
            .map(|o| format!("; report and heatmaps in {}", o.display()))
            .unwrap_or_default()
    );
    if args.json {
        println!("{}", report.to_json());
        eprintln!("{summary}");
    } else {
        print!("{}", report.table());
        println!("{summary}");
    }
    if failed > 0 {
        for r in report.failures() {
            eprintln!(
                "FAILED: {} {}: max {:.3e}, tolerance {} ({})",
                r.fixture, r.stage, r.max, r.tolerance, r.note
            );
        }
        return Ok(Status::Invalid);
    }
    Ok(Status::Success)
}
