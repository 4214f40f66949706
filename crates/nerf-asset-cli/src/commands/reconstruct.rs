//! `nerf-asset reconstruct`: extract the occupancy surface (spatial output 0 = ln(sigma_threshold))
//! with surface nets and store it in the asset's mesh fields, or export it.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use nerf_asset_tools::mesh::{self, MeshFormat, Progress, ReconstructOptions, Stage};

use super::common;
use crate::compute::ComputeArgs;
use crate::exit::Status;
use crate::output;
use crate::progress::{self, duration};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Output: .gltf/.glb (the asset with the mesh stored in mesh_verts/mesh_faces) or .obj/.ply (the mesh alone).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Grid nodes per axis over the bbox.
    #[arg(long, default_value_t = 256)]
    pub resolution: usize,
    /// Simplify to at most this many faces.
    #[arg(long)]
    pub target_faces: Option<usize>,
    /// glTF node index of the extension node (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    #[command(flatten)]
    pub compute: ComputeArgs,
    /// Overwrite OUT if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    let format = MeshFormat::from_path(&args.output)?;
    if !(2..=mesh::MAX_RESOLUTION).contains(&args.resolution) {
        bail!(
            "--resolution: {} is outside [2, {}]",
            args.resolution,
            mesh::MAX_RESOLUTION
        );
    }
    let overwrite = output::Overwrite::from_force(args.force);
    output::check_writable(&args.output, &[&args.file], overwrite)?;
    let conventions = args.compute.conventions()?;
    let file = common::open(&args.file)?;
    let index = file.node_position(args.node)?;
    let mut doc = file.document;
    let options = ReconstructOptions {
        resolution: args.resolution,
        target_faces: args.target_faces,
        ..ReconstructOptions::default()
    };
    let bar = progress::bar(0, "reconstruct");
    let mut on_progress = |p: Progress| {
        bar.set_length(p.total);
        bar.set_position(p.done);
        bar.set_message(match p.stage {
            Stage::Sample => "sampling",
            Stage::Extract => "extracting",
            Stage::Simplify => "simplifying",
        });
    };
    // A device fault under `auto` reruns the reconstruction on the cpu (the typed
    // `MeshError::Backend` says it was one).
    let mut engine = args.compute.engine()?;
    let tri = engine.run(|b| {
        mesh::reconstruct_node(b, &mut doc, index, &conventions, &options, &mut on_progress)
    })?;
    bar.finish_and_clear();
    match format {
        MeshFormat::Gltf | MeshFormat::Glb => {
            output::write_atomic(&args.output, &doc.to_bytes_for(&args.output)?, overwrite)?
        }
        MeshFormat::Obj | MeshFormat::Ply => {
            output::atomically(&args.output, overwrite, |tmp| {
                Ok(mesh::write_output(&doc, index, &tri, tmp, None)?)
            })?;
        }
    }
    let topo = mesh::topology(&tri);
    println!(
        "wrote {} ({} vertices, {} faces, {}) at resolution {} in {} on {}",
        args.output.display(),
        tri.vertex_count(),
        tri.face_count(),
        if topo.is_closed_manifold() {
            "closed"
        } else {
            "open"
        },
        args.resolution,
        duration(start.elapsed()),
        engine.name()
    );
    Ok(Status::Success)
}
