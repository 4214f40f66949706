//! The mesh oracle on the procedural sphere: closest points against brute force, the inside
//! test, ray casts, surface samples, and both appearances.

use glam::{Vec3, Vec4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::mesh::{linear_to_srgb, srgb_to_linear, Mesh};
use crate::procedural::{checker_sphere, CHECKER_A};

const R: f32 = 0.75;

fn oracle(appearance: Appearance) -> MeshOracle {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.glb");
    std::fs::write(&path, checker_sphere(R, 24, 48).to_glb()).unwrap();
    MeshOracle::new(Mesh::open(&path).unwrap(), appearance)
}

/// Largest gap between the tessellated sphere and the true one.
const TESS: f32 = 0.01;

#[test]
fn closest_point_matches_brute_force() {
    let o = oracle(Appearance::Unlit);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..300 {
        let p = Vec3::new(
            rng.gen_range(-1.5..1.5),
            rng.gen_range(-1.5..1.5),
            rng.gen_range(-1.5..1.5),
        );
        let c = o.closest(p);
        let mut best = f32::INFINITY;
        for t in 0..o.mesh().triangles.len() {
            let [a, b, cc] = o.mesh().corners(t);
            best = best.min(closest_on_triangle(p, a, b, cc).0.distance(p));
        }
        assert!(
            (c.distance - best).abs() < 1e-6,
            "{p}: {} vs {best}",
            c.distance
        );
        // The barycentrics reproduce the point.
        let [a, b, cc] = o.mesh().corners(c.tri);
        assert!((a * c.bary.x + b * c.bary.y + cc * c.bary.z - c.point).length() < 1e-5);
        assert!((c.distance - (p.length() - R).abs()).abs() < TESS);
    }
}

#[test]
fn signed_distance_is_negative_exactly_inside() {
    let o = oracle(Appearance::Unlit);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut checked = 0;
    for _ in 0..2000 {
        let p = Vec3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        if (p.length() - R).abs() < TESS {
            continue;
        }
        let sd = o.signed_distance(p);
        assert_eq!(sd < 0.0, p.length() < R, "{p}: {sd}");
        checked += 1;
    }
    assert!(checked > 1800);
    // On the axes, where rays meet vertices and edges of the UV sphere.
    assert!(o.inside(Vec3::ZERO));
    assert!(o.inside(Vec3::new(0.0, 0.0, 0.7)));
    assert!(!o.inside(Vec3::new(0.0, 0.0, 0.8)));
    assert_eq!(o.bounds().1.z, R);
}

#[test]
fn ray_casts_hit_the_sphere_where_it_is() {
    let o = oracle(Appearance::Unlit);
    let h = o
        .ray_cast(Vec3::new(0.0, -3.0, 0.0), Vec3::Y, 0.0, f32::INFINITY)
        .unwrap();
    assert!((h.t - (3.0 - R)).abs() < TESS, "{}", h.t);
    assert!(o
        .ray_cast(Vec3::new(0.0, -3.0, 0.0), -Vec3::Y, 0.0, f32::INFINITY)
        .is_none());
    assert!(o
        .ray_cast(Vec3::new(0.0, -3.0, 2.0), Vec3::Y, 0.0, f32::INFINITY)
        .is_none());
    // From inside, the far wall.
    let h = o.ray_cast(Vec3::ZERO, Vec3::X, 0.0, f32::INFINITY).unwrap();
    assert!((h.t - R).abs() < TESS);
    assert!(o.ray_cast(Vec3::ZERO, Vec3::X, 0.0, 0.5).is_none());
}

#[test]
fn surface_samples_are_on_the_surface_and_spread_by_area() {
    let o = oracle(Appearance::Unlit);
    let area = 4.0 * std::f64::consts::PI * (R as f64).powi(2);
    assert!((o.area() - area).abs() / area < 0.02, "{}", o.area());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut mean = Vec3::ZERO;
    let mut upper = 0;
    let n = 4000;
    for _ in 0..n {
        let p = o.sample_surface(&mut rng);
        assert!(o.closest(p).distance < 1e-5);
        mean += p;
        upper += (p.z > 0.0) as usize;
    }
    mean /= n as f32;
    assert!(mean.length() < 0.05, "{mean}");
    // Area-weighted: half the points above the equator (a per-triangle pick would crowd the poles equally too,
    // so test a band: |z| < R/2 holds half the area of a sphere).
    assert!((upper as f32 / n as f32 - 0.5).abs() < 0.05);
    let mut band = 0;
    for _ in 0..n {
        band += (o.sample_surface(&mut rng).z.abs() < R / 2.0) as usize;
    }
    assert!((band as f32 / n as f32 - 0.5).abs() < 0.05, "{band}");
}

#[test]
fn unlit_colour_is_the_texture_exactly() {
    let o = oracle(Appearance::Unlit);
    // Texel (4, 4) of the 64 x 32 texture: u = 4.5 / 64, v = 4.5 / 32 (inside one checker
    // square, away from its edges): phi = u * tau, theta = v * pi, in glTF then asset axes.
    let (u, v) = (4.5f32 / 64.0, 4.5f32 / 32.0);
    let (phi, theta) = (u * std::f32::consts::TAU, v * std::f32::consts::PI);
    let g = Vec3::new(
        theta.sin() * phi.cos(),
        theta.cos(),
        -theta.sin() * phi.sin(),
    );
    let p = crate::mesh::gltf_to_asset(g) * R;
    let c = o.colour(p * 1.05, -p.normalize());
    let want = Vec3::from_array(CHECKER_A.map(|x| x as f32 / 255.0));
    assert!((c - want).abs().max_element() < 1e-4, "{c} vs {want}");
    // And independent of the view.
    assert_eq!(c, o.colour(p * 1.05, Vec3::X));
}

#[test]
fn lit_highlights_move_with_the_camera() {
    let o = oracle(Appearance::Lit);
    let l = LightRig::STANDARD.to_light;
    let p = l * R;
    // Looking straight down the reflection of the light: a highlight.
    let head_on = o.colour(p, -l);
    let grazing = o.colour(
        p,
        -(l.cross(Vec3::Z).normalize() * 0.9 + l * 0.1).normalize(),
    );
    assert!(head_on.x > grazing.x + 0.05, "{head_on} vs {grazing}");
    assert_eq!(o.appearance(), Appearance::Lit);
}

#[test]
fn light_rig_terms() {
    let rig = LightRig::STANDARD;
    assert!((rig.to_light.length() - 1.0).abs() < 1e-6);
    let n = rig.to_light;
    // Facing away from the light: ambient only.
    let side = n.any_orthonormal_vector();
    let c = rig.shade(Vec3::ONE, 0.0, 1.0, side, side);
    assert!(
        (c - Vec3::splat(rig.ambient)).abs().max_element() < 1e-6,
        "{c}"
    );
    // Rough white dielectric facing the light: ambient + light, plus a small specular.
    let c = rig.shade(Vec3::ONE, 0.0, 1.0, n, n);
    assert!(
        c.x >= rig.ambient + rig.light && c.x < rig.ambient + rig.light + 0.1,
        "{c}"
    );
    // A metal has no diffuse term: black metal is (nearly) black off the highlight.
    let c = rig.shade(Vec3::ZERO, 1.0, 0.3, side, side);
    assert!(c.max_element() < 1e-6);
    assert!((linear_to_srgb(srgb_to_linear(0.3)) - 0.3).abs() < 1e-6);
    let _ = Vec4::ONE;
}

#[test]
fn answers_through_the_surface_oracle_seam() {
    use crate::oracle::SurfaceOracle;
    let o = oracle(Appearance::Unlit);
    let s: &dyn SurfaceOracle = &o;
    assert_eq!(s.bounds(), o.bounds());
    assert!(s.signed_distance(Vec3::ZERO) < -R + TESS);
    assert!((s.signed_distance(Vec3::new(0.0, 0.0, 2.0)) - (2.0 - R)).abs() < 1e-5);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let p = s.sample_surface(&mut rng);
    assert!(s.signed_distance(p).abs() < 1e-5);
    assert_eq!(s.colour(p, Vec3::X), o.colour(p, Vec3::X));
}

#[test]
fn distance_and_colour_is_the_two_queries_in_one() {
    use crate::oracle::SurfaceOracle;
    for appearance in [Appearance::Unlit, Appearance::Lit] {
        let o = oracle(appearance);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut coloured, mut plain) = (0, 0);
        for _ in 0..400 {
            let p = Vec3::new(
                rng.gen_range(-1.2..1.2),
                rng.gen_range(-1.2..1.2),
                rng.gen_range(-1.2..1.2),
            );
            let d = Vec3::new(rng.gen_range(-1.0..1.0), 0.3, rng.gen_range(-1.0..1.0)).normalize();
            let (sd, colour) = o.distance_and_colour(p, d, 0.1);
            let want = o.signed_distance(p);
            assert_eq!(sd.to_bits(), want.to_bits(), "{p}");
            match colour {
                Some(c) => {
                    assert!(want.abs() < 0.1);
                    assert_eq!(c, o.colour(p, d), "{p}");
                    coloured += 1;
                }
                None => {
                    assert!(want.abs() >= 0.1);
                    plain += 1;
                }
            }
        }
        assert!(coloured > 20 && plain > 20, "{coloured} {plain}");
    }
}
