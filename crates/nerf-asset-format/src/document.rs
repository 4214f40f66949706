//! A glTF file's extension nodes plus the rest of its JSON, kept for writing.

use crate::asset::Asset;
use crate::error::FormatError;
use crate::limits::Limits;
use crate::problem::Report;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

/// Every `ADOBE_nerf_asset` node of one glTF file, in node order.
#[derive(Debug, Clone, PartialEq)]
pub struct Document {
    pub nodes: Vec<AssetNode>,
    /// `asset.generator` as read (the writer writes its own).
    pub generator: Option<String>,
    /// `asset.version` as read.
    pub gltf_version: String,
    /// The glTF JSON minus the extension payloads (their slots hold `null`), written back
    /// around the re-encoded extension objects.
    pub(crate) json: Value,
    /// A GLB BIN chunk, kept when the source had one (this extension never uses it).
    pub(crate) bin: Option<Vec<u8>>,
}

/// One node carrying the extension.
#[derive(Debug, Clone, PartialEq)]
pub struct AssetNode {
    /// Index into the file's `nodes` array.
    pub node_index: usize,
    pub name: Option<String>,
    pub transform: NodeTransform,
    pub asset: Asset,
}

/// A node's local transform as stored: `matrix`, or any of translation / rotation / scale.
/// Absent components are `None` (identity); the writer writes back exactly those present.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodeTransform {
    /// Column-major 4x4.
    pub matrix: Option<[f32; 16]>,
    pub translation: Option<[f32; 3]>,
    /// Unit quaternion `[x, y, z, w]`.
    pub rotation: Option<[f32; 4]>,
    pub scale: Option<[f32; 3]>,
}

impl NodeTransform {
    /// The local matrix, column-major: `matrix` if present, else `T * R * S` (glTF 2.0).
    pub fn matrix(&self) -> [f32; 16] {
        if let Some(m) = self.matrix {
            return m;
        }
        let [tx, ty, tz] = self.translation.unwrap_or([0.0; 3]);
        let [x, y, z, w] = self.rotation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
        let [sx, sy, sz] = self.scale.unwrap_or([1.0; 3]);
        // Rotation matrix of a unit quaternion, columns scaled by S.
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y + z * w),
                2.0 * (x * z - y * w),
            ],
            [
                2.0 * (x * y - z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z + x * w),
            ],
            [
                2.0 * (x * z + y * w),
                2.0 * (y * z - x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        let s = [sx, sy, sz];
        let mut m = [0.0f32; 16];
        for c in 0..3 {
            for row in 0..3 {
                m[c * 4 + row] = r[c][row] * s[c];
            }
        }
        m[12] = tx;
        m[13] = ty;
        m[14] = tz;
        m[15] = 1.0;
        m
    }

    /// Whether no transform component is stored.
    pub fn is_empty(&self) -> bool {
        *self == NodeTransform::default()
    }
}

/// Wall-clock time of each load phase.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoadTimings {
    /// Container split, JSON parse, glTF validation.
    pub parse: Duration,
    /// Shapes, limits, base64 and inflation of every payload.
    pub decode: Duration,
    /// Value ranges and cross-field rules.
    pub validate: Duration,
}

impl LoadTimings {
    pub fn total(&self) -> Duration {
        self.parse + self.decode + self.validate
    }
}

/// A successfully loaded document with the warnings and infos found on the way.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub document: Document,
    pub report: Report,
    pub timings: LoadTimings,
}

impl Document {
    /// Reads a `.gltf` or `.glb` from memory (the container is detected from the bytes).
    pub fn from_slice(bytes: &[u8], limits: &Limits) -> Result<Loaded, FormatError> {
        let (doc, report, timings) = crate::read::load(bytes, limits, None);
        finish(doc, report, timings)
    }

    /// Reads a file; errors name it. The file's bytes are dropped once the JSON is parsed.
    pub fn from_path(path: impl AsRef<Path>, limits: &Limits) -> Result<Loaded, FormatError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| FormatError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let (doc, report, timings) = crate::read::load_owned(bytes, limits, glb_hint(path));
        finish(doc, report, timings).map_err(|e| e.with_file(path.to_path_buf()))
    }
}

/// `Some(true)` for `.glb`, `Some(false)` for `.gltf`, used only to word errors.
pub(crate) fn glb_hint(path: &Path) -> Option<bool> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "glb" => Some(true),
        "gltf" => Some(false),
        _ => None,
    }
}

fn finish(
    doc: Option<Document>,
    report: Report,
    timings: LoadTimings,
) -> Result<Loaded, FormatError> {
    match doc {
        Some(document) if !report.has_errors() => Ok(Loaded {
            document,
            report,
            timings,
        }),
        _ => Err(FormatError::from_report(report)),
    }
}

/// Reads and validates bytes, collecting every problem (it does not stop at the first).
pub fn validate_slice(bytes: &[u8], limits: &Limits) -> (Report, LoadTimings) {
    let (_, report, timings) = crate::read::load(bytes, limits, None);
    (report, timings)
}

/// Validates a file; like [`validate_slice`], reading the file first.
pub fn validate_path(
    path: impl AsRef<Path>,
    limits: &Limits,
) -> Result<(Report, LoadTimings), FormatError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| FormatError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let (_, report, timings) = crate::read::load_owned(bytes, limits, glb_hint(path));
    Ok((report, timings))
}
