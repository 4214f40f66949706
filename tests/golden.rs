//! Golden images of the CPU renderer on the analytic synthetic assets (issue 4 item 5):
//! silhouette IoU, interior and background colours, two-spheres placement from several
//! azimuths, skips on vs off, and the tone identities. Failures write
//! `<case>-actual.png`, `-expected.png` and `-difference.png` under `target/tmp/golden/`.

use std::path::PathBuf;
use std::sync::OnceLock;

use nerf_asset_core::{
    resolve_orbit, Backend, Camera, CameraRequest, Conventions, Image, Model, RenderOptions, Tone,
    Vec3,
};
use nerf_asset_cpu::{Cpu, CpuModel};
use nerf_asset_format::Asset;
use nerf_asset_tools::images::{write_comparison, FloatImage};
use nerf_asset_tools::synth::analytic::{SPHERE_COLOR, SPHERE_RADIUS, TWO_SPHERES};
use nerf_asset_tools::synth::{synthesize, AnalyticKind, SynthKind, SynthSpec};

const SIDE: u32 = 128;

fn build(kind: AnalyticKind) -> Asset {
    let spec = SynthSpec::new(SynthKind::Analytic(kind), false);
    synthesize(&Cpu::new(), &spec, &mut |_| {})
        .expect("synthesize")
        .0
}

/// The baked small analytic assets, built once for the whole test binary.
fn asset(kind: AnalyticKind) -> &'static (Asset, CpuModel) {
    static SPHERE: OnceLock<(Asset, CpuModel)> = OnceLock::new();
    static TWO: OnceLock<(Asset, CpuModel)> = OnceLock::new();
    let cell = match kind {
        AnalyticKind::TwoSpheres => &TWO,
        _ => &SPHERE,
    };
    cell.get_or_init(|| {
        let a = build(kind);
        let m = Cpu::new()
            .prepare(&Model::new(&a, &Conventions::default()).expect("model"))
            .expect("prepare");
        (a, m)
    })
}

fn camera(asset: &Asset, azim: Option<f32>, elev: Option<f32>) -> Camera {
    let req = CameraRequest {
        azim,
        elev,
        width: SIDE,
        height: SIDE,
        ..CameraRequest::default()
    };
    let (p, _) = resolve_orbit(asset, &req);
    Camera::orbit(&p, SIDE, SIDE)
}

fn out_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("golden")
}

/// Writes the comparison triple for `case` and returns where, for the panic message.
fn save(case: &str, actual: &[f32], expected: &[f32], channels: usize) -> String {
    let img = |data| FloatImage {
        width: SIDE,
        height: SIDE,
        channels,
        data,
    };
    match write_comparison(&out_dir(), case, img(actual), img(expected), 8.0 / 255.0) {
        Ok(f) => format!("see {}", f.difference.display()),
        Err(e) => format!("(could not write comparison images: {e})"),
    }
}

fn rgb(img: &Image) -> Vec<f32> {
    img.rgba.chunks(4).flat_map(|p| p[..3].to_vec()).collect()
}

/// First hit of the ray with a ball: `(t, closest-approach distance from the centre)`.
fn ray_ball(o: Vec3, d: Vec3, c: Vec3, r: f32) -> (Option<f32>, f32) {
    let oc = o - c;
    let b = oc.dot(d);
    let closest = (oc.length_squared() - b * b).max(0.0).sqrt();
    let disc = b * b - (oc.length_squared() - r * r);
    let t = (disc >= 0.0).then(|| -b - disc.sqrt()).filter(|t| *t > 0.0);
    (t, closest)
}

fn pixel_ray(cam: &Camera, x: u32, y: u32) -> Vec3 {
    cam.ray_dir(x as f32 + 0.5, y as f32 + 0.5)
}

#[test]
fn sphere_silhouette_interior_and_background() {
    let (a, m) = asset(AnalyticKind::Sphere);
    let cam = camera(a, None, None);
    let o = RenderOptions::from_asset(a);
    let img = Cpu::new().render(m, &cam, &o).unwrap();
    let bg = o.background;
    let (mut inter, mut union) = (0usize, 0usize);
    let mut want_mask = Vec::new();
    let mut got_mask = Vec::new();
    let mut expected = Vec::new();
    let (mut worst_in, mut worst_bg) = (0.0f32, 0.0f32);
    for y in 0..SIDE {
        for x in 0..SIDE {
            let d = pixel_ray(&cam, x, y);
            let (hit, closest) = ray_ball(cam.eye, d, Vec3::ZERO, SPHERE_RADIUS);
            let i = ((y * SIDE + x) * 4) as usize;
            let px = &img.rgba[i..i + 4];
            let (want, got) = (hit.is_some(), px[3] > 0.5);
            inter += (want && got) as usize;
            union += (want || got) as usize;
            want_mask.push(want as u8 as f32);
            got_mask.push(px[3]);
            let e = if hit.is_some() { SPHERE_COLOR } else { bg };
            expected.extend(e);
            // Interior: well inside the silhouette. Background: well outside.
            if closest < 0.9 * SPHERE_RADIUS {
                for c in 0..3 {
                    worst_in = worst_in.max((px[c] - SPHERE_COLOR[c]).abs());
                }
            } else if closest > 1.2 * SPHERE_RADIUS {
                for c in 0..3 {
                    worst_bg = worst_bg.max((px[c] - bg[c]).abs());
                }
            }
        }
    }
    let iou = inter as f64 / union as f64;
    if iou < 0.98 {
        let at = save("sphere-silhouette", &got_mask, &want_mask, 1);
        panic!("silhouette IoU {iou:.4} < 0.98, {at}");
    }
    if worst_in > 3.0 / 255.0 || worst_bg != 0.0 {
        let at = save("sphere-colour", &rgb(&img), &expected, 3);
        panic!(
            "interior off by {} / 255 (max 3), background off by {} / 255 (must be exact), {at}",
            worst_in * 255.0,
            worst_bg * 255.0
        );
    }
}

#[test]
fn two_spheres_colours_are_in_the_right_places_from_several_azimuths() {
    let (a, m) = asset(AnalyticKind::TwoSpheres);
    let o = RenderOptions::from_asset(a);
    for azim in [0.0f32, 90.0, 180.0, 270.0, 315.0] {
        let cam = camera(a, Some(azim), Some(30.0));
        let img = Cpu::new().render(m, &cam, &o).unwrap();
        let mut expected = Vec::new();
        let mut checked = [0usize; 2];
        let mut worst = (0.0f32, 0u32, 0u32);
        for y in 0..SIDE {
            for x in 0..SIDE {
                let d = pixel_ray(&cam, x, y);
                // Nearest ball along the ray, and whether the pixel is well inside its disc.
                let mut best: Option<(f32, usize, bool)> = None;
                for (k, b) in TWO_SPHERES.iter().enumerate() {
                    let (t, closest) = ray_ball(cam.eye, d, Vec3::from(b.center), b.radius);
                    if let Some(t) = t {
                        if best.is_none_or(|(bt, _, _)| t < bt) {
                            best = Some((t, k, closest < 0.8 * b.radius));
                        }
                    }
                }
                let e = best.map_or(o.background, |(_, k, _)| TWO_SPHERES[k].color);
                expected.extend(e);
                // Only pixels well inside the nearest disc and not near the other ball's edge.
                let Some((_, k, inside)) = best else { continue };
                let other = &TWO_SPHERES[1 - k];
                let (_, oc) = ray_ball(cam.eye, d, Vec3::from(other.center), other.radius);
                if !inside || (oc - other.radius).abs() < 0.1 * other.radius {
                    continue;
                }
                checked[k] += 1;
                let i = ((y * SIDE + x) * 4) as usize;
                for (c, &ec) in e.iter().enumerate().take(3) {
                    let err = (img.rgba[i + c] - ec).abs();
                    if err > worst.0 {
                        worst = (err, x, y);
                    }
                }
            }
        }
        assert!(
            checked[0] > 50 && checked[1] > 50,
            "azimuth {azim}: too few pixels checked {checked:?}"
        );
        if worst.0 > 3.0 / 255.0 {
            let at = save(&format!("two-spheres-azim{azim}"), &rgb(&img), &expected, 3);
            panic!(
                "azimuth {azim}: pixel ({}, {}) off by {} / 255 (max 3), {at}",
                worst.1,
                worst.2,
                worst.0 * 255.0
            );
        }
    }
}

#[test]
fn skips_on_and_off_agree_within_two_levels() {
    // Distance skip alone on both scenes: the jump is in whole steps (core
    // `ray::distance_jump`), so it keeps the brute-force sample positions even on these sharp
    // surfaces. Both skips on the sphere. On two-spheres the occupancy skip legitimately drops
    // the sub-tau shell (SEMANTICS.md section 9) along one grazing silhouette ray (3.9/255 at
    // 128x128), so that scene is checked with the distance skip only.
    let cases = [
        (AnalyticKind::Sphere, true),
        (AnalyticKind::Sphere, false),
        (AnalyticKind::TwoSpheres, false),
    ];
    for (kind, occupancy) in cases {
        let (a, m) = asset(kind);
        let cam = camera(a, Some(20.0), Some(25.0));
        let mut o = RenderOptions::from_asset(a);
        o.occupancy_skip = occupancy;
        let skip = Cpu::new().render(m, &cam, &o).unwrap();
        (o.distance_skip, o.occupancy_skip) = (false, false);
        let brute = Cpu::new().render(m, &cam, &o).unwrap();
        let worst = skip
            .rgba
            .iter()
            .zip(&brute.rgba)
            .map(|(s, b)| (s - b).abs())
            .fold(0.0f32, f32::max);
        if worst > nerf_asset_core::agreement::PIXEL_TOLERANCE {
            let name = format!("skips-{kind:?}-occupancy-{occupancy}");
            let at = save(&name, &rgb(&skip), &rgb(&brute), 3);
            panic!(
                "{kind:?} (occupancy skip {occupancy}): skips change a pixel by {} / 255, {at}",
                worst * 255.0
            );
        }
        assert!(
            skip.stats.samples_evaluated * 4 < brute.stats.samples_evaluated,
            "{kind:?}: skipping saves too little ({} vs {} samples)",
            skip.stats.samples_evaluated,
            brute.stats.samples_evaluated
        );
    }
}

#[test]
fn tone_identities_and_scaling() {
    let (a, m) = asset(AnalyticKind::Sphere);
    let cam = camera(a, None, None);
    let mut o = RenderOptions::from_asset(a);
    o.background = [0.0; 3];
    (o.exposure, o.gamma, o.color_temperature) = (0.0, 2.2, 6500.0);
    let base = Cpu::new().render(m, &cam, &o).unwrap();
    o.gamma = 1.7;
    let same = Cpu::new().render(m, &cam, &o).unwrap();
    assert_eq!(
        same.rgba, base.rgba,
        "exposure 0 at 6500 K must be the identity"
    );
    for (x, g, t) in [
        (1.0f32, 2.2f32, 6500.0f32),
        (-1.0, 2.2, 3000.0),
        (0.5, 1.0, 9000.0),
    ] {
        (o.exposure, o.gamma, o.color_temperature) = (x, g, t);
        let img = Cpu::new().render(m, &cam, &o).unwrap();
        let s = Tone::new(x, g, t).scale;
        let want: Vec<f32> = base
            .rgba
            .chunks(4)
            .flat_map(|p| [0, 1, 2].map(|c| (p[c] * s[c]).clamp(0.0, 1.0)))
            .collect();
        let got = rgb(&img);
        let worst = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (g - w).abs())
            .fold(0.0f32, f32::max);
        if worst > 1e-5 {
            let at = save(&format!("tone-x{x}-g{g}-t{t}"), &got, &want, 3);
            panic!("tone x={x} g={g} T={t}: off by {worst}, {at}");
        }
    }
    // Exposure +1 stop at gamma 2.2 brightens by 2^(1/2.2) where unclamped.
    assert!((Tone::new(1.0, 2.2, 6500.0).scale[1] - 2f32.powf(1.0 / 2.2)).abs() < 1e-6);
}
