//! Valid fixtures: small assets from `nerf_asset_tools::synth`, written by the format crate.

use std::path::Path;

use anyhow::Result;

use super::Files;

pub fn add(_files: &mut Files) -> Result<()> {
    Ok(())
}

/// `--full`: a full-size asset under target/fixtures-full/.
pub fn write_full(_root: &Path) -> Result<()> {
    anyhow::bail!("--full needs nerf_asset_tools::synth, which has not landed yet")
}
