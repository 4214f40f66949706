//! The distillation end to end on a closed-form oracle: the trainer's inference equals the
//! engine's query of the exported asset, and a short fit of a checkered ball exports an asset
//! that validates, has a consistent density grid and renders like the ball.

use glam::Vec3;

use nerf_asset::{Conventions, Engine};
use nerf_asset_fit::analytic::CheckerSphere;
use nerf_asset_fit::distill::{self, Appearance, Budget, FitControl, FitOptions};
use nerf_asset_fit::export::{self, ExportOptions};
use nerf_asset_fit::kernels::predict;
use nerf_asset_fit::net::Preset;
use nerf_asset_fit::SurfaceOracle;
use nerf_asset_tools::check_density::{check_density, CheckOptions};

fn options(steps: u64, appearance: Appearance) -> FitOptions {
    let mut o = FitOptions::preset(Preset::Small);
    o.budget = Budget::Steps(steps);
    o.appearance = appearance;
    o.batch = 1 << 12;
    o.density_shape = [64; 3];
    o.distance_shape = [32; 3];
    o
}

#[test]
fn trainer_inference_equals_the_engine_query_of_the_export() {
    let ball = CheckerSphere {
        highlight: 0.3,
        ..CheckerSphere::default()
    };
    let opt = options(20, Appearance::Lit);
    let (mut net, frame, _) = distill::train(&ball, &opt, &FitControl::default()).unwrap();
    // The asset stores the table in f16: compare on the values it stores.
    for v in &mut net.table {
        *v = half::f16::from_f32(*v).to_f32();
    }
    let eo = ExportOptions {
        bbox_min: frame.bbox_min,
        bbox_max: frame.bbox_max,
        content_min: frame.content_min,
        content_max: frame.content_max,
        background: [1.0; 3],
        density_shape: [16; 3],
        distance_shape: [16; 3],
        cancel: None,
    };
    let asset = export::export(&net, &eo, &mut |_| {}).unwrap();
    let pts: Vec<Vec3> = (0..500)
        .map(|i| {
            let t = i as f32 / 500.0;
            Vec3::new((t * 37.0).sin(), (t * 23.0).cos(), 2.0 * t - 1.0) * 0.7
        })
        .collect();
    let dirs: Vec<Vec3> = (0..500)
        .map(|i| Vec3::new(1.0, (i as f32).sin(), (i as f32 * 0.3).cos()).normalize())
        .collect();
    let (s, c) = predict(&net, &pts, &dirs);
    let mut scene = Engine::cpu()
        .prepare(&asset, &Conventions::default())
        .unwrap();
    let q = scene.query(&pts, Some(&dirs)).unwrap();
    let so = net.shape.spatial_out();
    assert_eq!(q.spatial_stride, so);
    // SEMANTICS.md section 14: MLP outputs within 1e-4 + 1e-4 |x|.
    for (a, b) in s.iter().zip(&q.spatial) {
        assert!((a - b).abs() <= 1e-4 + 1e-4 * b.abs(), "spatial {a} vs {b}");
    }
    for (a, b) in c.iter().zip(&q.color) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() <= 1e-4, "colour {a:?} vs {b:?}");
        }
    }
}

/// Ray-casts the ball itself at the scene's default camera (SEMANTICS.md section 10).
fn reference(ball: &CheckerSphere, cam: &nerf_asset::core::Camera) -> Vec<[f32; 4]> {
    let mut out = Vec::new();
    for py in 0..cam.height {
        for px in 0..cam.width {
            let d = cam.ray_dir(px as f32 + 0.5, py as f32 + 0.5);
            let oc = cam.eye - ball.centre;
            let b = oc.dot(d);
            let disc = b * b - (oc.length_squared() - ball.radius * ball.radius);
            if disc < 0.0 {
                out.push([1.0, 1.0, 1.0, 0.0]);
            } else {
                let t = -b - disc.sqrt();
                let c = ball.colour(cam.eye + t * d, d);
                out.push([c.x, c.y, c.z, 1.0]);
            }
        }
    }
    out
}

#[test]
fn a_short_fit_of_a_checkered_ball_validates_and_renders_like_the_ball() {
    let ball = CheckerSphere::default();
    let opt = options(300, Appearance::Unlit);
    let (asset, report) = distill::fit_surface(&ball, &opt, &FitControl::default()).unwrap();
    assert_eq!(report.steps, 300);
    let v = nerf_asset::format::validate_asset(&asset, 0);
    assert!(!v.has_errors(), "{:?}", v.errors().collect::<Vec<_>>());
    let cpu = Engine::cpu();
    let d = check_density(
        cpu.backend(),
        &asset,
        &Conventions::default(),
        &CheckOptions::default(),
    )
    .unwrap();
    assert!(d.consistent, "{d:?}");

    let mut scene = Engine::cpu()
        .prepare(&asset, &Conventions::default())
        .unwrap();
    let cam = scene.default_camera(64, 64);
    let img = scene.render_default(64, 64).unwrap();
    let want = reference(&ball, &cam);
    let (mut se, mut alpha_wrong) = (0.0f64, 0);
    for (i, w) in want.iter().enumerate() {
        let got = &img.rgba[i * 4..i * 4 + 4];
        for c in 0..3 {
            se += ((got[c] - w[c]) as f64).powi(2);
        }
        alpha_wrong += ((got[3] - w[3]).abs() > 0.5) as usize;
    }
    let psnr = -10.0 * (se / (want.len() * 3) as f64).log10();
    eprintln!("psnr {psnr:.2} dB, alpha wrong {alpha_wrong}, report {report:?}");
    assert!(
        alpha_wrong <= 40,
        "{alpha_wrong} pixels of 4096 have the wrong coverage"
    );
    assert!(psnr >= 23.0, "PSNR {psnr:.2} dB");
}
