//! The mesh reference renderer and the engine line up at the same poses: the analytic
//! `two-spheres` asset and a tessellated mesh of the same two balls, rendered at the cameras of
//! a transforms.json, agree in silhouette and colour (and a wrong pose does not).

use glam::{Vec2, Vec3, Vec4};
use nerf_asset::{Conventions, Engine};
use nerf_asset_fit::eval::{dataset_views, evaluate_mesh, orbit_views};
use nerf_asset_fit::mesh::{gltf_to_asset, srgb_to_linear, Material, Mesh};
use nerf_asset_fit::procedural::checker_sphere;
use nerf_asset_fit::{Appearance, Dataset, MeshOracle};
use nerf_asset_testkit::poses::c2w_towards_origin as c2w;
use nerf_asset_tools::synth::analytic::TWO_SPHERES;
use nerf_asset_tools::synth::{synthesize, AnalyticKind, SynthKind, SynthSpec};
use serde_json::json;

/// The two balls of the analytic scene as one mesh, each its display colour, unlit.
fn two_spheres_mesh() -> Mesh {
    let unit = checker_sphere(1.0, 48, 96);
    let mut m = Mesh {
        source: "two-spheres (procedural)".into(),
        positions: Vec::new(),
        normals: Vec::new(),
        uvs: [Vec::new(), Vec::new()],
        colours: Vec::new(),
        triangles: Vec::new(),
        tri_material: Vec::new(),
        materials: Vec::new(),
        textures: Vec::new(),
    };
    for (k, b) in TWO_SPHERES.iter().enumerate() {
        let base = m.positions.len() as u32;
        for p in &unit.positions {
            m.positions
                .push(gltf_to_asset(Vec3::from_array(*p)) * b.radius + Vec3::from_array(b.center));
        }
        for t in unit.indices.chunks_exact(3) {
            m.triangles.push([t[0] + base, t[1] + base, t[2] + base]);
            m.tri_material.push(k as u32);
        }
        let c = b.color.map(srgb_to_linear);
        m.materials.push(Material {
            base_colour: Vec4::new(c[0], c[1], c[2], 1.0),
            ..Material::default()
        });
    }
    let n = m.positions.len();
    m.uvs = [vec![Vec2::ZERO; n], vec![Vec2::ZERO; n]];
    m.colours = vec![Vec4::ONE; n];
    m
}

#[test]
fn reference_and_engine_line_up_at_dataset_poses() {
    let spec = SynthSpec::new(SynthKind::Analytic(AnalyticKind::TwoSpheres), false);
    let (asset, _) = synthesize(nerf_asset::Engine::cpu().backend(), &spec, &mut |_| {}).unwrap();
    let mut scene = Engine::cpu()
        .prepare(&asset, &Conventions::default())
        .unwrap();
    let oracle = MeshOracle::new(two_spheres_mesh(), Appearance::Unlit);

    let dir = tempfile::tempdir().unwrap();
    let eyes = [
        Vec3::new(3.0, -1.0, 1.2),
        Vec3::new(-2.0, -2.5, 0.5),
        Vec3::new(0.5, 3.0, 2.5),
    ];
    let frames: Vec<_> = eyes
        .iter()
        .enumerate()
        .map(|(i, e)| json!({"file_path": format!("./test/r_{i}"), "transform_matrix": c2w(*e)}))
        .collect();
    let path = dir.path().join("transforms.json");
    std::fs::write(
        &path,
        json!({"camera_angle_x": 0.6, "w": 128, "h": 128, "frames": frames}).to_string(),
    )
    .unwrap();
    let ds = Dataset::open(&path).unwrap();
    let views = dataset_views(&ds, None).unwrap();
    assert_eq!(views[2].name, "r_2");

    let options = scene.default_options();
    let report = evaluate_mesh(&mut scene, &oracle, &views, &options, true).unwrap();
    for (v, (ours, theirs)) in report.views.iter().zip(&report.images) {
        // Silhouettes: the analytic shell is a little wider than the surface (its density
        // ramps up just outside it), so the engine may cover a rim the mesh does not, but not
        // the reverse, and the coverage centroids (which a dilation does not move, and a
        // misaligned camera would) agree within a fifth of a pixel.
        let n = (ours.width * ours.height) as usize;
        let w = ours.width as usize;
        let alpha = |img: &nerf_asset::Image, i: usize| img.rgba[i * 4 + 3];
        let covered = (0..n).filter(|&i| alpha(theirs, i) > 0.5).count();
        let only_theirs = (0..n)
            .filter(|&i| alpha(theirs, i) > 0.5 && alpha(ours, i) <= 0.5)
            .count();
        let only_ours = (0..n)
            .filter(|&i| alpha(ours, i) > 0.5 && alpha(theirs, i) <= 0.5)
            .count();
        let centroid = |img: &nerf_asset::Image| {
            let (mut s, mut m) = (Vec2::ZERO, 0.0);
            for i in 0..n {
                let a = alpha(img, i);
                s += a * Vec2::new((i % w) as f32, (i / w) as f32);
                m += a;
            }
            s / m
        };
        let shift = centroid(ours) - centroid(theirs);
        eprintln!(
            "{}: psnr {:.2} ssim {:.4} covered {covered} only ours {only_ours} only theirs {only_theirs} centroid shift {shift}",
            v.name, v.psnr, v.ssim
        );
        assert!(
            covered > n / 50,
            "{}: the balls should be in view ({covered} pixels)",
            v.name
        );
        assert!(
            only_theirs * 100 <= covered,
            "{}: {only_theirs} of {covered} mesh pixels uncovered",
            v.name
        );
        assert!(
            only_ours * 100 <= covered * 6,
            "{}: {only_ours} extra pixels of {covered}",
            v.name
        );
        assert!(
            shift.length() < 0.2,
            "{}: centroids differ by {shift}",
            v.name
        );
        // Measured 27.6-29.9 dB, SSIM 0.976-0.985 at 128 x 128 (the rim of the analytic shell).
        assert!(v.psnr > 24.0 && v.ssim > 0.9, "{v:?}");
    }

    // A wrong pose (the camera turned half around the scene) scores far worse.
    let orbit = scene.default_orbit();
    let a = orbit_views(&orbit, 2, 64, 64);
    let ro = nerf_asset_fit::ReferenceOptions {
        spp: 1,
        background: options.background,
    };
    let bad = nerf_asset_fit::eval::evaluate(&mut scene, &a, &options, false, |v| {
        let cam = if v.name == a[0].name {
            a[1].camera
        } else {
            a[0].camera
        };
        Ok(nerf_asset_fit::render_reference(&oracle, &cam, &ro)?)
    })
    .unwrap();
    let good = evaluate_mesh(&mut scene, &oracle, &a, &options, false).unwrap();
    assert!(
        good.mean_psnr() > bad.mean_psnr() + 6.0,
        "{} vs {}",
        good.mean_psnr(),
        bad.mean_psnr()
    );
}
