//! `nerf-asset mesh`: export the stored coarse mesh to OBJ, PLY or glTF/GLB.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use nerf_asset_tools::mesh::{self, Up};

use super::common;
use crate::exit::Status;
use crate::output;
use crate::progress::duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Output: .obj, .ply (the mesh alone) or .glb/.gltf (the asset with the mesh as a primitive on its node).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Up axis of .obj/.ply output: z (the asset frame, default) or y.
    #[arg(long, value_parser = ["z", "y"])]
    pub up: Option<String>,
    /// glTF node index of the extension node (default: the first).
    #[arg(long)]
    pub node: Option<usize>,
    /// Overwrite OUT if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    let start = Instant::now();
    let format = mesh::MeshFormat::from_path(&args.output)?;
    if args.up.as_deref() == Some("z")
        && matches!(format, mesh::MeshFormat::Glb | mesh::MeshFormat::Gltf)
    {
        bail!(
            "{}: --up z applies to .obj and .ply only (glTF is Y-up, SEMANTICS.md section 2)",
            args.output.display()
        );
    }
    let overwrite = output::Overwrite::from_force(args.force);
    output::check_writable(&args.output, &[&args.file], overwrite)?;
    let up = match args.up.as_deref() {
        Some("y") => Some(Up::Y),
        Some(_) => Some(Up::Z),
        None => None,
    };
    let file = common::open(&args.file)?;
    let index = file.node_position(args.node)?;
    let doc = &file.document;
    let tri = mesh::stored_mesh(doc, index).with_context(|| {
        format!(
            "{}: node {}",
            args.file.display(),
            doc.nodes[index].node_index
        )
    })?;
    let format = output::atomically(&args.output, overwrite, |tmp| {
        Ok(mesh::write_output(doc, index, &tri, tmp, up)?)
    })?;
    println!(
        "wrote {} ({format:?}, {} vertices, {} faces) in {}",
        args.output.display(),
        tri.vertex_count(),
        tri.face_count(),
        duration(start.elapsed())
    );
    Ok(Status::Success)
}
