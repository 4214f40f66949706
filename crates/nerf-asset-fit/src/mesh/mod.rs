//! Textured triangle meshes read from glTF/GLB and OBJ + MTL, in the asset frame.
//!
//! The asset frame is the mesh's world frame mapped as SEMANTICS.md section 2 maps glTF to the
//! asset: glTF is Y-up, the asset Z-up, so a world point `(x, y, z)` becomes `(x, -z, y)` (the
//! frame Blender has after importing the file). OBJ files carry no frame; they are read as
//! Y-up like glTF (what Blender's importer and most exporters assume), so the same mapping applies.
//!
//! Colours follow glTF: `baseColorFactor` and `COLOR_0` are linear, textures sRGB-encoded (decoded
//! to linear on load and filtered in linear). The base colour of a surface point is
//! `factor x texture x COLOR_0` (RGBA); [`crate::oracle`] encodes it back for display.

mod gltf_in;
mod obj_in;
mod texture;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3, Vec4};

pub use texture::{linear_to_srgb, srgb_to_linear, Filter, Texture, Wrap};

/// A mesh's error: one line naming the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not a mesh this reader understands (bad JSON, bad GLB, bad OBJ).
    #[error("{path}: {message}")]
    Malformed { path: PathBuf, message: String },
    #[error("{path}: requires the extension {extension}{why}, which this reader does not support")]
    UnsupportedExtension {
        path: PathBuf,
        extension: String,
        why: &'static str,
    },
    #[error("{path}: no triangles in the default scene (points and lines are not surfaces)")]
    NoTriangles { path: PathBuf },
    #[error("{path}: {what} is not finite (NaN or infinity)")]
    NonFinite { path: PathBuf, what: String },
    #[error("{path}: texture {texture}: {message}")]
    Texture {
        path: PathBuf,
        texture: String,
        message: String,
    },
    #[error("{path}: unsupported file type (expected .glb, .gltf or .obj)")]
    UnknownType { path: PathBuf },
}

/// How a material's alpha is used (glTF `alphaMode`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlphaMode {
    /// Alpha ignored.
    Opaque,
    /// The surface exists where alpha >= cutoff.
    Mask(f32),
    /// Treated as opaque: a distilled asset has no partial surfaces (documented limitation).
    Blend,
}

/// A material: glTF's metallic-roughness model, what the fit needs of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Linear RGBA `baseColorFactor`.
    pub base_colour: Vec4,
    /// Index into [`Mesh::textures`] of `baseColorTexture`.
    pub texture: Option<usize>,
    /// Which UV set (`TEXCOORD_n`) the texture reads; only 0 and 1 are kept.
    pub tex_coord: usize,
    pub alpha: AlphaMode,
    pub metallic: f32,
    pub roughness: f32,
}

impl Default for Material {
    /// glTF's default material: white, fully rough, dielectric... metallic 1 by the spec's
    /// defaults, but a mesh without a material is meant plain, so we take metallic 0.
    fn default() -> Material {
        Material {
            base_colour: Vec4::ONE,
            texture: None,
            tex_coord: 0,
            alpha: AlphaMode::Opaque,
            metallic: 0.0,
            roughness: 1.0,
        }
    }
}

/// A triangle mesh in the asset frame, with everything the oracle needs per vertex.
/// Vertices are not shared between primitives; all per-vertex arrays have `positions.len()`.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// The file it came from, for messages.
    pub source: PathBuf,
    pub positions: Vec<Vec3>,
    /// Unit shading normals, or empty: then the face normals are used.
    pub normals: Vec<Vec3>,
    /// UV sets 0 and 1 (zeros where a primitive has none).
    pub uvs: [Vec<Vec2>; 2],
    /// Linear RGBA `COLOR_0` (ones where a primitive has none).
    pub colours: Vec<Vec4>,
    pub triangles: Vec<[u32; 3]>,
    /// Material index of each triangle.
    pub tri_material: Vec<u32>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
}

impl Mesh {
    /// Reads a mesh by its extension: `.glb` / `.gltf` (glTF 2.0) or `.obj` (+ its MTL files).
    pub fn open(path: impl AsRef<Path>) -> Result<Mesh, MeshError> {
        let path = path.as_ref();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let mesh = match ext.as_deref() {
            Some("glb") | Some("gltf") => gltf_in::load(path)?,
            Some("obj") => obj_in::load(path)?,
            _ => {
                return Err(MeshError::UnknownType {
                    path: path.to_path_buf(),
                })
            }
        };
        mesh.check()?;
        Ok(mesh)
    }

    /// Axis-aligned bounds of the vertices that triangles use.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for t in &self.triangles {
            for &i in t {
                let p = self.positions[i as usize];
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        (lo, hi)
    }

    /// The three corners of triangle `t`.
    #[inline]
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The checks every loader shares: triangles exist, every number is finite.
    fn check(&self) -> Result<(), MeshError> {
        if self.triangles.is_empty() {
            return Err(MeshError::NoTriangles {
                path: self.source.clone(),
            });
        }
        let non_finite = |what: String| MeshError::NonFinite {
            path: self.source.clone(),
            what,
        };
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(non_finite(format!("vertex position {i}")));
        }
        if let Some(i) = self.normals.iter().position(|p| !p.is_finite()) {
            return Err(non_finite(format!("vertex normal {i}")));
        }
        for (s, uvs) in self.uvs.iter().enumerate() {
            if let Some(i) = uvs.iter().position(|p| !p.is_finite()) {
                return Err(non_finite(format!("texture coordinate {i} of set {s}")));
            }
        }
        if let Some(i) = self.colours.iter().position(|p| !p.is_finite()) {
            return Err(non_finite(format!("vertex colour {i}")));
        }
        for (i, m) in self.materials.iter().enumerate() {
            let cutoff_ok = match m.alpha {
                AlphaMode::Mask(c) => c.is_finite(),
                _ => true,
            };
            if !m.base_colour.is_finite()
                || !m.metallic.is_finite()
                || !m.roughness.is_finite()
                || !cutoff_ok
            {
                return Err(non_finite(format!("a factor of material {i}")));
            }
        }
        Ok(())
    }

    /// Appends a primitive's vertices and triangles (world frame already mapped to the asset
    /// frame), padding optional attributes so every per-vertex array stays the same length.
    fn push_primitive(&mut self, p: Primitive) {
        let base = self.positions.len() as u32;
        let n = p.positions.len();
        if !p.normals.is_empty() || !self.normals.is_empty() {
            // Normals are all-or-nothing: pad missing ones with zero, replaced by the face
            // normal when shading (see oracle).
            self.normals.resize(self.positions.len(), Vec3::ZERO);
            if p.normals.len() == n {
                self.normals.extend(p.normals);
            } else {
                self.normals.resize(self.positions.len() + n, Vec3::ZERO);
            }
        }
        for (s, uv) in p.uvs.into_iter().enumerate() {
            if uv.len() == n {
                self.uvs[s].extend(uv);
            } else {
                self.uvs[s].resize(self.positions.len() + n, Vec2::ZERO);
            }
        }
        if p.colours.len() == n {
            self.colours.extend(p.colours);
        } else {
            self.colours.resize(self.positions.len() + n, Vec4::ONE);
        }
        self.positions.extend(p.positions);
        for t in p.triangles {
            self.triangles.push([t[0] + base, t[1] + base, t[2] + base]);
            self.tri_material.push(p.material);
        }
    }

    fn empty(source: &Path) -> Mesh {
        Mesh {
            source: source.to_path_buf(),
            positions: Vec::new(),
            normals: Vec::new(),
            uvs: [Vec::new(), Vec::new()],
            colours: Vec::new(),
            triangles: Vec::new(),
            tri_material: Vec::new(),
            materials: Vec::new(),
            textures: Vec::new(),
        }
    }
}

/// One primitive as a loader hands it over (asset frame, local indices).
struct Primitive {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    uvs: [Vec<Vec2>; 2],
    colours: Vec<Vec4>,
    triangles: Vec<[u32; 3]>,
    material: u32,
}

/// glTF / OBJ world (Y-up) to the asset frame (Z-up): `(x, y, z) -> (x, -z, y)` (SEMANTICS.md section 2).
#[inline]
pub fn gltf_to_asset(p: Vec3) -> Vec3 {
    Vec3::new(p.x, -p.z, p.y)
}
