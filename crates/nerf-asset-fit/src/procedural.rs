//! A small deterministic textured mesh made in code, for CI tests and the committed fitted
//! fixture: a UV sphere with a checker texture and an equator stripe, written as `.glb` (one
//! file, texture embedded) or `.obj` + `.mtl` + `.png`. Same bytes on every run.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use serde_json::json;

/// A textured triangle mesh in glTF's frame (Y-up), ready to be written.
#[derive(Debug, Clone, PartialEq)]
pub struct ProceduralMesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    /// glTF texture coordinates (`v` down the image).
    pub uvs: Vec<[f32; 2]>,
    pub indices: Vec<u32>,
    pub texture: image::RgbaImage,
    pub metallic: f32,
    pub roughness: f32,
}

/// The checker's two colours and the stripe's, sRGB-encoded 8-bit.
pub const CHECKER_A: [u8; 3] = [230, 120, 40];
pub const CHECKER_B: [u8; 3] = [40, 90, 200];
pub const STRIPE: [u8; 3] = [245, 245, 235];

/// A sphere of `radius` at the origin, `rings` x `segments` quads (the poles as triangles),
/// with a 64 x 32 texture: an 8 x 4 checker and a white stripe along the equator.
pub fn checker_sphere(radius: f32, rings: u32, segments: u32) -> ProceduralMesh {
    let rings = rings.max(2);
    let segments = segments.max(3);
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    for r in 0..=rings {
        let v = r as f32 / rings as f32;
        let theta = v * std::f32::consts::PI;
        for s in 0..=segments {
            let u = s as f32 / segments as f32;
            let phi = u * std::f32::consts::TAU;
            // Y-up: the poles on the Y axis.
            let n = [
                theta.sin() * phi.cos(),
                theta.cos(),
                -theta.sin() * phi.sin(),
            ];
            positions.push([n[0] * radius, n[1] * radius, n[2] * radius]);
            normals.push(n);
            uvs.push([u, v]);
        }
    }
    let row = segments + 1;
    let mut indices = Vec::new();
    for r in 0..rings {
        for s in 0..segments {
            let (a, b) = (r * row + s, r * row + s + 1);
            let (c, d) = ((r + 1) * row + s, (r + 1) * row + s + 1);
            // Counter-clockwise seen from outside.
            if r > 0 {
                indices.extend([a, c, b]);
            }
            if r + 1 < rings {
                indices.extend([b, c, d]);
            }
        }
    }
    let texture = image::RgbaImage::from_fn(64, 32, |x, y| {
        let c = if (15..=16).contains(&y) {
            STRIPE
        } else if ((x / 8) + (y / 8)) % 2 == 0 {
            CHECKER_A
        } else {
            CHECKER_B
        };
        image::Rgba([c[0], c[1], c[2], 255])
    });
    ProceduralMesh {
        positions,
        normals,
        uvs,
        indices,
        texture,
        metallic: 0.0,
        roughness: 0.5,
    }
}

impl ProceduralMesh {
    /// The texture as PNG bytes.
    pub fn texture_png(&self) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        // Encoding an in-memory RGBA8 image cannot fail.
        self.texture
            .write_to(&mut out, image::ImageFormat::Png)
            .expect("PNG encoding of an in-memory image");
        out.into_inner()
    }

    /// The glTF JSON and its binary buffer (positions, normals, UVs, indices, the PNG), kept
    /// apart so tests can alter either before [`glb_bytes`] joins them.
    pub fn gltf_parts(&self) -> (serde_json::Value, Vec<u8>) {
        let mut bin = Vec::new();
        let mut views = Vec::new();
        let mut push = |bytes: &[u8], target: Option<u32>| {
            while !bin.len().is_multiple_of(4) {
                bin.push(0);
            }
            let mut v = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()});
            if let Some(t) = target {
                v["target"] = json!(t);
            }
            bin.extend_from_slice(bytes);
            views.push(v);
        };
        let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        push(&f32s(self.positions.as_flattened()), Some(34962));
        push(&f32s(self.normals.as_flattened()), Some(34962));
        push(&f32s(self.uvs.as_flattened()), Some(34962));
        let idx: Vec<u8> = self.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        push(&idx, Some(34963));
        push(&self.texture_png(), None);
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &self.positions {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let n = self.positions.len();
        let json = json!({
            "asset": {"version": "2.0", "generator": "nerf-asset-fit procedural"},
            "scene": 0,
            "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "name": "checker_sphere"}],
            "meshes": [{"primitives": [{
                "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                "indices": 3, "material": 0, "mode": 4
            }]}],
            "materials": [{"pbrMetallicRoughness": {
                "baseColorTexture": {"index": 0},
                "metallicFactor": self.metallic, "roughnessFactor": self.roughness
            }}],
            "textures": [{"sampler": 0, "source": 0}],
            "samplers": [{"magFilter": 9729, "minFilter": 9729, "wrapS": 10497, "wrapT": 10497}],
            "images": [{"bufferView": 4, "mimeType": "image/png"}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": lo, "max": hi},
                {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
                {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
                {"bufferView": 3, "componentType": 5125, "count": self.indices.len(), "type": "SCALAR"}
            ],
            "bufferViews": views,
            "buffers": [{"byteLength": bin.len()}]
        });
        (json, bin)
    }

    /// The mesh as one GLB file.
    pub fn to_glb(&self) -> Vec<u8> {
        let (json, bin) = self.gltf_parts();
        glb_bytes(&json, &bin)
    }

    /// Writes `DIR/STEM.obj`, `STEM.mtl` and `STEM.png`; returns the OBJ's path.
    pub fn write_obj(&self, dir: &Path, stem: &str) -> std::io::Result<PathBuf> {
        use std::fmt::Write as _;
        let mut obj = format!("# nerf-asset-fit procedural\nmtllib {stem}.mtl\no {stem}\n");
        for p in &self.positions {
            let _ = writeln!(obj, "v {} {} {}", p[0], p[1], p[2]);
        }
        for t in &self.uvs {
            // OBJ's v runs up the image.
            let _ = writeln!(obj, "vt {} {}", t[0], 1.0 - t[1]);
        }
        for n in &self.normals {
            let _ = writeln!(obj, "vn {} {} {}", n[0], n[1], n[2]);
        }
        obj.push_str("usemtl checker\n");
        for f in self.indices.chunks_exact(3) {
            let [a, b, c] = [f[0] + 1, f[1] + 1, f[2] + 1];
            let _ = writeln!(obj, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}");
        }
        let mtl = format!("newmtl checker\nKd 0.8 0.8 0.8\nmap_Kd {stem}.png\n");
        std::fs::write(dir.join(format!("{stem}.png")), self.texture_png())?;
        std::fs::write(dir.join(format!("{stem}.mtl")), mtl)?;
        let path = dir.join(format!("{stem}.obj"));
        std::fs::write(&path, obj)?;
        Ok(path)
    }
}

/// A GLB container of a JSON chunk (space-padded) and, when not empty, a BIN chunk.
pub fn glb_bytes(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).expect("serializing a JSON value");
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    if !b.is_empty() {
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&b);
    }
    out
}
