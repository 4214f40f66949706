//! A posed image set in memory: every frame of a `transforms.json` ([`Dataset`]) with its
//! pixels (RGBA8; an RGB JPEG reads as alpha 255; alpha is coverage), the background the
//! ground truth is composited over, and the box training happens in.

use glam::{Mat3, Vec3};
use rayon::prelude::*;

use crate::poses::{Dataset, PoseFrame, PosesError};

/// What the ground truth is composited over (and what the asset's background is).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    White,
    Black,
    /// A random colour per training ray (the standard trick for alpha datasets: the network
    /// cannot paint the background into the object). The asset and the evaluation use white.
    Random,
}

impl Background {
    /// The colour written into the asset and used to score it.
    pub fn fixed(self) -> [f32; 3] {
        match self {
            Background::Black => [0.0; 3],
            Background::White | Background::Random => [1.0; 3],
        }
    }
}

impl std::str::FromStr for Background {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "white" => Ok(Background::White),
            "black" => Ok(Background::Black),
            "random" => Ok(Background::Random),
            _ => Err(format!(
                "unknown background {s:?} (expected white, black or random)"
            )),
        }
    }
}

/// One frame's pixels, row-major from the top.
#[derive(Debug, Clone)]
pub struct FrameImage {
    pub frame: PoseFrame,
    pub rgba: Vec<[u8; 4]>,
}

impl FrameImage {
    /// The ground truth of pixel (x, y) over `bg` (display-referred, alpha as coverage).
    #[inline]
    pub fn over(&self, x: u32, y: u32, bg: [f32; 3]) -> [f32; 3] {
        let p = self.rgba[(y * self.frame.intrinsics.width + x) as usize];
        let a = p[3] as f32 / 255.0;
        [0, 1, 2].map(|c| p[c] as f32 / 255.0 * a + bg[c] * (1.0 - a))
    }
}

/// Every frame of a dataset with its image.
#[derive(Debug, Clone)]
pub struct ImageSet {
    pub dataset: Dataset,
    pub images: Vec<FrameImage>,
}

impl ImageSet {
    /// Reads `transforms.json` and decodes every frame's image (in parallel); a missing or
    /// undecodable image, or one whose size is not the camera's, is one line naming the file
    /// and the frame.
    pub fn open(path: impl AsRef<std::path::Path>) -> Result<ImageSet, PosesError> {
        let dataset = Dataset::open(path)?;
        if dataset.frames.is_empty() {
            return Err(PosesError::File {
                path: dataset.path.clone(),
                message: "no frames".into(),
            });
        }
        // Headers first: a bad frame fails before any decoding.
        dataset.check_images()?;
        let images = dataset
            .frames
            .par_iter()
            .map(|f| {
                let p = dataset.image_path(f)?;
                let err = |m: String| PosesError::Frame {
                    path: dataset.path.clone(),
                    frame: f.index,
                    file: f.file_path.clone(),
                    message: m,
                };
                let img = image::open(&p)
                    .map_err(|e| err(format!("cannot decode {}: {e}", p.display())))?
                    .to_rgba8();
                if img.dimensions() != (f.intrinsics.width, f.intrinsics.height) {
                    return Err(err(format!(
                        "the image is {} x {}, the camera {} x {}",
                        img.width(),
                        img.height(),
                        f.intrinsics.width,
                        f.intrinsics.height
                    )));
                }
                Ok(FrameImage {
                    frame: f.clone(),
                    rgba: img.pixels().map(|p| p.0).collect(),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(ImageSet { dataset, images })
    }

    /// Total pixels.
    pub fn pixels(&self) -> u64 {
        self.images.iter().map(|i| i.rgba.len() as u64).sum()
    }
}

/// How the training box was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum BoxSource {
    /// `aabb_scale` (with `scale`, `offset`) mapped back to the world.
    Aabb,
    /// The points every camera sees (see [`frustum_box`]).
    Frustums,
}

/// The world box every camera sees: on a 64^3 lattice over the cube around the cameras'
/// centres (as large as their spread), the points that project inside every frame's image
/// in front of it, padded by one lattice cell. `None` when no lattice point is seen by all
/// (e.g. a capture whose cameras do not share a view).
pub fn frustum_box(frames: &[PoseFrame]) -> Option<(Vec3, Vec3)> {
    let eyes: Vec<Vec3> = frames.iter().map(PoseFrame::eye).collect();
    let (lo, hi) = eyes
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), &e| {
            (a.min(e), b.max(e))
        });
    let centre = (lo + hi) / 2.0;
    let half = ((hi - lo).max_element() / 2.0).max(1e-3);
    const N: usize = 64;
    let cell = 2.0 * half / (N - 1) as f32;
    let views: Vec<(Mat3, Vec3, [f32; 4], f32, f32)> = frames
        .iter()
        .map(|f| {
            let k = &f.intrinsics;
            (
                Mat3::from_mat4(f.c2w).transpose(),
                f.eye(),
                [k.fl_x as f32, k.fl_y as f32, k.cx as f32, k.cy as f32],
                k.width as f32,
                k.height as f32,
            )
        })
        .collect();
    let seen = |p: Vec3| {
        views.iter().all(|(r, eye, k, w, h)| {
            let q = *r * (p - *eye);
            let z = -q.z;
            if z <= 0.0 {
                return false;
            }
            let x = q.x / z * k[0] + k[2];
            let y = -q.y / z * k[1] + k[3];
            (0.0..=*w).contains(&x) && (0.0..=*h).contains(&y)
        })
    };
    let (bl, bh) = (0..N * N * N)
        .into_par_iter()
        .filter_map(|i| {
            let ijk = Vec3::new((i / (N * N)) as f32, (i / N % N) as f32, (i % N) as f32);
            let p = centre - Vec3::splat(half) + ijk * cell;
            seen(p).then_some((p, p))
        })
        .reduce(
            || (Vec3::INFINITY, Vec3::NEG_INFINITY),
            |(a, b), (c, d)| (a.min(c), b.max(d)),
        );
    (bl.cmple(bh).all()).then(|| (bl - Vec3::splat(cell), bh + Vec3::splat(cell)))
}

/// The training box of a dataset and how it was chosen.
pub fn training_box(ds: &Dataset) -> Option<((Vec3, Vec3), BoxSource)> {
    if let Some(b) = ds.world_aabb() {
        return Some((b, BoxSource::Aabb));
    }
    frustum_box(&ds.frames).map(|b| (b, BoxSource::Frustums))
}
