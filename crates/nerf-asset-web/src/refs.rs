//! The external resources an asset's glTF JSON references (`buffers[].uri`, `images[].uri`):
//! the only files besides the assets themselves that the server hands out.

use std::io::Read;
use std::path::Path;

use percent_encoding::percent_decode_str;

/// Largest JSON read to find references (a `.gltf` over this, or a `.glb` JSON chunk over
/// it, references nothing as far as the server is concerned).
pub const MAX_JSON_BYTES: u64 = 64 << 20;

/// The relative paths (to the served root, `/`-separated, normalised) of the resources the
/// asset at `rel` references by relative URI and that stay inside the root. Data URIs,
/// absolute URIs and paths, and URIs that climb out of the root are left out.
pub fn referenced(path: &Path, rel: &str) -> Vec<String> {
    let Some(json) = read_json(path) else {
        return Vec::new();
    };
    let Ok(doc) = serde_json::from_slice::<serde_json::Value>(&json) else {
        return Vec::new();
    };
    let base: Vec<&str> = match rel.rsplit_once('/') {
        Some((dir, _)) => dir.split('/').collect(),
        None => Vec::new(),
    };
    let mut out = Vec::new();
    for key in ["buffers", "images"] {
        let Some(items) = doc.get(key).and_then(|v| v.as_array()) else {
            continue;
        };
        for uri in items
            .iter()
            .filter_map(|i| i.get("uri").and_then(|u| u.as_str()))
        {
            if let Some(p) = relative_target(&base, uri) {
                out.push(p);
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

/// `uri` resolved against the directory `base` (components), when it is a relative
/// reference to a path inside the root.
fn relative_target(base: &[&str], uri: &str) -> Option<String> {
    // A scheme (`data:`, `http:`) before any `/`, a network path, a query or a fragment:
    // not a plain file reference.
    let first = uri.split('/').next().unwrap_or("");
    if uri.is_empty() || first.contains(':') || uri.starts_with('/') || uri.contains(['?', '#']) {
        return None;
    }
    let decoded = percent_decode_str(uri).decode_utf8().ok()?;
    let mut parts: Vec<&str> = base.to_vec();
    for c in decoded.split('/') {
        match c {
            "" | "." => {}
            ".." => {
                parts.pop()?;
            }
            c => parts.push(c),
        }
    }
    (!parts.is_empty()).then(|| parts.join("/"))
}

/// The JSON of a `.gltf` (the file) or a `.glb` (its first chunk), bounded.
fn read_json(path: &Path) -> Option<Vec<u8>> {
    let mut f = std::fs::File::open(path).ok()?;
    let mut head = [0u8; 20];
    let is_glb = f.read_exact(&mut head).is_ok() && &head[..4] == b"glTF";
    if !is_glb {
        // Not a GLB: the whole file is the JSON.
        let mut f = std::fs::File::open(path).ok()?;
        if f.metadata().ok()?.len() > MAX_JSON_BYTES {
            return None;
        }
        let mut json = Vec::new();
        f.read_to_end(&mut json).ok()?;
        return Some(json);
    }
    // The GLB header is 12 bytes, then the JSON chunk's length and type ("JSON"). Only that
    // chunk is read, never the binary one, so a large .glb costs its JSON, not its size.
    let len = u32::from_le_bytes([head[12], head[13], head[14], head[15]]) as u64;
    if &head[16..20] != b"JSON" || len > MAX_JSON_BYTES {
        return None;
    }
    let mut json = Vec::new();
    f.take(len).read_to_end(&mut json).ok()?;
    (json.len() as u64 == len).then_some(json)
}

#[cfg(test)]
mod tests {
    use super::relative_target;

    #[test]
    fn targets() {
        let base = ["a", "b"];
        assert_eq!(
            relative_target(&base, "x.bin").as_deref(),
            Some("a/b/x.bin")
        );
        assert_eq!(
            relative_target(&base, "../c/x%20y.png").as_deref(),
            Some("a/c/x y.png")
        );
        assert_eq!(
            relative_target(&base, "../../x.bin").as_deref(),
            Some("x.bin")
        );
        assert_eq!(relative_target(&base, "../../../x.bin"), None);
        assert_eq!(
            relative_target(&base, "data:application/octet-stream;base64,AA=="),
            None
        );
        assert_eq!(relative_target(&base, "http://h/x.bin"), None);
        assert_eq!(relative_target(&base, "/etc/passwd"), None);
        assert_eq!(relative_target(&base, "x.bin?v=1"), None);
        assert_eq!(relative_target(&[], "x.bin").as_deref(), Some("x.bin"));
    }
}
