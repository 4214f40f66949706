//! Posed datasets: NeRF-synthetic and instant-ngp `transforms.json`.
//!
//! Read: `camera_angle_x` (and `camera_angle_y`), or `fl_x` / `fl_y` / `cx` / `cy` / `w` / `h`
//! (top level, or per frame overriding it); OpenCV radial-tangential `k1`, `k2`, `p1`, `p2`;
//! `aabb_scale`, `scale`, `offset`; per frame `file_path` (with or without an extension) and
//! `transform_matrix`. Without `w` / `h` the size is read from the first frame's image header.
//!
//! `transform_matrix` is camera-to-world in the Blender / NeRF convention: the camera looks
//! along its -Z, image y is its +Y, x its +X. The world is the frame Blender has after
//! importing the glTF file (Z-up), i.e. the asset frame when the node transform is the
//! identity, so a frame converts to the engine's [`Camera`] without any change of axes.
//!
//! The engine's camera is a pinhole with square pixels and its principal point at the image
//! centre (SEMANTICS.md section 10). [`PoseFrame::camera`] refuses, with one line naming the
//! frame, any camera outside that model (an off-centre principal point, `fl_x != fl_y`, lens
//! distortion) rather than render it wrongly; [`PoseFrame::ray`] handles every such camera
//! exactly and is what a trainer on the images uses.

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec2, DVec3, Mat4, Vec3};
use nerf_asset_core::{Camera, Image, RenderStats};
use serde_json::Value;

/// A dataset's error: one line naming the file, and the frame when there is one.
#[derive(Debug, thiserror::Error)]
pub enum PosesError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{path}: frames[{frame}] ({file}): {message}")]
    Frame {
        path: PathBuf,
        frame: usize,
        file: String,
        message: String,
    },
}

/// A camera's intrinsics in pixels, OpenCV's conventions (image y down, pixel centres at +0.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fl_x: f64,
    pub fl_y: f64,
    pub cx: f64,
    pub cy: f64,
    /// Radial-tangential distortion `k1, k2, p1, p2` (zero when absent).
    pub distortion: [f64; 4],
}

impl Intrinsics {
    pub fn has_distortion(&self) -> bool {
        self.distortion.iter().any(|&k| k != 0.0)
    }

    /// Applies the distortion to normalized image coordinates (OpenCV's model).
    pub fn distort(&self, p: DVec2) -> DVec2 {
        let [k1, k2, p1, p2] = self.distortion;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        DVec2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Inverts [`Intrinsics::distort`] by Newton's method (as instant-ngp does).
    pub fn undistort(&self, d: DVec2) -> DVec2 {
        if !self.has_distortion() {
            return d;
        }
        let mut p = d;
        for _ in 0..20 {
            let f = self.distort(p) - d;
            if f.length_squared() < 1e-24 {
                break;
            }
            // Numerical Jacobian: the model is smooth and this runs per ray, not per sample.
            let h = 1e-7;
            let jx = (self.distort(p + DVec2::new(h, 0.0)) - self.distort(p)) / h;
            let jy = (self.distort(p + DVec2::new(0.0, h)) - self.distort(p)) / h;
            let det = jx.x * jy.y - jy.x * jx.y;
            if det.abs() < 1e-12 {
                break;
            }
            p -= DVec2::new(jy.y * f.x - jy.x * f.y, -jx.y * f.x + jx.x * f.y) / det;
        }
        p
    }
}

/// One frame of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFrame {
    pub index: usize,
    /// `file_path` as written.
    pub file_path: String,
    /// Camera-to-world, Blender / NeRF convention (see the module doc).
    pub c2w: Mat4,
    pub intrinsics: Intrinsics,
}

/// A parsed `transforms.json`.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub path: PathBuf,
    pub frames: Vec<PoseFrame>,
    /// instant-ngp's scene extent in its unit cube (default 1).
    pub aabb_scale: Option<f64>,
    /// instant-ngp's world-to-unit-cube scale (its default 0.33) and offset (default 0.5^3).
    pub scale: Option<f64>,
    pub offset: Option<[f64; 3]>,
}

fn num(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

impl Dataset {
    /// Reads and checks a `transforms.json` (every pose rigid, every camera complete).
    pub fn open(path: impl AsRef<Path>) -> Result<Dataset, PosesError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|source| PosesError::Io {
            path: path.clone(),
            source,
        })?;
        let file_err = |message: String| PosesError::File {
            path: path.clone(),
            message,
        };
        let root: Value =
            serde_json::from_str(&text).map_err(|e| file_err(format!("not valid JSON: {e}")))?;
        let frames = root
            .get("frames")
            .and_then(Value::as_array)
            .ok_or_else(|| file_err("no \"frames\" array".into()))?;
        if frames.is_empty() {
            return Err(file_err("\"frames\" is empty".into()));
        }
        let mut ds = Dataset {
            path: path.clone(),
            frames: Vec::with_capacity(frames.len()),
            aabb_scale: num(&root, "aabb_scale"),
            scale: num(&root, "scale"),
            offset: root.get("offset").and_then(|o| {
                let a = o.as_array()?;
                (a.len() == 3)
                    .then(|| [a[0].as_f64(), a[1].as_f64(), a[2].as_f64()])
                    .and_then(|[x, y, z]| Some([x?, y?, z?]))
            }),
        };
        // The size, when the file does not say it, comes from the first frame's image.
        let mut probed: Option<(u32, u32)> = None;
        for (i, f) in frames.iter().enumerate() {
            let file_path = f
                .get("file_path")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string();
            let frame_err = |message: String| PosesError::Frame {
                path: path.clone(),
                frame: i,
                file: file_path.clone(),
                message,
            };
            if file_path.is_empty() {
                return Err(frame_err("no \"file_path\"".into()));
            }
            let c2w = parse_matrix(f.get("transform_matrix")).map_err(frame_err)?;
            check_rigid(&c2w).map_err(frame_err)?;
            let get = |k: &str| num(f, k).or_else(|| num(&root, k));
            let (w, h) = match (get("w"), get("h")) {
                (Some(w), Some(h)) => (w, h),
                _ => {
                    if probed.is_none() {
                        let img = ds.image_path_of(&file_path).map_err(frame_err)?;
                        let d = image::image_dimensions(&img).map_err(|e| {
                            frame_err(format!("cannot read the size of {}: {e}", img.display()))
                        })?;
                        probed = Some(d);
                    }
                    let (w, h) = probed.unwrap_or_default();
                    (w as f64, h as f64)
                }
            };
            if !(w >= 1.0
                && h >= 1.0
                && w.fract() == 0.0
                && h.fract() == 0.0
                && w <= 65536.0
                && h <= 65536.0)
            {
                return Err(frame_err(format!("bad image size w = {w}, h = {h}")));
            }
            let fl_x =
                get("fl_x").or_else(|| get("camera_angle_x").map(|a| 0.5 * w / (a / 2.0).tan()));
            let fl_y =
                get("fl_y").or_else(|| get("camera_angle_y").map(|a| 0.5 * h / (a / 2.0).tan()));
            let (fl_x, fl_y) = match (fl_x, fl_y) {
                (Some(x), Some(y)) => (x, y),
                (Some(x), None) => (x, x),
                (None, Some(y)) => (y, y),
                (None, None) => {
                    return Err(frame_err("no focal length (camera_angle_x or fl_x)".into()))
                }
            };
            if !(fl_x.is_finite() && fl_y.is_finite() && fl_x > 0.0 && fl_y > 0.0) {
                return Err(frame_err(format!(
                    "bad focal length fl_x = {fl_x}, fl_y = {fl_y}"
                )));
            }
            let k = |key: &str| get(key).unwrap_or(0.0);
            let intrinsics = Intrinsics {
                width: w as u32,
                height: h as u32,
                fl_x,
                fl_y,
                cx: get("cx").unwrap_or(w / 2.0),
                cy: get("cy").unwrap_or(h / 2.0),
                distortion: [k("k1"), k("k2"), k("p1"), k("p2")],
            };
            if !intrinsics.distortion.iter().all(|v| v.is_finite())
                || !intrinsics.cx.is_finite()
                || !intrinsics.cy.is_finite()
            {
                return Err(frame_err(
                    "a non-finite principal point or distortion coefficient".into(),
                ));
            }
            ds.frames.push(PoseFrame {
                index: i,
                file_path,
                c2w,
                intrinsics,
            });
        }
        Ok(ds)
    }

    /// The frames asked for (all when `which` is `None`), in the order asked.
    pub fn select(&self, which: Option<&[usize]>) -> Result<Vec<&PoseFrame>, PosesError> {
        match which {
            None => Ok(self.frames.iter().collect()),
            Some(ix) => ix
                .iter()
                .map(|&i| {
                    self.frames.get(i).ok_or_else(|| PosesError::File {
                        path: self.path.clone(),
                        message: format!(
                            "frame {i} asked for, but there are only {} frames",
                            self.frames.len()
                        ),
                    })
                })
                .collect(),
        }
    }

    /// The image file of a `file_path`: as written, or with `.png`, `.jpg`, `.jpeg` appended
    /// (NeRF-synthetic writes `./train/r_0` for `r_0.png`).
    fn image_path_of(&self, file_path: &str) -> Result<PathBuf, String> {
        let dir = self.path.parent().unwrap_or(Path::new("."));
        let base = dir.join(file_path);
        if base.is_file() {
            return Ok(base);
        }
        for ext in ["png", "jpg", "jpeg", "PNG", "JPG", "JPEG"] {
            let p = PathBuf::from(format!("{}.{ext}", base.display()));
            if p.is_file() {
                return Ok(p);
            }
        }
        Err(format!(
            "missing image {} (also tried .png, .jpg, .jpeg)",
            base.display()
        ))
    }

    /// The image file of a frame, or the frame's error when it is missing.
    pub fn image_path(&self, f: &PoseFrame) -> Result<PathBuf, PosesError> {
        self.image_path_of(&f.file_path)
            .map_err(|m| self.frame_error(f, m))
    }

    /// Checks that every frame's image exists and has the frame's size (headers only).
    pub fn check_images(&self) -> Result<(), PosesError> {
        for f in &self.frames {
            let p = self.image_path(f)?;
            let (w, h) = image::image_dimensions(&p)
                .map_err(|e| self.frame_error(f, format!("cannot read {}: {e}", p.display())))?;
            if (w, h) != (f.intrinsics.width, f.intrinsics.height) {
                return Err(self.frame_error(
                    f,
                    format!(
                        "the image is {w} x {h}, the camera {} x {}",
                        f.intrinsics.width, f.intrinsics.height
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A frame's ground-truth image composited over `background` (alpha is coverage), as
    /// display-referred RGBA with alpha 1.
    pub fn ground_truth(&self, f: &PoseFrame, background: [f32; 3]) -> Result<Image, PosesError> {
        let p = self.image_path(f)?;
        let img = image::open(&p)
            .map_err(|e| self.frame_error(f, format!("cannot decode {}: {e}", p.display())))?
            .to_rgba32f();
        let (w, h) = img.dimensions();
        if (w, h) != (f.intrinsics.width, f.intrinsics.height) {
            return Err(self.frame_error(
                f,
                format!(
                    "the image is {w} x {h}, the camera {} x {}",
                    f.intrinsics.width, f.intrinsics.height
                ),
            ));
        }
        let mut rgba = Vec::with_capacity(w as usize * h as usize * 4);
        for px in img.pixels() {
            let a = px[3];
            for c in 0..3 {
                rgba.push(px[c] * a + background[c] * (1.0 - a));
            }
            rgba.push(1.0);
        }
        Ok(Image {
            width: w,
            height: h,
            rgba,
            depth: None,
            stats: RenderStats::default(),
        })
    }

    /// The world-frame box instant-ngp would train in: its unit cube scaled by `aabb_scale`,
    /// mapped back through `scale` and `offset` (instant-ngp cycles the axes, x <- z, y <- x,
    /// z <- y, when it maps the world into its cube). `None` without `aabb_scale`.
    pub fn world_aabb(&self) -> Option<(Vec3, Vec3)> {
        let a = self.aabb_scale?;
        let s = self.scale.unwrap_or(0.33);
        let o = self.offset.unwrap_or([0.5; 3]);
        let lo_ngp = DVec3::splat(0.5 - a / 2.0);
        let hi_ngp = DVec3::splat(0.5 + a / 2.0);
        let back = |p: DVec3| DVec3::new((p.z - o[2]) / s, (p.x - o[0]) / s, (p.y - o[1]) / s);
        let (p, q) = (back(lo_ngp), back(hi_ngp));
        Some((p.min(q).as_vec3(), p.max(q).as_vec3()))
    }

    fn frame_error(&self, f: &PoseFrame, message: String) -> PosesError {
        PosesError::Frame {
            path: self.path.clone(),
            frame: f.index,
            file: f.file_path.clone(),
            message,
        }
    }
}

impl PoseFrame {
    /// Camera position, world frame.
    pub fn eye(&self) -> Vec3 {
        self.c2w.w_axis.truncate()
    }

    /// The world-space ray (origin, unit direction) through image position (`px`, `py`) in
    /// pixels (pixel centres at +0.5, y down), distortion included.
    pub fn ray(&self, px: f64, py: f64) -> (Vec3, Vec3) {
        let k = &self.intrinsics;
        let d = DVec2::new((px - k.cx) / k.fl_x, (py - k.cy) / k.fl_y);
        let u = k.undistort(d);
        let r = glam::Mat3::from_mat4(self.c2w).as_dmat3();
        // Blender / NeRF camera: x right, y up (image y down), looking along -Z.
        let dir = r * DVec3::new(u.x, -u.y, -1.0);
        (self.eye(), dir.normalize().as_vec3())
    }

    /// The engine's camera for this frame, or an error when the frame's camera is not a
    /// centred square-pixel pinhole (see the module doc).
    pub fn camera(&self, dataset: &Path) -> Result<Camera, PosesError> {
        let k = &self.intrinsics;
        let err = |message: String| PosesError::Frame {
            path: dataset.to_path_buf(),
            frame: self.index,
            file: self.file_path.clone(),
            message,
        };
        let (w, h) = (k.width as f64, k.height as f64);
        if k.has_distortion() {
            return Err(err(format!(
                "lens distortion (k1 {}, k2 {}, p1 {}, p2 {}): the engine's pinhole camera cannot render it",
                k.distortion[0], k.distortion[1], k.distortion[2], k.distortion[3]
            )));
        }
        if (k.cx - w / 2.0).abs() > 0.05 || (k.cy - h / 2.0).abs() > 0.05 {
            return Err(err(format!(
                "off-centre principal point ({}, {}) of a {} x {} image: the engine's camera has it at the centre",
                k.cx, k.cy, k.width, k.height
            )));
        }
        if (k.fl_x - k.fl_y).abs() > 1e-4 * k.fl_x {
            return Err(err(format!(
                "fl_x {} != fl_y {}: the engine's camera has square pixels",
                k.fl_x, k.fl_y
            )));
        }
        Ok(camera_of(
            &self.c2w,
            (h / (2.0 * k.fl_y)) as f32,
            k.width,
            k.height,
        ))
    }
}

fn camera_of(m: &Mat4, tan_half_fov: f32, width: u32, height: u32) -> Camera {
    Camera {
        eye: m.w_axis.truncate(),
        forward: -m.z_axis.truncate().normalize(),
        right: m.x_axis.truncate().normalize(),
        up: m.y_axis.truncate().normalize(),
        tan_half_fov,
        width,
        height,
    }
}

/// The engine camera of a camera-to-world pose (Blender / NeRF convention, asset frame) with
/// a vertical field of view of `fov_deg`: for callers holding a 4 x 4 matrix (Python's
/// `Asset.render(pose=...)`). Refuses a matrix that is not a rigid transform.
pub fn camera_from_pose(
    c2w: Mat4,
    fov_deg: f32,
    width: u32,
    height: u32,
) -> Result<Camera, String> {
    if !c2w.is_finite() {
        return Err("the pose holds a non-finite number".into());
    }
    check_rigid(&c2w)?;
    if !(fov_deg > 0.0 && fov_deg < 180.0) {
        return Err(format!("fov {fov_deg} is not in (0, 180) degrees"));
    }
    Ok(camera_of(
        &c2w,
        (fov_deg.to_radians() / 2.0).tan(),
        width,
        height,
    ))
}

/// A 4 x 4 `transform_matrix` (rows), or 3 x 4.
fn parse_matrix(v: Option<&Value>) -> Result<Mat4, String> {
    let rows = v
        .and_then(Value::as_array)
        .ok_or("no \"transform_matrix\" (a 4 x 4 array of rows)")?;
    if rows.len() != 4 && rows.len() != 3 {
        return Err(format!(
            "transform_matrix has {} rows, expected 4",
            rows.len()
        ));
    }
    let mut m = [[0.0f32; 4]; 4];
    m[3] = [0.0, 0.0, 0.0, 1.0];
    for (r, row) in rows.iter().enumerate() {
        let row = row
            .as_array()
            .filter(|a| a.len() == 4)
            .ok_or("transform_matrix rows must have 4 numbers")?;
        for (c, x) in row.iter().enumerate() {
            let x = x
                .as_f64()
                .ok_or("transform_matrix holds a value that is not a number")?;
            if !x.is_finite() {
                return Err("transform_matrix holds a non-finite number".into());
            }
            m[r][c] = x as f32;
        }
    }
    // Rows as written; glam is column-major.
    Ok(Mat4::from_cols_array_2d(&m).transpose())
}

/// A camera-to-world must be a rotation and a translation (tolerance 1e-3: datasets store
/// matrices in single precision, some with a few digits).
fn check_rigid(m: &Mat4) -> Result<(), String> {
    let r = glam::Mat3::from_mat4(*m).as_dmat3();
    let e = r.transpose() * r - DMat3::IDENTITY;
    let dev = e.to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let last = m.row(3);
    if dev > 1e-3 || r.determinant() <= 0.0 || (last - glam::Vec4::W).abs().max_element() > 1e-6 {
        return Err(format!(
            "transform_matrix is not a rigid transform (rotation deviates from orthonormal by {dev:.2e}, determinant {:.4})",
            r.determinant()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
