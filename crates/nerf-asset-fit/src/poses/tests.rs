//! transforms.json: both camera forms, the engine camera it converts to, distortion, and every
//! bad dataset refused with one line naming the file and frame.

use std::path::{Path, PathBuf};

use glam::{DVec2, Mat4, Vec3};
use nerf_asset_core::Camera;
use serde_json::json;

use super::*;

fn rows(m: Mat4) -> serde_json::Value {
    let t = m.transpose().to_cols_array_2d();
    json!(t)
}

/// A camera-to-world looking from `eye` at the origin, Blender convention (+Z up in the world).
fn look_at(eye: Vec3) -> Mat4 {
    let cam = Camera::look_at(eye, Vec3::ZERO, 40.0, 8, 8);
    Mat4::from_cols(
        cam.right.extend(0.0),
        cam.up.extend(0.0),
        (-cam.forward).extend(0.0),
        eye.extend(1.0),
    )
}

fn write(dir: &Path, v: &serde_json::Value) -> PathBuf {
    let p = dir.join("transforms.json");
    std::fs::write(&p, serde_json::to_string_pretty(v).unwrap()).unwrap();
    p
}

fn error_line(path: &Path) -> String {
    let s = Dataset::open(path)
        .expect_err("should be refused")
        .to_string();
    assert!(
        !s.contains('\n') && s.contains(&path.display().to_string()),
        "{s}"
    );
    s
}

fn png(dir: &Path, name: &str, w: u32, h: u32) {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    image::RgbaImage::from_pixel(w, h, image::Rgba([255, 0, 0, 128]))
        .save(p)
        .unwrap();
}

#[test]
fn nerf_synthetic_frames_become_engine_cameras() {
    let dir = tempfile::tempdir().unwrap();
    png(dir.path(), "train/r_0.png", 40, 30);
    let eye = Vec3::new(2.0, -3.0, 1.5);
    let angle_x = 0.69f64;
    let p = write(
        dir.path(),
        &json!({"camera_angle_x": angle_x, "frames": [{"file_path": "./train/r_0", "transform_matrix": rows(look_at(eye))}]}),
    );
    let ds = Dataset::open(&p).unwrap();
    let f = &ds.frames[0];
    // Size from the image header, extension found.
    assert_eq!((f.intrinsics.width, f.intrinsics.height), (40, 30));
    assert!(ds.image_path(f).unwrap().ends_with("train/r_0.png"));
    ds.check_images().unwrap();
    let cam = f.camera(&p).unwrap();
    assert!((cam.eye - eye).length() < 1e-6);
    // The engine's ray through every pixel centre is the dataset's ray.
    for (px, py) in [(0.5, 0.5), (39.5, 0.5), (20.0, 15.0), (7.5, 29.5)] {
        let (o, d) = f.ray(px as f64, py as f64);
        assert!((o - cam.eye).length() < 1e-6);
        assert!((cam.ray_dir(px, py) - d).length() < 1e-5, "{px},{py}");
    }
    // Horizontal field of view: the left edge of the image is angle_x / 2 from the axis.
    let edge = cam.ray_dir(0.0, 15.0);
    assert!((edge.angle_between(cam.forward) as f64 - angle_x / 2.0).abs() < 1e-5);
    // The camera looks at the origin.
    assert!(cam.forward.dot(-eye.normalize()) > 0.99999);
    // Composited ground truth: half-transparent red over white.
    let gt = ds.ground_truth(f, [1.0; 3]).unwrap();
    assert!(
        (gt.rgba[0] - 1.0).abs() < 1e-6
            && (gt.rgba[1] - 127.0 / 255.0).abs() < 1e-2
            && gt.rgba[3] == 1.0
    );
}

#[test]
fn instant_ngp_intrinsics_and_distortion() {
    let dir = tempfile::tempdir().unwrap();
    let k = json!({"fl_x": 50.0, "fl_y": 50.0, "cx": 20.0, "cy": 15.0, "w": 40, "h": 30,
        "k1": -0.2, "k2": 0.05, "p1": 0.001, "p2": -0.002, "aabb_scale": 4, "scale": 0.5, "offset": [0.5, 0.5, 0.5],
        "frames": [{"file_path": "a.png", "transform_matrix": rows(look_at(Vec3::new(0.0, -4.0, 0.0)))}]});
    let p = write(dir.path(), &k);
    let ds = Dataset::open(&p).unwrap();
    let f = &ds.frames[0];
    assert_eq!(f.intrinsics.distortion, [-0.2, 0.05, 0.001, -0.002]);
    // A world point projected through the distorted camera by hand comes back on the ray.
    let point = Vec3::new(1.5, 0.0, -1.0);
    let (o, _) = f.ray(0.0, 0.0);
    let r = glam::Mat3::from_mat4(f.c2w);
    let pc = r.transpose() * (point - o); // camera coordinates: x right, y up, -z forward
    let n = DVec2::new((pc.x / -pc.z) as f64, (-pc.y / -pc.z) as f64);
    let d = f.intrinsics.distort(n);
    let (px, py) = (d.x * 50.0 + 20.0, d.y * 50.0 + 15.0);
    let (o, dir_w) = f.ray(px, py);
    let to_point = (point - o).normalize();
    assert!(
        dir_w.angle_between(to_point) < 1e-5,
        "{}",
        dir_w.angle_between(to_point)
    );
    // The distortion is large enough that ignoring it would miss.
    let k0 = Intrinsics {
        distortion: [0.0; 4],
        ..f.intrinsics
    };
    let undist = DVec2::new((px - 20.0) / 50.0, (py - 15.0) / 50.0);
    assert!((k0.undistort(undist) - n).length() > 1e-3);
    // The engine cannot render it: one line naming the frame.
    let e = f.camera(&p).unwrap_err().to_string();
    assert!(
        e.contains("frames[0] (a.png)") && e.contains("distortion"),
        "{e}"
    );
    // World box: the cube of side aabb_scale / scale around the origin.
    let (lo, hi) = ds.world_aabb().unwrap();
    assert!((lo + Vec3::splat(4.0)).length() < 1e-5 && (hi - Vec3::splat(4.0)).length() < 1e-5);
}

#[test]
fn cameras_outside_the_engine_model_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let m = rows(look_at(Vec3::new(0.0, -4.0, 1.0)));
    for (extra, word) in [
        (json!({"cx": 22.0}), "off-centre principal point"),
        (json!({"fl_y": 60.0}), "square pixels"),
    ] {
        let mut v = json!({"fl_x": 50.0, "w": 40, "h": 30, "frames": [{"file_path": "x", "transform_matrix": m}]});
        for (k, x) in extra.as_object().unwrap() {
            v[k] = x.clone();
        }
        let p = write(dir.path(), &v);
        let e = Dataset::open(&p).unwrap().frames[0]
            .camera(&p)
            .unwrap_err()
            .to_string();
        assert!(e.contains(word) && e.contains("frames[0] (x)"), "{e}");
    }
}

#[test]
fn bad_datasets_are_refused_with_file_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    let good = rows(look_at(Vec3::new(0.0, -4.0, 1.0)));
    // Non-rigid: a scaled rotation.
    let scaled = rows(look_at(Vec3::new(0.0, -4.0, 1.0)) * Mat4::from_scale(Vec3::splat(1.1)));
    let p = write(
        dir.path(),
        &json!({"camera_angle_x": 0.7, "w": 8, "h": 8, "frames": [
            {"file_path": "a", "transform_matrix": good},
            {"file_path": "b", "transform_matrix": scaled}]}),
    );
    let s = error_line(&p);
    assert!(
        s.contains("frames[1] (b)") && s.contains("not a rigid transform"),
        "{s}"
    );
    // A mirror is not a rotation either.
    let mirrored =
        rows(look_at(Vec3::new(0.0, -4.0, 1.0)) * Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
    let p = write(
        dir.path(),
        &json!({"camera_angle_x": 0.7, "w": 8, "h": 8, "frames": [{"file_path": "m", "transform_matrix": mirrored}]}),
    );
    assert!(error_line(&p).contains("not a rigid"));
    // Missing image (size must come from it).
    let p = write(
        dir.path(),
        &json!({"camera_angle_x": 0.7, "frames": [{"file_path": "./test/r_9", "transform_matrix": good}]}),
    );
    let s = error_line(&p);
    assert!(
        s.contains("frames[0] (./test/r_9)") && s.contains("missing image"),
        "{s}"
    );
    // Mismatched sizes.
    png(dir.path(), "a.png", 8, 8);
    png(dir.path(), "b.png", 9, 8);
    let p = write(
        dir.path(),
        &json!({"camera_angle_x": 0.7, "frames": [
            {"file_path": "a", "transform_matrix": good},
            {"file_path": "b", "transform_matrix": good}]}),
    );
    let ds = Dataset::open(&p).unwrap();
    let s = ds.check_images().unwrap_err().to_string();
    assert!(
        s.contains("frames[1] (b)") && s.contains("9 x 8") && s.contains("8 x 8"),
        "{s}"
    );
    // No focal length; no frames; bad matrix; bad JSON.
    let p = write(
        dir.path(),
        &json!({"w": 8, "h": 8, "frames": [{"file_path": "a", "transform_matrix": good}]}),
    );
    assert!(error_line(&p).contains("no focal length"));
    let p = write(dir.path(), &json!({"camera_angle_x": 0.7, "frames": []}));
    assert!(error_line(&p).contains("empty"));
    let p = write(
        dir.path(),
        &json!({"camera_angle_x": 0.7, "w": 8, "h": 8, "frames": [{"file_path": "a", "transform_matrix": [[1, 0], [0, 1]]}]}),
    );
    assert!(error_line(&p).contains("transform_matrix"));
    std::fs::write(&p, "{ nope").unwrap();
    assert!(error_line(&p).contains("not valid JSON"));
    // Frame selection out of range.
    let p = write(
        dir.path(),
        &json!({"camera_angle_x": 0.7, "w": 8, "h": 8, "frames": [{"file_path": "a", "transform_matrix": good}]}),
    );
    let ds = Dataset::open(&p).unwrap();
    assert!(ds
        .select(Some(&[0, 3]))
        .unwrap_err()
        .to_string()
        .contains("frame 3"));
    assert_eq!(ds.select(Some(&[0])).unwrap().len(), 1);
}

#[test]
fn a_pose_matrix_becomes_the_same_camera_as_its_frame() {
    let m = look_at(Vec3::new(1.0, -3.0, 0.5));
    let cam = camera_from_pose(m, 40.0, 8, 8).unwrap();
    let want = Camera::look_at(Vec3::new(1.0, -3.0, 0.5), Vec3::ZERO, 40.0, 8, 8);
    assert!((cam.forward - want.forward).length() < 1e-6 && (cam.up - want.up).length() < 1e-6);
    assert!((cam.tan_half_fov - want.tan_half_fov).abs() < 1e-7);
    let e = camera_from_pose(m * Mat4::from_scale(Vec3::splat(2.0)), 40.0, 8, 8).unwrap_err();
    assert!(e.contains("not a rigid transform"), "{e}");
    assert!(camera_from_pose(m, 0.0, 8, 8).is_err());
}

/// OpenCV's forward model written out here, independently of [`Intrinsics::distort`]:
/// camera coordinates (x right, y down, z forward) to pixels.
fn opencv_project(pc: [f64; 3], fl: [f64; 2], c: [f64; 2], k: [f64; 4]) -> (f64, f64) {
    let (x, y) = (pc[0] / pc[2], pc[1] / pc[2]);
    let [k1, k2, p1, p2] = k;
    let r2 = x * x + y * y;
    let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    (fl[0] * xd + c[0], fl[1] * yd + c[1])
}

/// A known distorted camera (strong barrel distortion, tangential terms, non-square pixels,
/// an off-centre principal point, a tilted pose), read from a transforms.json: every world
/// point projected into the image by OpenCV's forward model lies on the trainer's ray for
/// that pixel, out to the image corners; the pinhole ray through the same pixel misses it.
#[test]
fn a_known_distorted_camera_gives_rays_through_the_points_it_images() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (64u32, 48u32);
    let (fl, c) = ([52.0, 49.0], [33.5, 22.25]);
    let k = [-0.28, 0.07, 0.0015, -0.0025];
    let eye = Vec3::new(1.2, -3.5, 1.4);
    let c2w = look_at(eye) * Mat4::from_rotation_z(0.2);
    let p = write(
        dir.path(),
        &json!({"fl_x": fl[0], "fl_y": fl[1], "cx": c[0], "cy": c[1], "w": w, "h": h,
                "k1": k[0], "k2": k[1], "p1": k[2], "p2": k[3],
                "frames": [{"file_path": "d.png", "transform_matrix": rows(c2w)}]}),
    );
    let f = &Dataset::open(&p).unwrap().frames[0];
    // The camera's axes in the world: NeRF's camera looks along -Z with y up; OpenCV's along
    // +Z with y down.
    let r = glam::Mat3::from_mat4(f.c2w).as_dmat3();
    let (right, up, back) = (r.x_axis, r.y_axis, r.z_axis);
    let eye_d = f.eye().as_dvec3();
    let mut checked = 0;
    let mut worst_pinhole_px = 0.0f64;
    for iy in 0..7 {
        for ix in 0..9 {
            for depth in [2.0, 4.5] {
                // Points spread over the undistorted field of view, corners included.
                let nx = (ix as f64 / 8.0 - 0.5) * 1.15;
                let ny = (iy as f64 / 6.0 - 0.5) * 0.88;
                let world = eye_d + depth * (nx * right - ny * up - back);
                let rel = world - eye_d;
                let pc = [rel.dot(right), -rel.dot(up), -rel.dot(back)];
                let (px, py) = opencv_project(pc, fl, c, k);
                if !(0.0..w as f64).contains(&px) || !(0.0..h as f64).contains(&py) {
                    continue;
                }
                let (o, d) = f.ray(px, py);
                let (o, d) = (o.as_dvec3(), d.as_dvec3());
                let to = world - o;
                let miss = (to - d * to.dot(d)).length();
                assert!(
                    d.dot(to) > 0.0 && miss < 2e-5 * depth,
                    "pixel ({px:.3}, {py:.3}): the ray misses the point by {miss:.2e}"
                );
                // The same pixel through a pinhole (distortion ignored) images another point.
                let (upx, upy) = opencv_project(pc, fl, c, [0.0; 4]);
                worst_pinhole_px = worst_pinhole_px.max((upx - px).hypot(upy - py));
                checked += 1;
            }
        }
    }
    assert!(checked >= 80, "only {checked} points fell in the image");
    assert!(
        worst_pinhole_px > 3.0,
        "the distortion moves points by {worst_pinhole_px:.2} px at most: too weak to test"
    );
    // A hand-computed value of the model: k1 = 0.1, k2 = 0.01 at (0.5, 0): r^2 = 0.25,
    // radial 1.025625, so x_d = 0.5128125.
    let known = Intrinsics {
        distortion: [0.1, 0.01, 0.0, 0.0],
        ..f.intrinsics
    };
    assert!((known.distort(DVec2::new(0.5, 0.0)).x - 0.512_812_5).abs() < 1e-12);
    assert!((known.undistort(DVec2::new(0.512_812_5, 0.0)) - DVec2::new(0.5, 0.0)).length() < 1e-9);
}
