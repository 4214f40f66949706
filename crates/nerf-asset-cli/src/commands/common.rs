//! Helpers shared by the commands: loading an asset, picking a node, reading conventions.

use std::path::Path;

use anyhow::Result;
use nerf_asset::AssetFile;

/// Opens `path` through the engine ([`nerf_asset::open`]: default limits, at least one
/// extension node; errors are one line naming the file and field) and prints its warnings on
/// stderr, one line each: the prelude every command that works on one asset shares.
pub fn open(path: &Path) -> Result<AssetFile> {
    let file = open_quietly(path)?;
    print_warnings(&file);
    Ok(file)
}

/// [`open`] without printing the warnings (`inspect --json` reports them itself).
pub fn open_quietly(path: &Path) -> Result<AssetFile> {
    Ok(nerf_asset::open(path)?)
}

pub fn print_warnings(file: &AssetFile) {
    for p in file.warnings() {
        eprintln!("warning: {}: {p}", file.path.display());
    }
}
