//! glTF 2.0 (`.gltf` with external or data-URI buffers, `.glb`) through the `gltf` crate: every
//! triangle primitive of the default scene (the first scene when none is named) under its
//! node's world transform.

use std::collections::HashMap;
use std::path::Path;

use base64::Engine as _;
use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::mesh::Mode;

use super::{
    gltf_to_asset, AlphaMode, Filter, Material, Mesh, MeshError, Primitive, Texture, Wrap,
};

/// Required extensions this reader can honour: they change shading only in ways the fit
/// ignores or reproduces (an unlit material is its base colour, which is what `unlit` bakes).
const SUPPORTED_REQUIRED: &[&str] = &["KHR_materials_unlit", "KHR_materials_emissive_strength"];

fn why(extension: &str) -> &'static str {
    match extension {
        "KHR_draco_mesh_compression" => {
            " (Draco-compressed geometry; re-export without compression)"
        }
        "EXT_meshopt_compression" => " (meshopt-compressed buffers; re-export without compression)",
        "KHR_mesh_quantization" => " (quantized vertex attributes)",
        "KHR_texture_transform" => " (texture coordinate transforms)",
        "KHR_texture_basisu" | "EXT_texture_webp" | "EXT_texture_avif" => {
            " (a texture format other than PNG or JPEG)"
        }
        _ => "",
    }
}

pub(super) fn load(path: &Path) -> Result<Mesh, MeshError> {
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let malformed = |message: String| MeshError::Malformed {
        path: path.to_path_buf(),
        message,
    };
    // Parse without validation first so that an unsupported required extension is reported
    // as such (the crate's validator would only say "unsupported extension").
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice_without_validation(&bytes)
        .map_err(|e| malformed(format!("not a glTF file: {e}")))?;
    if let Some(ext) = document
        .extensions_required()
        .find(|e| !SUPPORTED_REQUIRED.contains(e))
    {
        return Err(MeshError::UnsupportedExtension {
            path: path.to_path_buf(),
            extension: ext.to_string(),
            why: why(ext),
        });
    }
    let document = gltf::Document::from_json(document.into_json())
        .map_err(|e| malformed(format!("invalid glTF: {e}")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let buffers = load_buffers(path, dir, &document, blob)?;

    let mut mesh = Mesh::empty(path);
    let mut textures: HashMap<usize, usize> = HashMap::new();
    let mut materials: HashMap<Option<usize>, u32> = HashMap::new();
    let Some(scene) = document
        .default_scene()
        .or_else(|| document.scenes().next())
    else {
        return Err(MeshError::NoTriangles {
            path: path.to_path_buf(),
        });
    };
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    let mut visited = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visited += 1;
        if visited > document.nodes().len() * 4 + 16 {
            // The validator rejects cycles, but a node listed under two parents would
            // multiply the work; bound it rather than trust the file.
            return Err(malformed("the node hierarchy is not a tree".into()));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        for child in node.children() {
            stack.push((child, world));
        }
        let Some(gmesh) = node.mesh() else { continue };
        for (pi, prim) in gmesh.primitives().enumerate() {
            let what = format!("meshes[{}].primitives[{pi}]", gmesh.index());
            let Some(tris) = triangulate(prim.mode(), &prim, &buffers) else {
                continue;
            };
            let reader = prim.reader(|b| buffers.get(b.index()).map(|v| v.as_slice()));
            let Some(pos) = reader.read_positions() else {
                continue;
            };
            let normal_m = Mat3::from_mat4(world).inverse().transpose();
            let flip = world.determinant() < 0.0;
            let positions: Vec<Vec3> = pos
                .map(|p| gltf_to_asset(world.transform_point3(Vec3::from_array(p))))
                .collect();
            let normals: Vec<Vec3> = reader
                .read_normals()
                .map(|it| {
                    it.map(|n| gltf_to_asset((normal_m * Vec3::from_array(n)).normalize_or_zero()))
                        .collect()
                })
                .unwrap_or_default();
            let uv = |set| -> Vec<Vec2> {
                reader
                    .read_tex_coords(set)
                    .map(|t| t.into_f32().map(Vec2::from_array).collect())
                    .unwrap_or_default()
            };
            let colours: Vec<Vec4> = reader
                .read_colors(0)
                .map(|c| c.into_rgba_f32().map(Vec4::from_array).collect())
                .unwrap_or_default();
            let n = positions.len() as u32;
            let mut triangles = tris;
            if let Some(bad) = triangles.iter().flatten().find(|&&i| i >= n) {
                return Err(malformed(format!(
                    "{what}: index {bad} is out of range ({n} vertices)"
                )));
            }
            if flip {
                // A mirroring transform turns the winding; keep faces facing out.
                for t in &mut triangles {
                    t.swap(1, 2);
                }
            }
            let material = material_index(
                path,
                &prim.material(),
                &buffers,
                &mut mesh,
                &mut materials,
                &mut textures,
            )?;
            mesh.push_primitive(Primitive {
                positions,
                normals,
                uvs: [uv(0), uv(1)],
                colours,
                triangles,
                material,
            });
        }
    }
    Ok(mesh)
}

/// The triangle list of a primitive (strips and fans unrolled), or `None` for points and lines.
fn triangulate(mode: Mode, prim: &gltf::Primitive, buffers: &[Vec<u8>]) -> Option<Vec<[u32; 3]>> {
    let reader = prim.reader(|b| buffers.get(b.index()).map(|v| v.as_slice()));
    let count = prim.get(&gltf::Semantic::Positions)?.count() as u32;
    let idx: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..count).collect(),
    };
    let tris = match mode {
        Mode::Triangles => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        Mode::TriangleStrip => (2..idx.len())
            .map(|i| {
                if i % 2 == 0 {
                    [idx[i - 2], idx[i - 1], idx[i]]
                } else {
                    [idx[i - 1], idx[i - 2], idx[i]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..idx.len())
            .map(|i| [idx[0], idx[i - 1], idx[i]])
            .collect(),
        _ => return None,
    };
    Some(tris)
}

fn material_index(
    path: &Path,
    m: &gltf::Material,
    buffers: &[Vec<u8>],
    mesh: &mut Mesh,
    materials: &mut HashMap<Option<usize>, u32>,
    textures: &mut HashMap<usize, usize>,
) -> Result<u32, MeshError> {
    if let Some(&i) = materials.get(&m.index()) {
        return Ok(i);
    }
    let pbr = m.pbr_metallic_roughness();
    let (texture, tex_coord) = match pbr.base_color_texture() {
        Some(info) => {
            let t = info.texture();
            let ti = match textures.get(&t.index()) {
                Some(&ti) => ti,
                None => {
                    let tex = load_texture(path, &t, buffers)?;
                    mesh.textures.push(tex);
                    textures.insert(t.index(), mesh.textures.len() - 1);
                    mesh.textures.len() - 1
                }
            };
            (Some(ti), (info.tex_coord() as usize).min(1))
        }
        None => (None, 0),
    };
    let alpha = match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
        gltf::material::AlphaMode::Mask => AlphaMode::Mask(m.alpha_cutoff().unwrap_or(0.5)),
        gltf::material::AlphaMode::Blend => AlphaMode::Blend,
    };
    let material = if m.index().is_none() {
        Material::default()
    } else {
        Material {
            base_colour: Vec4::from_array(pbr.base_color_factor()),
            texture,
            tex_coord,
            alpha,
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
        }
    };
    mesh.materials.push(material);
    let i = (mesh.materials.len() - 1) as u32;
    materials.insert(m.index(), i);
    Ok(i)
}

fn load_texture(path: &Path, t: &gltf::Texture, buffers: &[Vec<u8>]) -> Result<Texture, MeshError> {
    let img = t.source();
    let name = format!("textures[{}] (images[{}])", t.index(), img.index());
    let err = |message: String| MeshError::Texture {
        path: path.to_path_buf(),
        texture: name.clone(),
        message,
    };
    let bytes: Vec<u8> = match img.source() {
        gltf::image::Source::View { view, .. } => {
            let buf = &buffers[view.buffer().index()];
            let (o, l) = (view.offset(), view.length());
            buf.get(o..o + l)
                .ok_or_else(|| err("its buffer view lies outside the buffer".into()))?
                .to_vec()
        }
        gltf::image::Source::Uri { uri, .. } => {
            read_uri(path.parent().unwrap_or(Path::new(".")), uri)
                .map_err(|e| err(format!("'{uri}': {e}")))?
        }
    };
    let s = t.sampler();
    let wrap = |w| match w {
        gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
        gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
        gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
    };
    let filter = match s.mag_filter() {
        Some(gltf::texture::MagFilter::Nearest) => Filter::Nearest,
        _ => Filter::Linear,
    };
    Texture::decode(&name, &bytes, wrap(s.wrap_s()), wrap(s.wrap_t()), filter).map_err(err)
}

fn load_buffers(
    path: &Path,
    dir: &Path,
    document: &gltf::Document,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<Vec<u8>>, MeshError> {
    let mut out = Vec::new();
    for b in document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| MeshError::Malformed {
                path: path.to_path_buf(),
                message: format!(
                    "buffers[{}] refers to the GLB binary chunk, which is missing",
                    b.index()
                ),
            })?,
            gltf::buffer::Source::Uri(uri) => {
                read_uri(dir, uri).map_err(|e| MeshError::Malformed {
                    path: path.to_path_buf(),
                    message: format!("buffers[{}] '{uri}': {e}", b.index()),
                })?
            }
        };
        if data.len() < b.length() {
            return Err(MeshError::Malformed {
                path: path.to_path_buf(),
                message: format!(
                    "buffers[{}] holds {} bytes, fewer than its byteLength {}",
                    b.index(),
                    data.len(),
                    b.length()
                ),
            });
        }
        out.push(data);
    }
    Ok(out)
}

/// A data URI (base64) or a file relative to the glTF file (percent-escapes for spaces only).
fn read_uri(dir: &Path, uri: &str) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or("a data URI that is not base64")?;
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| format!("bad base64: {e}"));
    }
    let file = dir.join(uri.replace("%20", " "));
    std::fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))
}
