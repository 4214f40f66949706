//! Writes an example asset (`.gltf` and `.glb`) and every array's expected little-endian
//! bytes to a directory, for checks by independent tools:
//! `cargo run --release -p nerf-asset-format --example dump_arrays DIR [full]`, then
//! `python3 scripts/decode_check.py DIR` (base64 + zlib gzip mode + numpy) and
//! `node scripts/khronos_validate.js DIR/asset.gltf DIR/asset.glb` (needs `npm install gltf-validator`).
use nerf_asset_format::payload::le;
use nerf_asset_format::{Document, Overwrite};
use nerf_asset_testkit::example::{example_asset, ExampleShape};
fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    let full = std::env::args().nth(2).is_some();
    let a = example_asset(
        &if full {
            ExampleShape::full()
        } else {
            ExampleShape::small()
        },
        4,
        true,
    );
    std::fs::create_dir_all(&dir).unwrap();
    let w = |k: &str, b: Vec<u8>| std::fs::write(dir.join(format!("{k}.bin")), b).unwrap();
    w("hash_grid", le::from_f16(&a.hash_grid.table));
    w("density", a.density.data.clone());
    w("distance_grid", a.distance.data.clone());
    for (p, ls) in [("spatial_mlp", &a.spatial_mlp), ("vdep_mlp", &a.vdep_mlp)] {
        for (k, l) in ls.iter().enumerate() {
            w(&format!("{p}_l{k}_weight"), le::from_f32(&l.weight));
            w(&format!("{p}_l{k}_bias"), le::from_f32(&l.bias));
        }
    }
    if let Some(m) = &a.mesh {
        w("mesh_verts", le::from_f16(&m.verts));
        w("mesh_faces", le::from_i32(&m.faces));
    }
    let doc = Document::from_asset(a);
    doc.write_path(dir.join("asset.gltf"), Overwrite::Force)
        .unwrap();
    doc.write_path(dir.join("asset.glb"), Overwrite::Force)
        .unwrap();
}
