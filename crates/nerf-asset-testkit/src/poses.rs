//! Camera poses for the tests' transforms.json datasets (NeRF / Blender convention).

use glam::{Mat4, Vec3};

/// The camera-to-world matrix of a camera at `eye` looking at the origin with +Z up (the
/// camera looks along its -Z, image y up), as the rows a transforms.json `transform_matrix`
/// holds.
pub fn c2w_towards_origin(eye: Vec3) -> serde_json::Value {
    let f = (-eye).normalize();
    let r = f.cross(Vec3::Z).normalize();
    let u = r.cross(f);
    let m = Mat4::from_cols(
        r.extend(0.0),
        u.extend(0.0),
        (-f).extend(0.0),
        eye.extend(1.0),
    );
    serde_json::json!(m.transpose().to_cols_array_2d())
}
