//! Validation problems: a JSON path, a stable code, a severity and a message with the numbers.

use serde::{Serialize, Serializer};
use std::fmt;

/// How bad a problem is. `Error` makes a file unloadable; the others are advice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
    Info,
}

impl Severity {
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Info => "info",
        }
    }
}

impl fmt::Display for Severity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

macro_rules! codes {
    ($($(#[doc = $doc:literal])* $variant:ident = $text:literal, $sev:ident;)*) => {
        /// The kind of a problem. Each has a stable string code (`MISSING_KEY`, ...) used in
        /// JSON reports and fixture manifests; new kinds may be added.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[non_exhaustive]
        pub enum Code {
            $($(#[doc = $doc])* $variant,)*
        }

        impl Code {
            /// Every code, in declaration order.
            pub const ALL: &'static [Code] = &[$(Code::$variant,)*];

            /// The stable string code.
            pub fn as_str(self) -> &'static str {
                match self { $(Code::$variant => $text,)* }
            }

            /// The severity a problem of this kind has.
            pub fn severity(self) -> Severity {
                match self { $(Code::$variant => Severity::$sev,)* }
            }

            /// The code for a stable string, if any.
            pub fn from_str_code(s: &str) -> Option<Code> {
                match s { $($text => Some(Code::$variant),)* _ => None }
            }
        }
    };
}

codes! {
    /// The file is empty.
    EmptyFile = "EMPTY_FILE", Error;
    /// The file (or the GLB JSON chunk) is not valid JSON, or not a JSON object.
    BadJson = "BAD_JSON", Error;
    /// A GLB header or chunk is malformed (magic, version, lengths, alignment, chunk order).
    BadGlb = "BAD_GLB", Error;
    /// The glTF document itself is invalid (reported by the `gltf` crate's validator).
    GltfInvalid = "GLTF_INVALID", Error;
    /// No node carries the `ADOBE_nerf_asset` extension.
    NoExtensionNode = "NO_EXTENSION_NODE", Error;
    /// The extension is not listed in `extensionsUsed` / `extensionsRequired`.
    ExtensionNotDeclared = "EXTENSION_NOT_DECLARED", Warning;
    /// A required key is absent.
    MissingKey = "MISSING_KEY", Error;
    /// A value has the wrong JSON type (a string where an array is needed, 2.5 as an integer, ...).
    WrongType = "WRONG_TYPE", Error;
    /// A payload is not standard, padded base64.
    BadBase64 = "BAD_BASE64", Error;
    /// A payload looks compressed but does not inflate cleanly to the expected size.
    BadCompression = "BAD_COMPRESSION", Error;
    /// Lengths disagree: a payload with its `*_shape`, `hash_grid_res` with the levels, a
    /// vector with its expected length.
    ShapeMismatch = "SHAPE_MISMATCH", Error;
    /// A shape exceeds the reader's [`crate::Limits`].
    LimitExceeded = "LIMIT_EXCEEDED", Error;
    /// NaN or infinity in a tensor or scalar.
    NonFinite = "NON_FINITE", Error;
    /// A value outside its allowed range (sigma_threshold <= 0, layer count 0, ...).
    OutOfRange = "OUT_OF_RANGE", Error;
    /// MLP layer sizes do not chain (n_in of a layer != n_out of the one before, first
    /// spatial n_in != levels x features, first vdep n_in != (spatial out - 4) + 6 x freq).
    MlpChain = "MLP_CHAIN", Error;
    /// An MLP layer size is not a multiple of 4.
    NotMultipleOf4 = "NOT_MULTIPLE_OF_4", Error;
    /// A mesh face index is outside `[0, vertex count)`.
    MeshIndex = "MESH_INDEX", Error;
    /// A `*_minmax` has min > max.
    MinmaxOrder = "MINMAX_ORDER", Error;
    /// `bbox_max_xzy` is not greater than `bbox_min_xzy` on some axis.
    BboxOrder = "BBOX_ORDER", Error;
    /// A default camera value lies outside its `*_minmax` range.
    DefaultOutsideRange = "DEFAULT_OUTSIDE_RANGE", Warning;
    /// MLP layer keys beyond the layer count in force (kept verbatim, not used).
    ExtraLayer = "EXTRA_LAYER", Warning;
    /// A key this reader does not know (kept verbatim and written back).
    UnknownKey = "UNKNOWN_KEY", Info;
}

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for Code {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// One problem found in a file or an in-memory asset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Problem {
    /// Where: `nodes[0].extensions.ADOBE_nerf_asset.spatial_mlp_l0_weight`; empty for the
    /// file as a whole.
    pub path: String,
    pub code: Code,
    pub severity: Severity,
    /// Lower-case, with the numbers: `length 700, expected 768 = 32 x 24`.
    pub message: String,
}

impl Problem {
    /// A problem with its code's severity.
    pub fn new(path: impl Into<String>, code: Code, message: impl Into<String>) -> Self {
        Problem {
            path: path.into(),
            code,
            severity: code.severity(),
            message: message.into(),
        }
    }

    /// [`Problem::path`] as an RFC 6901 JSON pointer: `nodes[0].extensions.X.y` is
    /// `/nodes/0/extensions/X/y` (the form the Khronos validator prints); `~` and `/` in a
    /// name are escaped as `~0` and `~1`; the file as a whole is `""`.
    pub fn pointer(&self) -> String {
        json_pointer(&self.path)
    }
}

/// A dotted path with `[index]` parts (`nodes[0].extensions.X.y`) as an RFC 6901 JSON
/// pointer (`/nodes/0/extensions/X/y`); see [`Problem::pointer`].
pub fn json_pointer(path: &str) -> String {
    let mut out = String::new();
    for part in path.split('.') {
        let name_end = part.find('[').unwrap_or(part.len());
        let (name, mut rest) = part.split_at(name_end);
        if !name.is_empty() {
            out.push('/');
            out.push_str(&name.replace('~', "~0").replace('/', "~1"));
        }
        while let Some(close) = rest.find(']') {
            out.push('/');
            out.push_str(&rest[1..close]);
            rest = &rest[close + 1..];
        }
    }
    out
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = if self.path.is_empty() {
            "file"
        } else {
            &self.path
        };
        write!(f, "{path}: {} [{}]", self.message, self.code)
    }
}

/// Every problem found, in discovery order.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Report {
    pub problems: Vec<Problem>,
}

impl Report {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn push(&mut self, p: Problem) {
        self.problems.push(p);
    }
    /// Adds a problem with its code's default severity.
    pub fn add(&mut self, path: impl Into<String>, code: Code, message: impl Into<String>) {
        self.push(Problem::new(path, code, message));
    }
    pub fn extend(&mut self, other: Report) {
        self.problems.extend(other.problems);
    }
    pub fn has_errors(&self) -> bool {
        self.problems.iter().any(|p| p.severity == Severity::Error)
    }
    pub fn errors(&self) -> impl Iterator<Item = &Problem> {
        self.with_severity(Severity::Error)
    }
    pub fn warnings(&self) -> impl Iterator<Item = &Problem> {
        self.with_severity(Severity::Warning)
    }
    pub fn infos(&self) -> impl Iterator<Item = &Problem> {
        self.with_severity(Severity::Info)
    }
    pub fn with_severity(&self, s: Severity) -> impl Iterator<Item = &Problem> {
        self.problems.iter().filter(move |p| p.severity == s)
    }
    /// Whether a problem with this code is reported at exactly this path.
    pub fn contains(&self, code: Code, path: &str) -> bool {
        self.problems
            .iter()
            .any(|p| p.code == code && p.path == path)
    }
    pub fn is_empty(&self) -> bool {
        self.problems.is_empty()
    }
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
        assert_eq!(json_pointer("x~y[3]"), "/x~0y/3");
        assert_eq!(json_pointer(""), "");
        let p = Problem::new("buffers[2].uri", Code::BadBase64, "not base64");
        assert_eq!(p.pointer(), "/buffers/2/uri");
    }
}
