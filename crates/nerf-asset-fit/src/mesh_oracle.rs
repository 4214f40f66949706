//! What a textured mesh tells the trainer and the reference renderer: closest points with
//! barycentrics, signed distance, ray casts, area-weighted surface samples and the surface
//! colour, all through one BVH (`obvhs`, built once).
//!
//! Inside test: **multi-ray parity**. Three rays in fixed, mutually skew directions count their
//! crossings; a point is inside when at least two of the three counts are odd. One ray that
//! grazes an edge or a vertex (counted twice or not at all) is outvoted, and a mesh with a
//! small hole misleads only the rays that pass through it. A generalized winding number would
//! be exact on such meshes but costs a pass over every triangle (or a hierarchy of dipoles)
//! per query; the trainer asks millions.
//!
//! Colour (display-referred, sRGB-encoded as the network stores it, SEMANTICS.md section 11):
//! [`Appearance::Unlit`] is the base colour exactly; [`Appearance::Lit`] is [`LightRig`],
//! computed in linear and then encoded.

use std::time::Duration;

use glam::{Vec2, Vec3, Vec3A, Vec4, Vec4Swizzles};
use obvhs::bvh2::builder::build_bvh2_from_tris;
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::mesh::linear_to_srgb;
use crate::mesh::{AlphaMode, Mesh};

/// Which colour the oracle reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Appearance {
    /// The base colour (`factor x texture x COLOR_0`), no lighting, no view dependence.
    #[default]
    Unlit,
    /// The fixed light rig of [`LightRig::STANDARD`].
    Lit,
}

/// One directional light plus ambient, shaded with Lambert diffuse and a GGX specular lobe
/// (Smith height-correlated visibility, Schlick Fresnel, `F0 = mix(0.04, base, metallic)`,
/// `alpha = roughness^2`), in linear RGB:
/// `c = base (1 - metallic) (ambient + light N.L) + light N.L pi D V F + ambient F0 metallic`.
/// With `light = 1` a white Lambert surface facing the light is white.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightRig {
    /// Unit direction from the surface towards the light, asset frame (Z-up).
    pub to_light: Vec3,
    /// Radiance scale of the directional light.
    pub light: f32,
    /// Uniform ambient term.
    pub ambient: f32,
}

impl LightRig {
    /// Key light from the front-left above (azimuth -60 degrees, elevation 50 degrees), 0.85,
    /// ambient 0.2: every side of an object is readable and highlights are clear.
    pub const STANDARD: LightRig = LightRig {
        to_light: Vec3::new(0.321_393_8, -0.556_670_4, 0.766_044_4),
        light: 0.85,
        ambient: 0.2,
    };

    /// Linear shaded colour; `n` the unit normal facing the viewer, `v` the unit direction
    /// from the surface towards the viewer.
    pub fn shade(&self, base: Vec3, metallic: f32, roughness: f32, n: Vec3, v: Vec3) -> Vec3 {
        let l = self.to_light;
        let ndl = n.dot(l).max(0.0);
        let ndv = n.dot(v).max(1e-4);
        let m = metallic.clamp(0.0, 1.0);
        let f0 = Vec3::splat(0.04).lerp(base, m);
        let diffuse = base * (1.0 - m) * (self.ambient + self.light * ndl);
        let mut spec = Vec3::ZERO;
        if ndl > 0.0 {
            let h = (l + v).normalize_or_zero();
            let ndh = n.dot(h).max(0.0);
            let vdh = v.dot(h).max(0.0);
            let a = (roughness.clamp(0.03, 1.0)).powi(2);
            let a2 = a * a;
            let dd = ndh * ndh * (a2 - 1.0) + 1.0;
            let d = a2 / (std::f32::consts::PI * dd * dd);
            let gv = ndl * (ndv * ndv * (1.0 - a2) + a2).sqrt();
            let gl = ndv * (ndl * ndl * (1.0 - a2) + a2).sqrt();
            let vis = 0.5 / (gv + gl).max(1e-8);
            let f = f0 + (Vec3::ONE - f0) * (1.0 - vdh).powi(5);
            spec = f * (std::f32::consts::PI * d * vis * ndl * self.light);
        }
        diffuse + spec + f0 * m * self.ambient
    }
}

/// The point of the mesh nearest a query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Triangle index into [`Mesh::triangles`].
    pub tri: usize,
    /// Barycentric weights of the triangle's three corners.
    pub bary: Vec3,
    pub point: Vec3,
    pub distance: f32,
}

/// A ray's first hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub tri: usize,
    pub bary: Vec3,
}

/// A mesh with its BVH, ready for queries. `Sync`: queried from rayon workers.
pub struct MeshOracle {
    mesh: Mesh,
    appearance: Appearance,
    rig: LightRig,
    bvh: Bvh2,
    tris: Vec<Triangle>,
    face_normals: Vec<Vec3>,
    /// Cumulative triangle areas, for area-weighted sampling.
    cdf: Vec<f64>,
    bounds: (Vec3, Vec3),
}

impl std::fmt::Debug for MeshOracle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshOracle")
            .field("source", &self.mesh.source)
            .field("triangles", &self.mesh.triangles.len())
            .field("appearance", &self.appearance)
            .finish()
    }
}

/// Barycentric slack of first-hit casts (see `intersect`).
const HIT_EPS: f32 = 1e-5;

/// Directions of the three parity rays: skew to the axes and to each other, so an axis-aligned
/// mesh's edges and faces are never met edge-on by all three.
const PARITY_DIRS: [Vec3; 3] = [
    Vec3::new(0.542_805, 0.386_113, 0.745_841),
    Vec3::new(-0.613_281, 0.715_094, -0.335_445),
    Vec3::new(0.227_626, -0.870_119, -0.437_087),
];

impl MeshOracle {
    pub fn new(mesh: Mesh, appearance: Appearance) -> MeshOracle {
        let tris: Vec<Triangle> = (0..mesh.triangles.len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                Triangle {
                    v0: a.into(),
                    v1: b.into(),
                    v2: c.into(),
                }
            })
            .collect();
        let mut build_time = Duration::ZERO;
        let bvh = build_bvh2_from_tris(&tris, BvhBuildParams::medium_build(), &mut build_time);
        let face_normals = (0..mesh.triangles.len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        let mut cdf = Vec::with_capacity(mesh.triangles.len());
        let mut acc = 0.0f64;
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            acc += 0.5 * (b - a).cross(c - a).length() as f64;
            cdf.push(acc);
        }
        let bounds = mesh.bounds();
        MeshOracle {
            mesh,
            appearance,
            rig: LightRig::STANDARD,
            bvh,
            tris,
            face_normals,
            cdf,
            bounds,
        }
    }

    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    pub fn appearance(&self) -> Appearance {
        self.appearance
    }

    /// Axis-aligned bounds of the mesh, asset frame.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        self.cdf.last().copied().unwrap_or(0.0)
    }

    /// The nearest point of the mesh (branch and bound over the BVH, nearer child first).
    pub fn closest(&self, p: Vec3) -> Closest {
        let pa = Vec3A::from(p);
        let mut best = Closest {
            tri: 0,
            bary: Vec3::new(1.0, 0.0, 0.0),
            point: self.mesh.corners(0)[0],
            distance: f32::INFINITY,
        };
        let mut best_d2 = f32::INFINITY;
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() {
            return best;
        }
        let box_d2 = |i: usize| {
            let a = nodes[i].aabb();
            let q = pa.clamp(a.min, a.max);
            q.distance_squared(pa)
        };
        let mut stack: Vec<(f32, u32)> = Vec::with_capacity(64);
        stack.push((box_d2(0), 0));
        while let Some((d2, i)) = stack.pop() {
            if d2 >= best_d2 {
                continue;
            }
            let node = &nodes[i as usize];
            if node.is_leaf() {
                for k in node.first_index..node.first_index + node.prim_count {
                    let t = self.bvh.primitive_indices[k as usize] as usize;
                    let [a, b, c] = self.mesh.corners(t);
                    let (q, bary) = closest_on_triangle(p, a, b, c);
                    let dq = q.distance_squared(p);
                    if dq < best_d2 {
                        best_d2 = dq;
                        best = Closest {
                            tri: t,
                            bary,
                            point: q,
                            distance: 0.0,
                        };
                    }
                }
                continue;
            }
            let (l, r) = (node.first_index, node.first_index + 1);
            let (dl, dr) = (box_d2(l as usize), box_d2(r as usize));
            // Push the farther first so the nearer is popped next.
            if dl < dr {
                stack.push((dr, r));
                stack.push((dl, l));
            } else {
                stack.push((dl, l));
                stack.push((dr, r));
            }
        }
        best.distance = best_d2.sqrt();
        best
    }

    /// Number of triangles a ray from `o` along `d` crosses at `t > 0`.
    fn crossings(&self, o: Vec3, d: Vec3) -> u32 {
        let mut n = 0u32;
        let ray = Ray::new(o.into(), d.into(), 0.0, f32::INFINITY);
        self.bvh.ray_traverse_anyhit(ray, |_, k| {
            let t = self.bvh.primitive_indices[k] as usize;
            if intersect(&self.tris[t], o, d, 0.0).is_some_and(|(t, _)| t > 0.0) {
                n += 1;
            }
        });
        n
    }

    /// Multi-ray parity (see the module doc).
    pub fn inside(&self, p: Vec3) -> bool {
        let (lo, hi) = self.bounds;
        if p.cmplt(lo).any() || p.cmpgt(hi).any() {
            return false;
        }
        let odd = |d: Vec3| self.crossings(p, d) % 2 == 1;
        // At least two of three: when the first two agree, the third cannot change the vote.
        let (a, b) = (odd(PARITY_DIRS[0]), odd(PARITY_DIRS[1]));
        if a == b {
            a
        } else {
            odd(PARITY_DIRS[2])
        }
    }

    /// Distance to the surface, negative inside.
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        self.signed(p, self.closest(p).distance)
    }

    /// `distance` negated when `p` is inside.
    fn signed(&self, p: Vec3, distance: f32) -> f32 {
        if self.inside(p) {
            -distance
        } else {
            distance
        }
    }

    /// The first hit of the ray `o + t d` with `t` in `(t_min, t_max)`, passing through
    /// texels that an alpha-MASK material cuts away.
    pub fn ray_cast(&self, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let ray = Ray::new(o.into(), d.into(), t_min, t_max);
        let mut hit = RayHit::none();
        let found = self.bvh.ray_traverse(ray, &mut hit, |_, k| {
            let t = self.bvh.primitive_indices[k] as usize;
            match intersect(&self.tris[t], o, d, HIT_EPS) {
                Some((th, bary)) if th > t_min && th < t_max && !self.masked(t, bary) => th,
                _ => f32::INFINITY,
            }
        });
        if !found {
            return None;
        }
        let tri = self.bvh.primitive_indices[hit.primitive_id as usize] as usize;
        let (t, bary) = intersect(&self.tris[tri], o, d, HIT_EPS)?;
        let bary = bary.max(Vec3::ZERO) / bary.max(Vec3::ZERO).element_sum();
        Some(Hit { t, tri, bary })
    }

    /// Whether an alpha-MASK material removes this surface point.
    pub fn masked(&self, tri: usize, bary: Vec3) -> bool {
        let m = &self.mesh.materials[self.mesh.tri_material[tri] as usize];
        match m.alpha {
            AlphaMode::Mask(cutoff) => self.base_colour(tri, bary).w < cutoff,
            _ => false,
        }
    }

    /// Linear RGBA base colour: `baseColorFactor x baseColorTexture x COLOR_0`.
    pub fn base_colour(&self, tri: usize, bary: Vec3) -> Vec4 {
        let mesh = &self.mesh;
        let [a, b, c] = mesh.triangles[tri].map(|i| i as usize);
        let m = &mesh.materials[mesh.tri_material[tri] as usize];
        let mut col = m.base_colour;
        let vc = mesh.colours[a] * bary.x + mesh.colours[b] * bary.y + mesh.colours[c] * bary.z;
        col *= vc;
        if let Some(ti) = m.texture {
            let uvs = &mesh.uvs[m.tex_coord];
            let uv: Vec2 = uvs[a] * bary.x + uvs[b] * bary.y + uvs[c] * bary.z;
            col *= mesh.textures[ti].sample(uv);
        }
        col
    }

    /// Shading normal: interpolated vertex normals, or the face normal where there are none.
    pub fn normal(&self, tri: usize, bary: Vec3) -> Vec3 {
        let mesh = &self.mesh;
        if !mesh.normals.is_empty() {
            let [a, b, c] = mesh.triangles[tri].map(|i| i as usize);
            let n = mesh.normals[a] * bary.x + mesh.normals[b] * bary.y + mesh.normals[c] * bary.z;
            if n.length_squared() > 1e-12 {
                return n.normalize();
            }
        }
        self.face_normals[tri]
    }

    /// Display-referred colour of a surface point seen along `view_dir` (camera towards it).
    pub fn shade(&self, tri: usize, bary: Vec3, view_dir: Vec3) -> Vec3 {
        let base = self.base_colour(tri, bary).xyz();
        let lin = match self.appearance {
            Appearance::Unlit => base,
            Appearance::Lit => {
                let m = &self.mesh.materials[self.mesh.tri_material[tri] as usize];
                let v = -view_dir.normalize_or_zero();
                let mut n = self.normal(tri, bary);
                // Two-sided: the side the viewer sees.
                if n.dot(v) < 0.0 {
                    n = -n;
                }
                self.rig.shade(base, m.metallic, m.roughness, n, v)
            }
        };
        Vec3::new(
            linear_to_srgb(lin.x),
            linear_to_srgb(lin.y),
            linear_to_srgb(lin.z),
        )
    }

    /// Display-referred colour of the surface point nearest `p`.
    pub fn colour(&self, p: Vec3, view_dir: Vec3) -> Vec3 {
        let c = self.closest(p);
        self.shade(c.tri, c.bary, view_dir)
    }

    /// An area-weighted uniform point of the surface (alpha-masked points are rejected, up to
    /// a bound, so a fully masked mesh still answers).
    pub fn sample_surface(&self, rng: &mut ChaCha8Rng) -> Vec3 {
        let total = self.area();
        let mut p = Vec3::ZERO;
        for _ in 0..64 {
            let x = rng.gen::<f64>() * total;
            let tri = self
                .cdf
                .partition_point(|&c| c <= x)
                .min(self.cdf.len() - 1);
            let (r1, r2) = (rng.gen::<f32>().sqrt(), rng.gen::<f32>());
            let bary = Vec3::new(1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            let [a, b, c] = self.mesh.corners(tri);
            p = a * bary.x + b * bary.y + c * bary.z;
            if !self.masked(tri, bary) {
                break;
            }
        }
        p
    }
}

impl crate::oracle::SurfaceOracle for MeshOracle {
    fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    fn signed_distance(&self, p: Vec3) -> f32 {
        MeshOracle::signed_distance(self, p)
    }

    fn colour(&self, p: Vec3, view_dir: Vec3) -> Vec3 {
        MeshOracle::colour(self, p, view_dir)
    }

    /// One closest-point query for both answers (the trait's default asks it twice).
    fn distance_and_colour(
        &self,
        p: Vec3,
        view_dir: Vec3,
        colour_within: f32,
    ) -> (f32, Option<Vec3>) {
        let c = self.closest(p);
        let sd = self.signed(p, c.distance);
        let colour = (sd.abs() < colour_within).then(|| self.shade(c.tri, c.bary, view_dir));
        (sd, colour)
    }

    fn sample_surface(&self, rng: &mut ChaCha8Rng) -> Vec3 {
        MeshOracle::sample_surface(self, rng)
    }
}

/// Möller-Trumbore: `(t, barycentrics)` of the ray's crossing with the triangle's plane when
/// it lies inside the triangle grown by `eps` in barycentric units. First-hit casts use a
/// small `eps` so a ray through a shared vertex or edge cannot slip between the triangles
/// (float rounding can put it outside all of them); parity counts use 0, so each crossing
/// counts once.
fn intersect(tri: &Triangle, o: Vec3, d: Vec3, eps: f32) -> Option<(f32, Vec3)> {
    let (a, b, c) = (Vec3::from(tri.v0), Vec3::from(tri.v1), Vec3::from(tri.v2));
    let e1 = b - a;
    let e2 = c - a;
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - a;
    let u = tv.dot(pv) * inv;
    if u < -eps || u > 1.0 + eps {
        return None;
    }
    let qv = tv.cross(e1);
    let v = d.dot(qv) * inv;
    if v < -eps || u + v > 1.0 + eps {
        return None;
    }
    let t = e2.dot(qv) * inv;
    Some((t, Vec3::new(1.0 - u - v, u, v)))
}

/// Closest point of triangle `abc` to `p` and its barycentrics (Ericson, Real-Time Collision
/// Detection, 5.1.5).
pub fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, Vec3) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Vec3::X);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Vec3::Y);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + v * ab, Vec3::new(1.0 - v, v, 0.0));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Vec3::Z);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + w * ac, Vec3::new(1.0 - w, 0.0, w));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + w * (c - b), Vec3::new(0.0, 1.0 - w, w));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, Vec3::new(1.0 - v - w, v, w))
}

#[cfg(test)]
mod tests;
