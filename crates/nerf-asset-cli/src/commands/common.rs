//! Helpers shared by the commands: loading an asset, picking a node, reading conventions.

use std::path::Path;

use anyhow::{bail, Result};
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

/// `nodes[0].extensions.ADOBE_nerf_asset.hash_grid` as an RFC 6901 JSON pointer
/// (`/nodes/0/extensions/ADOBE_nerf_asset/hash_grid`), the form the Khronos validator prints.
pub fn json_pointer(path: &str) -> String {
    if path.is_empty() {
        return String::new();
    }
    let mut out = String::new();
    for part in path.split('.') {
        let mut rest = part;
        let name_end = rest.find('[').unwrap_or(rest.len());
        let name = &rest[..name_end];
        if !name.is_empty() {
            out.push('/');
            out.push_str(&name.replace('~', "~0").replace('/', "~1"));
        }
        rest = &rest[name_end..];
        while let Some(close) = rest.find(']') {
            out.push('/');
            out.push_str(&rest[1..close]);
            rest = &rest[close + 1..];
        }
    }
    out
}

/// The image options `render` and `bench` share: at least 1x1, at most 2^28 pixels, spp a
/// positive perfect square (SEMANTICS.md section 10).
pub fn check_image_args(width: u32, height: u32, spp: u32) -> Result<()> {
    if width == 0 || height == 0 {
        bail!("--width/--height: image size {width}x{height} must be at least 1x1");
    }
    if (width as u64) * (height as u64) > nerf_asset::MAX_FRAME_PIXELS {
        bail!("--width/--height: {width}x{height} is more than 2^28 pixels");
    }
    let n = (spp as f64).sqrt().round() as u32;
    if spp == 0 || n * n != spp {
        bail!("--spp: {spp} is not a perfect square (1, 4, 9, 16, ...)");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pointers_follow_rfc_6901() {
        assert_eq!(
            json_pointer("nodes[0].extensions.ADOBE_nerf_asset.hash_grid"),
            "/nodes/0/extensions/ADOBE_nerf_asset/hash_grid"
        );
        assert_eq!(json_pointer("a[1][2].b/c"), "/a/1/2/b~1c");
        assert_eq!(json_pointer(""), "");
    }
}
