//! Closed-form [`SurfaceOracle`]s: the trainer's own test content (exact geometry and colour,
//! no mesh loader needed).

use glam::Vec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::oracle::SurfaceOracle;

/// A ball with a checkerboard in longitude and latitude (`checks` squares around the
/// equator) of two colours; `highlight` adds a view-dependent term (brighter where the view
/// direction grazes the surface), so a `lit` fit has something to learn.
#[derive(Debug, Clone)]
pub struct CheckerSphere {
    pub centre: Vec3,
    pub radius: f32,
    pub checks: u32,
    pub colours: [Vec3; 2],
    pub highlight: f32,
}

impl Default for CheckerSphere {
    fn default() -> Self {
        CheckerSphere {
            centre: Vec3::new(0.1, -0.05, 0.0),
            radius: 0.6,
            checks: 8,
            colours: [Vec3::new(0.9, 0.3, 0.1), Vec3::new(0.15, 0.35, 0.8)],
            highlight: 0.0,
        }
    }
}

impl CheckerSphere {
    /// The unlit base colour at the surface point nearest `p`.
    pub fn base(&self, p: Vec3) -> Vec3 {
        let n = (p - self.centre).normalize_or(Vec3::Z);
        let lon = n.y.atan2(n.x) / std::f32::consts::TAU + 0.5;
        let lat = n.z.clamp(-1.0, 1.0).asin() / std::f32::consts::PI + 0.5;
        let i = (lon * self.checks as f32).floor() as i32
            + (lat * self.checks as f32 / 2.0).floor() as i32;
        self.colours[i.rem_euclid(2) as usize]
    }
}

impl SurfaceOracle for CheckerSphere {
    fn bounds(&self) -> (Vec3, Vec3) {
        (
            self.centre - Vec3::splat(self.radius),
            self.centre + Vec3::splat(self.radius),
        )
    }

    fn signed_distance(&self, p: Vec3) -> f32 {
        (p - self.centre).length() - self.radius
    }

    fn colour(&self, p: Vec3, view_dir: Vec3) -> Vec3 {
        let n = (p - self.centre).normalize_or(Vec3::Z);
        let graze = 1.0 - n.dot(-view_dir).clamp(0.0, 1.0);
        (self.base(p) + Vec3::splat(self.highlight * graze * graze)).min(Vec3::ONE)
    }

    fn sample_surface(&self, rng: &mut ChaCha8Rng) -> Vec3 {
        // Uniform on the sphere: z uniform in [-1, 1], longitude uniform (Archimedes).
        let z: f32 = rng.gen_range(-1.0..1.0);
        let a: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        self.centre + self.radius * Vec3::new(r * a.cos(), r * a.sin(), z)
    }
}
