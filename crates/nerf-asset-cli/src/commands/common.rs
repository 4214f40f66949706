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
