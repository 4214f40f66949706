//! Query to numpy-friendly arrays: `cargo run -p nerf-asset --example query_arrays -- FILE.gltf`
//! evaluates a line of points through the asset's bbox with one view direction and prints
//! the named, flat, point-major arrays a binding would hand to numpy (`sigma` is `(N,)`,
//! `diffuse` and `color` are `(N, 3)`, `spatial` is `(N, spatial_stride)`, ...).

use glam::Vec3;
use nerf_asset::Engine;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: query_arrays FILE.gltf")?;
    let file = nerf_asset::open(&path)?;
    let mut scene = Engine::cpu().prepare(file.asset(), &Default::default())?;
    let (lo, hi) = (scene.model().bbox_min, scene.model().bbox_max);
    let n = 8;
    let pts: Vec<Vec3> = (0..n)
        .map(|i| lo.lerp(hi, (i as f32 + 0.5) / n as f32))
        .collect();
    let dirs = vec![Vec3::new(0.0, 0.0, -1.0); n];
    let q = scene.query(&pts, Some(&dirs))?;
    println!("points  ({n}, 3)");
    println!("spatial ({n}, {})", q.spatial_stride);
    println!("sigma   ({n},)   {:?}", q.sigma);
    println!("diffuse ({n}, 3) {:?}", q.diffuse);
    println!("features ({n}, {})", q.feature_stride);
    println!("vdep    ({n}, {})", q.vdep_stride);
    println!("color   ({n}, 3) {:?}", q.color);
    Ok(())
}
