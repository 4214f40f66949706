//! CPU renderer: background, determinism, supersampling, skips, depth, colour modes and tone.
#![allow(clippy::needless_range_loop)]

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use nerf_asset_core::reference::sigmoid;
use nerf_asset_core::*;
use nerf_asset_cpu::{Cpu, CpuModel};
use nerf_asset_testkit::shapes::{random_asset, solid_box, Shapes, BOX_HI, BOX_VDEP_LOGIT};

fn box_shapes() -> Shapes {
    Shapes {
        levels: 2,
        table_size: 4096,
        features: 4,
        res: vec![1, 16],
        spatial: vec![24, 16],
        vdep: vec![24, 4],
        viewdir_pos_freq: 2,
        density_shape: [33, 33, 33],
        distance_shape: [17, 17, 17],
    }
}

fn prepare(asset: &Asset, c: &Conventions) -> CpuModel {
    Cpu::new().prepare(&Model::new(asset, c).unwrap()).unwrap()
}

fn options(asset: &Asset, background: [f32; 3]) -> RenderOptions {
    let mut o = RenderOptions::from_asset(asset);
    o.background = background;
    o
}

/// Camera on +X looking at the origin.
fn front_camera(w: u32, h: u32) -> Camera {
    Camera::look_at(Vec3::new(3.0, 0.0, 0.0), Vec3::ZERO, 40.0, w, h)
}

fn pixel(img: &Image, x: u32, y: u32) -> [f32; 4] {
    let i = ((y * img.width + x) * 4) as usize;
    img.rgba[i..i + 4].try_into().unwrap()
}

fn max_diff(a: &Image, b: &Image) -> f32 {
    a.rgba
        .iter()
        .zip(&b.rgba)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn rays_missing_the_box_are_exactly_background_and_renders_are_deterministic() {
    let asset = random_asset(&Shapes::small(), 61);
    let m = prepare(&asset, &Conventions::default());
    // Far camera: the box covers the middle of the image only.
    let cam = Camera::look_at(Vec3::new(6.0, 0.0, 0.0), Vec3::ZERO, 50.0, 37, 29);
    let o = options(&asset, [0.2, 0.4, 0.6]);
    let a = Cpu::new().render(&m, &cam, &o).unwrap();
    let b = Cpu::with_threads(1).unwrap().render(&m, &cam, &o).unwrap();
    assert_eq!(a.rgba, b.rgba, "thread count changes the image");
    assert_eq!(a.stats, b.stats);
    assert_eq!(a.stats.rays, 37 * 29);
    assert_eq!(pixel(&a, 0, 0), [0.2, 0.4, 0.6, 0.0]);
    assert_eq!(pixel(&a, 36, 28), [0.2, 0.4, 0.6, 0.0]);
    assert!(a.stats.samples_evaluated > 0);
    // The generic path agrees with the SIMD one within the section 14 pixel tolerance.
    let g = Cpu::new().without_simd().render(&m, &cam, &o).unwrap();
    assert!(max_diff(&a, &g) <= agreement::PIXEL_TOLERANCE);
}

#[test]
fn solid_box_skips_on_and_off_agree_and_colour_is_analytic() {
    let asset = solid_box(&box_shapes(), nerf_asset_core::reference::hash_vertex);
    let m = prepare(&asset, &Conventions::default());
    // An oblique view: no box face is parallel to the rays (grazing rays would collect
    // the sub-threshold density that occupancy skipping drops, SEMANTICS.md section 9).
    let oblique = Camera::orbit(
        &OrbitParams {
            dist: 3.0,
            elev: 35.0,
            azim: 315.0,
            lookat: [0.0; 3],
            fov_deg: 40.0,
        },
        48,
        48,
    );
    let mut o = options(&asset, [1.0, 1.0, 1.0]);
    o.depth = true;
    let skip = Cpu::new().render(&m, &oblique, &o).unwrap();
    let mut brute_o = o.clone();
    brute_o.distance_skip = false;
    brute_o.occupancy_skip = false;
    let brute = Cpu::new().render(&m, &oblique, &brute_o).unwrap();
    let d = max_diff(&skip, &brute);
    assert!(
        d <= agreement::PIXEL_TOLERANCE,
        "skips change the image by {d}"
    );
    assert!(skip.stats.samples_evaluated * 5 < brute.stats.samples_evaluated);
    assert!(skip.stats.skipped_distance > 0 && skip.stats.skipped_occupancy > 0);
    for only in [(true, false), (false, true)] {
        let mut oo = o.clone();
        (oo.distance_skip, oo.occupancy_skip) = only;
        let one = Cpu::new().render(&m, &oblique, &oo).unwrap();
        assert!(max_diff(&one, &brute) <= 2.0 / 255.0, "{only:?}");
    }
    // Corners see only empty space: background exactly with skips, alpha 0, depth 0.
    assert_eq!(pixel(&skip, 0, 0), [1.0, 1.0, 1.0, 0.0]);
    assert_eq!(skip.depth.as_ref().unwrap()[0], 0.0);
    let skip = Cpu::new().render(&m, &front_camera(49, 49), &o).unwrap();
    // Centre pixel (exactly on the axis): the +x face at u = (0.7.., 0.5, 0.5):
    // g = b = sigmoid(0) + sigmoid(-2).
    let c = pixel(&skip, 24, 24);
    let want = sigmoid(0.0) + sigmoid(BOX_VDEP_LOGIT);
    assert!((c[1] - want).abs() < 3.0 / 255.0, "{c:?} vs {want}");
    assert!((c[2] - want).abs() < 3.0 / 255.0, "{c:?} vs {want}");
    // r sees u.x just outside 0.7: sigmoid(4 * 0.2) + spec, slightly more.
    let r0 = sigmoid(4.0 * (BOX_HI - 0.5)) + sigmoid(BOX_VDEP_LOGIT);
    assert!(
        c[0] >= r0 - 2.0 / 255.0 && c[0] < r0 + 0.05,
        "{c:?} vs {r0}"
    );
    assert!(c[3] > 254.0 / 255.0);
    // Depth: the face is at x = 2 * 0.7 - 1 = 0.4, 2.6 from the eye; the shell adds < 0.07.
    let depth = skip.depth.as_ref().unwrap()[24 * 49 + 24];
    assert!(depth > 2.53 && depth < 2.605, "{depth}");
}

#[test]
fn supersampling_is_the_mean_of_the_strata() {
    let asset = solid_box(&box_shapes(), nerf_asset_core::reference::hash_vertex);
    let m = prepare(&asset, &Conventions::default());
    let mut o = options(&asset, [0.0, 0.0, 0.0]);
    let fine = Cpu::new().render(&m, &front_camera(40, 30), &o).unwrap();
    o.spp = 4;
    let ss = Cpu::new().render(&m, &front_camera(20, 15), &o).unwrap();
    assert_eq!(ss.stats.rays, 20 * 15 * 4);
    for y in 0..15 {
        for x in 0..20 {
            let got = pixel(&ss, x, y);
            // Strata in order (0,0), (1,0), (0,1), (1,1) are the 2x2 block of the fine image.
            let mut want = [0.0f32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let p = pixel(&fine, 2 * x + dx, 2 * y + dy);
                for c in 0..4 {
                    want[c] += p[c];
                }
            }
            assert_eq!(got, want.map(|v| v / 4.0), "pixel {x} {y}");
        }
    }
    o.spp = 3;
    assert!(Cpu::new().render(&m, &front_camera(4, 4), &o).is_err());
}

#[test]
fn tone_is_identity_at_defaults_and_scales_otherwise() {
    let asset = solid_box(&box_shapes(), nerf_asset_core::reference::hash_vertex);
    let m = prepare(&asset, &Conventions::default());
    let cam = front_camera(24, 24);
    let mut o = options(&asset, [0.0, 0.0, 0.0]);
    (o.exposure, o.gamma, o.color_temperature) = (0.0, 2.2, 6500.0);
    let base = Cpu::new().render(&m, &cam, &o).unwrap();
    // Any gamma is the identity at exposure 0 and 6500 K.
    o.gamma = 1.0;
    assert_eq!(Cpu::new().render(&m, &cam, &o).unwrap().rgba, base.rgba);
    for (x, g, t) in [
        (-1.0f32, 2.2f32, 6500.0f32),
        (-0.5, 1.0, 3000.0),
        (-0.3, 2.2, 10000.0),
    ] {
        (o.exposure, o.gamma, o.color_temperature) = (x, g, t);
        let img = Cpu::new().render(&m, &cam, &o).unwrap();
        let scale = Tone::new(x, g, t).scale;
        for (i, (got, b)) in img.rgba.iter().zip(&base.rgba).enumerate() {
            let c = i % 4;
            let want = if c == 3 {
                *b
            } else {
                (b * scale[c]).clamp(0.0, 1.0)
            };
            assert!((got - want).abs() < 1e-5, "{x} {g} {t}: {got} vs {want}");
        }
    }
    // A warm light setting (3000 K) is corrected towards blue.
    let s = Tone::new(0.0, 2.2, 3000.0).scale;
    assert!(s[2] > s[0]);
    o.gamma = 0.0;
    assert!(Cpu::new().render(&m, &cam, &o).is_err());
}

#[test]
fn colour_modes_and_split_change_only_the_colour() {
    let mut asset = solid_box(&box_shapes(), nerf_asset_core::reference::hash_vertex);
    let cam = front_camera(25, 25);
    let o = options(&asset, [0.0, 0.0, 0.0]);
    let render = |asset: &Asset, mode: ColorMode| {
        let c = Conventions {
            color_mode: mode,
            ..Conventions::default()
        };
        Cpu::new().render(&prepare(asset, &c), &cam, &o).unwrap()
    };
    let add = render(&asset, ColorMode::Additive);
    let logit = render(&asset, ColorMode::LogitSum);
    let deferred = render(&asset, ColorMode::Deferred);
    // Constant spec and no clamping: deferred equals additive up to rounding.
    assert!(max_diff(&add, &deferred) < 1e-4);
    assert!(max_diff(&add, &logit) > 0.05);
    // Alpha (and so where the box is) does not depend on the colour mode.
    for (a, l) in add.rgba.chunks(4).zip(logit.rgba.chunks(4)) {
        assert_eq!(a[3], l[3]);
    }
    // logit_sum centre: g = sigmoid(0 + (-2)).
    let g = pixel(&logit, 12, 12)[1];
    assert!((g - sigmoid(BOX_VDEP_LOGIT)).abs() < 2.0 / 255.0, "{g}");
    // Without split, every mode is the vdep colour alone: sigmoid(-2) in every channel.
    asset.optional.split_diffuse_vdep = Some(false);
    for mode in [
        ColorMode::Additive,
        ColorMode::LogitSum,
        ColorMode::Deferred,
    ] {
        let p = pixel(&render(&asset, mode), 12, 12);
        for c in 0..3 {
            assert!(
                (p[c] - sigmoid(BOX_VDEP_LOGIT)).abs() < 2.0 / 255.0,
                "{mode:?} {p:?}"
            );
        }
    }
}

#[test]
fn progress_reports_every_tile() {
    let asset = random_asset(&Shapes::small(), 71);
    let m = prepare(&asset, &Conventions::default());
    let cam = front_camera(40, 20);
    let calls = AtomicUsize::new(0);
    let last = AtomicUsize::new(0);
    let progress = |done: usize, total: usize| {
        calls.fetch_add(1, Ordering::Relaxed);
        last.fetch_max(done, Ordering::Relaxed);
        assert_eq!(total, 40 * 20);
    };
    let control = Control::new().progress(&progress);
    let img = Cpu::new()
        .render_controlled(&m, &cam, &options(&asset, [0.0; 3]), &control)
        .unwrap();
    assert_eq!(img.rgba.len(), 40 * 20 * 4);
    // One report per tile of 16 x 16 pixels, counting pixels.
    assert_eq!(
        calls.load(Ordering::Relaxed),
        nerf_asset_cpu::tile_count(40, 20)
    );
    assert_eq!(last.load(Ordering::Relaxed), 40 * 20);
}
