//! The seam between the sources of supervision and the distillation: what a mesh (or any
//! analytic shape) tells the trainer about itself.
//!
//! A trait rather than a mesh type, so the distillation loop is tested on closed-form shapes
//! (a textured sphere, a box) whose exact answers are known, and the mesh loader (glTF/OBJ,
//! a BVH) implements it beside them.

use glam::Vec3;
use rand_chacha::ChaCha8Rng;

/// What a surface tells the distillation, in the asset frame (Z-up, SEMANTICS.md section 2).
///
/// `Sync`: the trainer queries it from rayon workers.
pub trait SurfaceOracle: Sync {
    /// The axis-aligned bounds of the surface, `(min, max)`.
    fn bounds(&self) -> (Vec3, Vec3);
    /// Signed distance to the surface: negative inside.
    fn signed_distance(&self, p: Vec3) -> f32;
    /// Display-referred (sRGB-encoded, SEMANTICS.md section 11) colour of the surface point
    /// nearest `p`, as seen along the unit direction `view_dir` (camera towards the point).
    fn colour(&self, p: Vec3, view_dir: Vec3) -> Vec3;
    /// An area-weighted random point on the surface.
    fn sample_surface(&self, rng: &mut ChaCha8Rng) -> Vec3;
    /// `signed_distance(p)` and, when its magnitude is below `colour_within`,
    /// `colour(p, view_dir)`: what the distillation asks of each sample, in one call so an
    /// oracle can find the nearest surface point once for both (the same values as the two
    /// calls).
    fn distance_and_colour(
        &self,
        p: Vec3,
        view_dir: Vec3,
        colour_within: f32,
    ) -> (f32, Option<Vec3>) {
        let sd = self.signed_distance(p);
        let colour = (sd.abs() < colour_within).then(|| self.colour(p, view_dir));
        (sd, colour)
    }
}
