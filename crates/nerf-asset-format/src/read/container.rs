//! The container: GLB header and chunks or plain glTF JSON, the JSON root, and the `gltf`
//! crate's validation of everything but the extension.

use crate::asset::EXTENSION_NAME;
use crate::fields::type_name;
use crate::payload;
use crate::problem::{Code, Report};
use serde::Deserialize;
use serde_json::Value;

/// Output of the parse phase: the JSON root and what came with it.
pub(super) struct Parsed {
    pub(super) root: Value,
    pub(super) bin: Option<Vec<u8>>,
}

pub(super) fn parse(bytes: &[u8], glb_hint: Option<bool>, report: &mut Report) -> Option<Parsed> {
    if bytes.is_empty() {
        report.add("", Code::EmptyFile, "file is empty");
        return None;
    }
    let (json, bin): (&[u8], Option<Vec<u8>>) = if bytes.starts_with(b"glTF") {
        let glb = split_glb(bytes, report)?;
        (glb.0, glb.1.map(<[u8]>::to_vec))
    } else {
        let looks_binary = bytes.len() >= 20 && &bytes[16..20] == b"JSON";
        if glb_hint == Some(true) || looks_binary {
            let magic = String::from_utf8_lossy(&bytes[..bytes.len().min(4)]).into_owned();
            report.add(
                "",
                Code::BadGlb,
                format!("bad glb magic {magic:?}, expected \"glTF\""),
            );
            return None;
        }
        (bytes, None)
    };
    let root: Value = match serde_json::from_slice(json) {
        Ok(v) => v,
        Err(e) => {
            report.add("", Code::BadJson, format!("not valid json: {e}"));
            return None;
        }
    };
    if !root.is_object() {
        report.add(
            "",
            Code::BadJson,
            format!(
                "top level is a json {}, expected an object",
                type_name(&root)
            ),
        );
        return None;
    }
    Some(Parsed { root, bin })
}

/// GLB header and chunks through the `gltf` crate, after the checks SEMANTICS.md section 1
/// adds (header length = file size, 4-aligned chunks); the crate would not catch a short
/// header length without underflowing.
fn split_glb<'a>(bytes: &'a [u8], report: &mut Report) -> Option<(&'a [u8], Option<&'a [u8]>)> {
    if bytes.len() < 20 {
        report.add(
            "",
            Code::BadGlb,
            format!(
                "file is {} bytes, too short for a glb header and json chunk",
                bytes.len()
            ),
        );
        return None;
    }
    let word = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let (version, length) = (word(4), word(8));
    if version != 2 {
        report.add(
            "",
            Code::BadGlb,
            format!("glb version {version}, expected 2"),
        );
        return None;
    }
    if length as usize != bytes.len() {
        report.add(
            "",
            Code::BadGlb,
            format!(
                "glb header length {length}, but the file is {} bytes",
                bytes.len()
            ),
        );
        return None;
    }
    let glb = match gltf::binary::Glb::from_slice(bytes) {
        Ok(g) => g,
        Err(e) => {
            report.add(
                "",
                Code::BadGlb,
                format!("malformed glb: {}", payload::lower(&e.to_string())),
            );
            return None;
        }
    };
    let (json, bin) = match (glb.json, glb.bin) {
        (std::borrow::Cow::Borrowed(j), b) => (
            j,
            b.map(|b| match b {
                std::borrow::Cow::Borrowed(b) => b,
                // from_slice only borrows.
                std::borrow::Cow::Owned(_) => &[][..],
            }),
        ),
        _ => {
            report.add("", Code::BadGlb, "malformed glb json chunk");
            return None;
        }
    };
    if json.len() % 4 != 0 || bin.is_some_and(|b| b.len() % 4 != 0) {
        report.add("", Code::BadGlb, "glb chunk length is not a multiple of 4");
        return None;
    }
    Some((json, bin))
}

/// glTF validation by the `gltf` crate, dropping only its complaint that our extension is
/// an unsupported required extension.
pub(super) fn validate_gltf(root: &Value, report: &mut Report) -> Option<gltf::json::Root> {
    use gltf::json::validation::Validate;
    let typed = match gltf::json::Root::deserialize(root) {
        Ok(r) => r,
        Err(e) => {
            report.add(
                "",
                Code::GltfInvalid,
                format!("invalid gltf: {}", payload::lower(&e.to_string())),
            );
            return None;
        }
    };
    let mut found = Vec::new();
    typed.validate(&typed, gltf::json::Path::new, &mut |path, err| {
        found.push((path().to_string(), err));
    });
    for (path, err) in found {
        if err == gltf::json::validation::Error::Unsupported && path.contains(EXTENSION_NAME) {
            continue;
        }
        let msg = match err {
            gltf::json::validation::Error::Unsupported => {
                "required extension is not supported".to_string()
            }
            e => format!("invalid gltf: {e}").to_lowercase(),
        };
        report.add(path, Code::GltfInvalid, msg);
    }
    Some(typed)
}
