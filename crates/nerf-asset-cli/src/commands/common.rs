//! Helpers shared by the commands: loading an asset, picking a node, reading conventions.

use std::path::Path;

use anyhow::{bail, Context, Result};
use nerf_asset_format::{AssetNode, Document, Limits, Loaded};

/// Loads a file with the default limits; the error is one line naming the file and field.
pub fn load(path: &Path) -> Result<Loaded> {
    if path.is_dir() {
        bail!(
            "{}: is a directory, expected a .gltf or .glb file",
            path.display()
        );
    }
    let loaded = Document::from_path(path, &Limits::default())?;
    if loaded.document.nodes.is_empty() {
        bail!(
            "{}: no node carries the {} extension",
            path.display(),
            nerf_asset_format::EXTENSION_NAME
        );
    }
    Ok(loaded)
}

/// Prints the load's warnings on stderr, one line each.
/// Loads `path`, prints its warnings on stderr and returns the document: the prelude every
/// command that works on one asset shares.
pub fn load_document(path: &Path) -> Result<Document> {
    let loaded = load(path)?;
    print_warnings(path, &loaded);
    Ok(loaded.document)
}

pub fn print_warnings(path: &Path, loaded: &Loaded) {
    for p in loaded.report.warnings() {
        eprintln!("warning: {}: {p}", path.display());
    }
}

/// The extension node with glTF node index `node`, or the first one.
pub fn select_node<'a>(
    path: &Path,
    doc: &'a Document,
    node: Option<usize>,
) -> Result<&'a AssetNode> {
    match node {
        None => doc
            .nodes
            .first()
            .with_context(|| format!("{}: no extension node", path.display())),
        Some(i) => doc
            .nodes
            .iter()
            .find(|n| n.node_index == i)
            .with_context(|| {
                let have: Vec<String> =
                    doc.nodes.iter().map(|n| n.node_index.to_string()).collect();
                format!(
                    "{}: --node {i}: node {i} does not carry the extension (extension nodes: {})",
                    path.display(),
                    have.join(", ")
                )
            }),
    }
}

/// The position in `doc.nodes` of the extension node with glTF node index `node` (default: 0).
pub fn node_position(path: &Path, doc: &Document, node: Option<usize>) -> Result<usize> {
    let n = select_node(path, doc, node)?;
    Ok(doc
        .nodes
        .iter()
        .position(|m| m.node_index == n.node_index)
        .unwrap_or(0))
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
    if (width as u64) * (height as u64) > 1 << 28 {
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
