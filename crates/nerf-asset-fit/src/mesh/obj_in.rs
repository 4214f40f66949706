//! Wavefront OBJ + MTL through `tobj`. The file is read as Y-up (see the module above).
//! Materials: `map_Kd` is the base-colour texture (sRGB, repeat, linear filter); when it is
//! present `Kd` is ignored, as Blender's importer does (exporters write `Kd 0.8` beside a
//! texture); otherwise `Kd` is the linear base colour. `d` is the alpha factor (opaque).

use std::collections::HashMap;
use std::path::Path;

use glam::{Vec2, Vec3, Vec4};

use super::{
    gltf_to_asset, AlphaMode, Filter, Material, Mesh, MeshError, Primitive, Texture, Wrap,
};

pub(super) fn load(path: &Path) -> Result<Mesh, MeshError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, materials) = tobj::load_obj(path, &opts).map_err(|e| match e {
        tobj::LoadError::OpenFileFailed | tobj::LoadError::ReadError => MeshError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(e.to_string()),
        },
        _ => MeshError::Malformed {
            path: path.to_path_buf(),
            message: format!("not a valid OBJ file: {e}"),
        },
    })?;
    let materials = materials.map_err(|e| MeshError::Malformed {
        path: path.to_path_buf(),
        message: format!("its material library (mtllib) cannot be read: {e}"),
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut mesh = Mesh::empty(path);
    let mut textures: HashMap<String, usize> = HashMap::new();
    for m in &materials {
        let texture = match &m.diffuse_texture {
            Some(file) => {
                // map_Kd may carry options (`-s 1 1 1 file.png`): the file name is the last word.
                let file = file.split_whitespace().last().unwrap_or(file).to_string();
                Some(match textures.get(&file) {
                    Some(&i) => i,
                    None => {
                        let err = |message: String| MeshError::Texture {
                            path: path.to_path_buf(),
                            texture: format!("'{file}' (map_Kd of material '{}')", m.name),
                            message,
                        };
                        let bytes = std::fs::read(dir.join(&file))
                            .map_err(|e| err(format!("cannot read: {e}")))?;
                        let tex = Texture::decode(
                            &file,
                            &bytes,
                            Wrap::Repeat,
                            Wrap::Repeat,
                            Filter::Linear,
                        )
                        .map_err(err)?;
                        mesh.textures.push(tex);
                        textures.insert(file, mesh.textures.len() - 1);
                        mesh.textures.len() - 1
                    }
                })
            }
            None => None,
        };
        let kd = if texture.is_some() {
            [1.0; 3]
        } else {
            m.diffuse.unwrap_or([0.8; 3])
        };
        mesh.materials.push(Material {
            base_colour: Vec4::new(kd[0], kd[1], kd[2], m.dissolve.unwrap_or(1.0)),
            texture,
            tex_coord: 0,
            alpha: AlphaMode::Opaque,
            metallic: 0.0,
            roughness: 1.0,
        });
    }
    // Faces without a material get a plain one after the file's own.
    let default_material = mesh.materials.len() as u32;
    let mut used_default = false;
    for model in models {
        let m = model.mesh;
        let n = m.positions.len() / 3;
        let positions: Vec<Vec3> = m
            .positions
            .chunks_exact(3)
            .map(|p| gltf_to_asset(Vec3::new(p[0], p[1], p[2])))
            .collect();
        let normals: Vec<Vec3> = m
            .normals
            .chunks_exact(3)
            .map(|p| gltf_to_asset(Vec3::new(p[0], p[1], p[2]).normalize_or_zero()))
            .collect();
        // OBJ's v runs up the image; glTF's (ours) down.
        let uvs: Vec<Vec2> = m
            .texcoords
            .chunks_exact(2)
            .map(|t| Vec2::new(t[0], 1.0 - t[1]))
            .collect();
        let colours: Vec<Vec4> = m
            .vertex_color
            .chunks_exact(3)
            .map(|c| Vec4::new(c[0], c[1], c[2], 1.0))
            .collect();
        let triangles: Vec<[u32; 3]> = m
            .indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        if let Some(bad) = triangles.iter().flatten().find(|&&i| i as usize >= n) {
            return Err(MeshError::Malformed {
                path: path.to_path_buf(),
                message: format!(
                    "object '{}': index {bad} is out of range ({n} vertices)",
                    model.name
                ),
            });
        }
        let material = match m.material_id {
            Some(i) if i < materials.len() => i as u32,
            _ => {
                used_default = true;
                default_material
            }
        };
        mesh.push_primitive(Primitive {
            positions,
            normals,
            uvs: [uvs, Vec::new()],
            colours,
            triangles,
            material,
        });
    }
    if used_default {
        mesh.materials.push(Material::default());
    }
    Ok(mesh)
}
