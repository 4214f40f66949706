//! The compositing backward against finite differences, the bad-dataset cases, and CI-sized
//! fits of a small dataset rendered from the procedural checker sphere: held-out PSNR floors
//! through the engine. (A known distorted camera's rays: poses/tests.rs.)

use std::path::{Path, PathBuf};

use glam::{Mat4, Vec3};
use serde_json::json;

use nerf_asset::Engine;
use nerf_asset_core::{Camera, Conventions, RenderOptions};

use super::data::{Background, ImageSet};
use super::fit::{fit_images, train_images, ImagesControl, ImagesOptions};
use super::march::{composite, composite_backward};
use crate::distill::Budget;
use crate::eval::evaluate_dataset;
use crate::kernels::SampleGrad;
use crate::mesh::Mesh;
use crate::mesh_oracle::{Appearance, MeshOracle};
use crate::net::Preset;
use crate::poses::Dataset;
use crate::procedural::checker_sphere;
use crate::reference::{render_reference, ReferenceOptions};

#[test]
fn compositing_backward_matches_finite_differences() {
    let dt = 0.05f32;
    let bg = [0.3, 0.6, 0.9];
    let s0 = vec![1.0f32, 2.5, -0.5, 3.0, 2.0, 0.5, 1.5];
    let col: Vec<[f32; 3]> = (0..s0.len())
        .map(|i| {
            let t = i as f32;
            [0.2 + 0.1 * t, 0.8 - 0.07 * t, 0.5 + 0.03 * (t * 1.7).sin()]
        })
        .collect();
    // The loss: a fixed linear form of the pixel (its gradient is the weights).
    let wts = [0.7f32, -1.3, 0.4];
    let loss = |s: &[f32], c: &[[f32; 3]]| {
        let p = composite(s, c, dt, bg).pixel();
        (0..3).map(|k| (wts[k] * p[k]) as f64).sum::<f64>()
    };
    let f = composite(&s0, &col, dt, bg);
    assert_eq!(f.used, s0.len(), "no early stop in this ray");
    assert!(f.raw.iter().all(|v| (0.0..=1.0).contains(v)));
    let mut g = vec![SampleGrad::default(); s0.len()];
    composite_backward(&s0, &col, dt, &f, wts, &mut g);
    let h = 1e-2f32;
    for i in 0..s0.len() {
        let (mut a, mut b) = (s0.clone(), s0.clone());
        a[i] += h;
        b[i] -= h;
        let fd = (loss(&a, &col) - loss(&b, &col)) / (2.0 * h as f64);
        assert!(
            (fd - g[i].d_s0 as f64).abs() <= 2e-3 * fd.abs().max(0.05),
            "d s0[{i}]: fd {fd} vs {}",
            g[i].d_s0
        );
        for k in 0..3 {
            let (mut a, mut b) = (col.clone(), col.clone());
            a[i][k] += h;
            b[i][k] -= h;
            let fd = (loss(&s0, &a) - loss(&s0, &b)) / (2.0 * h as f64);
            assert!(
                (fd - g[i].d_rgb[k] as f64).abs() <= 2e-3 * fd.abs().max(0.05),
                "d c[{i}][{k}]: fd {fd} vs {}",
                g[i].d_rgb[k]
            );
        }
    }
    // Opaque enough to stop early: samples after the stop get nothing, a clamped channel
    // passes nothing.
    let dense = vec![6.0f32; 40];
    let cols = vec![[1.2f32, 0.5, 0.5]; 40];
    let f = composite(&dense, &cols, dt, bg);
    assert!(f.used < 40 && f.tr < 1.0 / 255.0, "{f:?}");
    let mut g = vec![SampleGrad::default(); 40];
    composite_backward(&dense, &cols, dt, &f, [1.0; 3], &mut g);
    assert!(g[f.used..].iter().all(|x| *x == SampleGrad::default()));
    assert!(g[..f.used]
        .iter()
        .all(|x| x.d_rgb[0] == 0.0 && x.d_rgb[1] > 0.0));
}

fn oracle() -> MeshOracle {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.glb");
    std::fs::write(&path, checker_sphere(0.75, 24, 48).to_glb()).unwrap();
    MeshOracle::new(Mesh::open(&path).unwrap(), Appearance::Unlit)
}

/// Camera-to-world rows (Blender convention) from `eye` towards the origin.
fn c2w(eye: Vec3) -> serde_json::Value {
    let cam = Camera::look_at(eye, Vec3::ZERO, 40.0, 8, 8);
    let m = Mat4::from_cols(
        cam.right.extend(0.0),
        cam.up.extend(0.0),
        (-cam.forward).extend(0.0),
        eye.extend(1.0),
    );
    json!(m.transpose().to_cols_array_2d())
}

/// `n` eyes on a sphere of radius `r` (a Fibonacci spiral, rotated by `phase`).
fn eyes(n: usize, r: f32, phase: f32) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let a = i as f32 * 2.399_963 + phase;
            let q = (1.0 - z * z).sqrt();
            Vec3::new(q * a.cos(), q * a.sin(), z * 0.8) * r
        })
        .collect()
}

const SIZE: u32 = 48;
const FOCAL: f64 = 66.0;

/// Writes `name.json` with RGBA PNGs of the sphere (coverage in alpha, anti-aliased 2 x 2).
/// `distortion`: the frames are rendered through it ray by ray; otherwise with the
/// reference renderer at the engine camera. `label`: the coefficients written to the file
/// (what the trainer is told).
fn dataset(
    dir: &Path,
    name: &str,
    eyes: &[Vec3],
    distortion: [f64; 4],
    label: [f64; 4],
    oracle: &MeshOracle,
) -> PathBuf {
    let frames: Vec<_> = eyes
        .iter()
        .enumerate()
        .map(|(i, &e)| json!({"file_path": format!("{name}/r_{i}"), "transform_matrix": c2w(e)}))
        .collect();
    let c = SIZE as f64 / 2.0;
    let header = |k: [f64; 4]| {
        json!({"fl_x": FOCAL, "fl_y": FOCAL, "cx": c, "cy": c, "w": SIZE, "h": SIZE,
               "k1": k[0], "k2": k[1], "p1": k[2], "p2": k[3], "frames": frames})
    };
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, header(distortion).to_string()).unwrap();
    let ds = Dataset::open(&path).unwrap();
    std::fs::create_dir_all(dir.join(name)).unwrap();
    for f in &ds.frames {
        let mut img = image::RgbaImage::new(SIZE, SIZE);
        if distortion == [0.0; 4] {
            let cam = f.camera(&ds.path).unwrap();
            let o = ReferenceOptions {
                spp: 4,
                background: [0.0; 3],
            };
            let r = render_reference(oracle, &cam, &o).unwrap();
            for (i, px) in img.pixels_mut().enumerate() {
                let p = &r.rgba[i * 4..i * 4 + 4];
                let a = p[3];
                let s = |v: f32| (255.0 * if a > 0.0 { v / a } else { 0.0 }).round() as u8;
                *px = image::Rgba([s(p[0]), s(p[1]), s(p[2]), (255.0 * a).round() as u8]);
            }
        } else {
            for (x, y, px) in img.enumerate_pixels_mut() {
                let (mut c, mut a) = (Vec3::ZERO, 0.0f32);
                for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                    let (o, d) = f.ray(x as f64 + sx, y as f64 + sy);
                    if let Some(h) = oracle.ray_cast(o, d, 0.0, f32::INFINITY) {
                        c += oracle.shade(h.tri, h.bary, d).clamp(Vec3::ZERO, Vec3::ONE);
                        a += 0.25;
                    }
                }
                let s = |v: f32| (255.0 * if a > 0.0 { v / (4.0 * a) } else { 0.0 }).round() as u8;
                *px = image::Rgba([s(c.x), s(c.y), s(c.z), (255.0 * a).round() as u8]);
            }
        }
        img.save(dir.join(format!("{}.png", f.file_path))).unwrap();
    }
    std::fs::write(&path, header(label).to_string()).unwrap();
    path
}

fn options(steps: u64) -> ImagesOptions {
    let mut o = ImagesOptions::preset(Preset::Small);
    o.budget = Budget::Steps(steps);
    o.samples_per_step = 1 << 13;
    o.occupancy_res = 32;
    o.density_shape = [64; 3];
    o.distance_shape = [32; 3];
    o.test_pixels = 512;
    o
}

/// Mean PSNR / SSIM of `asset` on `test` through the engine, as `render --poses` renders.
fn score(asset: &nerf_asset_format::Asset, test: &Path, bg: [f32; 3]) -> (f64, f64) {
    let mut scene = Engine::cpu()
        .prepare(asset, &Conventions::default())
        .unwrap();
    let ds = Dataset::open(test).unwrap();
    let mut ro = RenderOptions::from_asset(asset);
    ro.background = bg;
    let r = evaluate_dataset(&mut scene, &ds, None, &ro, false).unwrap();
    (r.mean_psnr(), r.mean_ssim())
}

#[test]
fn fits_a_rendered_sphere_to_a_held_out_psnr_floor() {
    let dir = tempfile::tempdir().unwrap();
    let o = oracle();
    let none = [0.0; 4];
    let train = dataset(dir.path(), "train", &eyes(16, 2.6, 0.0), none, none, &o);
    let test = dataset(dir.path(), "test", &eyes(4, 2.6, 1.0), none, none, &o);
    let set = ImageSet::open(&train).unwrap();
    let test_set = ImageSet::open(&test).unwrap();
    let mut opt = options(300);
    opt.background = Background::Random;
    let t = std::time::Instant::now();
    let (asset, report) =
        fit_images(&set, Some(&test_set), &opt, &ImagesControl::default()).unwrap();
    let (psnr, ssim) = score(&asset, &test, [1.0; 3]);
    eprintln!(
        "fit {:.1} s: {report:?}; held-out engine PSNR {psnr:.2} dB, SSIM {ssim:.4}",
        t.elapsed().as_secs_f64()
    );
    // Measured 20.20 dB / SSIM 0.790 (seed 0, 300 steps; deterministic for the seed).
    assert!(psnr >= 17.0, "held-out PSNR {psnr}");
    assert!(ssim >= 0.7, "held-out SSIM {ssim}");
    assert_eq!(report.steps, 300);
    assert!(
        report.occupied_fraction < 0.6,
        "the occupancy grid pruned nothing: {report:?}"
    );
}

#[test]
fn a_seconds_budget_counts_training_not_held_out_scoring() {
    let dir = tempfile::tempdir().unwrap();
    let o = oracle();
    let none = [0.0; 4];
    let train = dataset(dir.path(), "train", &eyes(4, 2.6, 0.0), none, none, &o);
    let test = dataset(dir.path(), "test", &eyes(2, 2.6, 1.0), none, none, &o);
    let set = ImageSet::open(&train).unwrap();
    let test_set = ImageSet::open(&test).unwrap();
    let mut opt = options(1);
    opt.budget = Budget::Seconds(0.5);
    let t = std::time::Instant::now();
    let (_, _, _, report) =
        train_images(&set, Some(&test_set), &opt, &ImagesControl::default()).unwrap();
    let wall = t.elapsed().as_secs_f64();
    eprintln!("wall {wall:.2} s: {report:?}");
    assert!(report.train_seconds >= 0.5, "{report:?}");
    assert!(report.test_scoring_seconds > 0.0, "{report:?}");
    // The scoring ran beside the budget, not inside it.
    assert!(
        wall + 1e-3 >= report.train_seconds + report.test_scoring_seconds,
        "wall {wall} s: {report:?}"
    );
    assert!(report.test_pixel_psnr.is_finite(), "{report:?}");
}

#[test]
fn bad_image_sets_are_refused_with_file_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = c2w(Vec3::new(0.0, -3.0, 1.0));
    let write = |frames: serde_json::Value| {
        let p = d.join("t.json");
        std::fs::write(
            &p,
            json!({"camera_angle_x": 0.7, "frames": frames}).to_string(),
        )
        .unwrap();
        p
    };
    let line = |p: &Path| {
        let s = ImageSet::open(p).expect_err("refused").to_string();
        assert!(
            !s.contains('\n') && s.contains(&p.display().to_string()),
            "{s}"
        );
        s
    };
    image::RgbaImage::from_pixel(8, 8, image::Rgba([10, 20, 30, 128]))
        .save(d.join("a.png"))
        .unwrap();
    image::RgbImage::from_pixel(8, 8, image::Rgb([200, 100, 50]))
        .save(d.join("j.jpg"))
        .unwrap();
    image::RgbaImage::new(9, 8).save(d.join("big.png")).unwrap();
    std::fs::write(d.join("junk.png"), b"not a png at all").unwrap();
    // Good: an RGBA PNG and an RGB JPEG (alpha 255), with and without extensions.
    let p = write(json!([{"file_path": "a", "transform_matrix": good},
                         {"file_path": "j.jpg", "transform_matrix": good}]));
    let set = ImageSet::open(&p).unwrap();
    assert_eq!(set.images[0].rgba[0], [10, 20, 30, 128]);
    assert_eq!(set.images[1].rgba[0][3], 255);
    let over = set.images[0].over(0, 0, [1.0; 3]);
    assert!((over[0] - (10.0 / 255.0 * 128.0 / 255.0 + 127.0 / 255.0)).abs() < 1e-6);
    // Missing, mis-sized, undecodable, non-rigid.
    let p = write(json!([{"file_path": "a", "transform_matrix": good},
                         {"file_path": "gone", "transform_matrix": good}]));
    let s = line(&p);
    assert!(
        s.contains("frames[1] (gone)") && s.contains("missing image"),
        "{s}"
    );
    let p = write(json!([{"file_path": "a", "transform_matrix": good},
                         {"file_path": "big", "transform_matrix": good}]));
    let s = line(&p);
    assert!(s.contains("frames[1] (big)") && s.contains("9 x 8"), "{s}");
    let p = write(json!([{"file_path": "junk", "transform_matrix": good}]));
    let s = line(&p);
    assert!(s.contains("frames[0] (junk)"), "{s}");
    let scaled = c2w(Vec3::new(0.0, -3.0, 1.0));
    let mut m: Vec<Vec<f64>> = serde_json::from_value(scaled).unwrap();
    m[0][0] *= 1.2;
    let p = write(json!([{"file_path": "a", "transform_matrix": m}]));
    let s = line(&p);
    assert!(
        s.contains("frames[0] (a)") && s.contains("not a rigid"),
        "{s}"
    );
}
