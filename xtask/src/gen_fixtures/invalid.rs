//! Invalid fixtures: one file per failure class, from `nerf_asset_tools::fixtures::invalid`.

use anyhow::Result;

use super::Files;

pub fn add(_files: &mut Files) -> Result<()> {
    Ok(())
}
