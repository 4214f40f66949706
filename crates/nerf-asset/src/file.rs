//! Opening an asset file: the document, its warnings, and picking a node.

use std::path::{Path, PathBuf};

use nerf_asset_format::{Asset, AssetNode, Document, Limits, LoadTimings, Problem, Report};

use crate::Error;

/// A loaded `.gltf` / `.glb` file with at least one `ADOBE_nerf_asset` node.
#[derive(Debug, Clone)]
pub struct AssetFile {
    pub path: PathBuf,
    pub document: Document,
    /// Every problem validation found that did not stop the load (warnings, infos).
    pub report: Report,
    /// Where the load's time went.
    pub timings: LoadTimings,
}

/// Opens `path` with the default [`Limits`]; see [`AssetFile::open`].
pub fn open(path: impl AsRef<Path>) -> Result<AssetFile, Error> {
    AssetFile::open(path)
}

impl AssetFile {
    /// Reads and validates `path` with the default [`Limits`]. Errors name the file (and for
    /// an invalid file, every problem's JSON path).
    pub fn open(path: impl AsRef<Path>) -> Result<AssetFile, Error> {
        AssetFile::open_with_limits(path, &Limits::default())
    }

    pub fn open_with_limits(path: impl AsRef<Path>, limits: &Limits) -> Result<AssetFile, Error> {
        let path = path.as_ref();
        if path.is_dir() {
            return Err(Error::File {
                path: path.to_path_buf(),
                message: "is a directory, expected a .gltf or .glb file".into(),
            });
        }
        let loaded = Document::from_path(path, limits)?;
        if loaded.document.nodes.is_empty() {
            return Err(Error::File {
                path: path.to_path_buf(),
                message: format!(
                    "no node carries the {} extension",
                    nerf_asset_format::EXTENSION_NAME
                ),
            });
        }
        Ok(AssetFile {
            path: path.to_path_buf(),
            document: loaded.document,
            report: loaded.report,
            timings: loaded.timings,
        })
    }

    /// The load's warnings, in report order.
    pub fn warnings(&self) -> impl Iterator<Item = &Problem> {
        self.report.warnings()
    }

    /// The first extension node's asset.
    pub fn asset(&self) -> &Asset {
        &self.document.nodes[0].asset
    }

    /// The extension node with glTF node index `node`, or the first one.
    pub fn node(&self, node: Option<usize>) -> Result<&AssetNode, Error> {
        let nodes = &self.document.nodes;
        match node {
            None => Ok(&nodes[0]),
            Some(i) => nodes.iter().find(|n| n.node_index == i).ok_or_else(|| {
                let have: Vec<String> = nodes.iter().map(|n| n.node_index.to_string()).collect();
                Error::File {
                    path: self.path.clone(),
                    message: format!(
                        "--node {i}: node {i} does not carry the extension (extension nodes: {})",
                        have.join(", ")
                    ),
                }
            }),
        }
    }

    /// The extension node [`AssetFile::node`] names, taken out of the file (whose asset can
    /// then move into a scene: [`crate::Engine::prepare_owned`]).
    pub fn into_node(mut self, node: Option<usize>) -> Result<AssetNode, Error> {
        let at = self.node_position(node)?;
        Ok(self.document.nodes.swap_remove(at))
    }

    /// The position in `document.nodes` of [`AssetFile::node`].
    pub fn node_position(&self, node: Option<usize>) -> Result<usize, Error> {
        let n = self.node(node)?.node_index;
        Ok(self
            .document
            .nodes
            .iter()
            .position(|m| m.node_index == n)
            .unwrap_or(0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shipped fixture with a second extension node (glTF node 2, another threshold).
    fn two_nodes() -> AssetFile {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/valid/sphere.gltf");
        let mut file = AssetFile::open(path).expect("the shipped sphere fixture");
        let mut second = file.document.nodes[0].clone();
        second.node_index = 2;
        second.asset.sigma_threshold = file.asset().sigma_threshold * 2.0;
        file.document.nodes.push(second);
        file
    }

    #[test]
    fn into_node_takes_the_node_asked_for() {
        let s = two_nodes().asset().sigma_threshold;
        let first = two_nodes().into_node(None).unwrap();
        assert_eq!((first.node_index, first.asset.sigma_threshold), (0, s));
        let second = two_nodes().into_node(Some(2)).unwrap();
        assert_eq!(
            (second.node_index, second.asset.sigma_threshold),
            (2, 2.0 * s)
        );
        let e = two_nodes().into_node(Some(1)).unwrap_err().to_string();
        assert!(e.contains("--node 1") && e.contains("0, 2"), "{e}");
    }
}
