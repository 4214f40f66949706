//! The orbit camera of SEMANTICS.md section 10 and its ray generation.

use glam::Vec3;
use nerf_asset_format::Asset;

/// Requested camera values; `None` takes the asset's default.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraRequest {
    pub dist: Option<f32>,
    pub elev: Option<f32>,
    pub azim: Option<f32>,
    pub lookat: Option<[f32; 3]>,
    /// Vertical field of view in degrees (default 50).
    pub fov_deg: Option<f32>,
    pub width: u32,
    pub height: u32,
    /// Skip clamping to the asset's `*_minmax` ranges.
    pub unclamped: bool,
}

/// Default vertical field of view, degrees.
pub const DEFAULT_FOV_DEG: f32 = 50.0;

/// Degrees of azimuth or elevation per pixel of drag: the interactive viewers' orbit speed
/// (`nerf-asset view` and the browser page both use it, so a drag turns them alike).
pub const ORBIT_DEG_PER_PX: f32 = 0.4;
/// Distance factor per wheel step (one line, or 50 pixels of right-drag), for the same viewers.
pub const ZOOM_PER_STEP: f32 = 0.9;

/// A pinhole camera in the asset frame (Z-up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    /// `tan(fov / 2)`.
    pub tan_half_fov: f32,
    pub width: u32,
    pub height: u32,
}

/// The values actually used after defaults and clamping, for summaries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitParams {
    pub dist: f32,
    pub elev: f32,
    pub azim: f32,
    pub lookat: [f32; 3],
    pub fov_deg: f32,
}

impl Camera {
    /// `eye = target + r (cos e cos a, cos e sin a, sin e)`, looking at the target.
    pub fn orbit(p: &OrbitParams, width: u32, height: u32) -> Camera {
        let (e, a) = (p.elev.to_radians(), p.azim.to_radians());
        let target = Vec3::from_array(p.lookat);
        let eye = target + p.dist * Vec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
        Camera::look_at(eye, target, p.fov_deg, width, height)
    }

    /// up = +Z, or +Y when `|forward x Z| < 1e-6`; right-handed basis.
    pub fn look_at(eye: Vec3, target: Vec3, fov_deg: f32, width: u32, height: u32) -> Camera {
        let forward = (target - eye).normalize();
        let up0 = if forward.cross(Vec3::Z).length() < 1e-6 {
            Vec3::Y
        } else {
            Vec3::Z
        };
        let right = forward.cross(up0).normalize();
        let up = right.cross(forward);
        Camera {
            eye,
            forward,
            right,
            up,
            tan_half_fov: (fov_deg.to_radians() / 2.0).tan(),
            width,
            height,
        }
    }

    /// Unit direction through image position (`fx`, `fy`) in pixels (pixel centre = +0.5), `fy = 0` at the top.
    #[inline]
    pub fn ray_dir(&self, fx: f32, fy: f32) -> Vec3 {
        let (w, h) = (self.width as f32, self.height as f32);
        let x = (2.0 * fx / w - 1.0) * self.tan_half_fov * w / h;
        let y = (1.0 - 2.0 * fy / h) * self.tan_half_fov;
        (self.forward + x * self.right + y * self.up).normalize()
    }
}

/// Resolves a request against the asset's defaults and ranges. Returns the parameters used
/// and one warning per clamped value (SEMANTICS.md section 10).
pub fn resolve_orbit(asset: &Asset, req: &CameraRequest) -> (OrbitParams, Vec<String>) {
    let mut warnings = Vec::new();
    let mut clamp = |name: &str, v: f32, range: [f32; 2]| -> f32 {
        if req.unclamped {
            return v;
        }
        let c = v.clamp(range[0], range[1]);
        if c != v {
            warnings.push(format!("camera {name} {v} is outside the asset's range [{}, {}]: clamped to {c} (use --unclamped to keep it)", range[0], range[1]));
        }
        c
    };
    let dist = clamp(
        "distance",
        req.dist.unwrap_or(asset.camera_dist()),
        asset.camera_dist_minmax(),
    );
    let elev = clamp(
        "elevation",
        req.elev.unwrap_or(asset.camera_elev()),
        asset.camera_elev_minmax(),
    );
    let azim_range = asset.camera_azim_minmax();
    let mut azim = req.azim.unwrap_or(asset.camera_azim());
    if azim_range[1] - azim_range[0] >= 360.0 {
        azim = azim.rem_euclid(360.0);
    }
    let azim = clamp("azimuth", azim, azim_range);
    let params = OrbitParams {
        dist,
        elev,
        azim,
        lookat: req.lookat.unwrap_or(asset.camera_lookat_xyz()),
        fov_deg: req.fov_deg.unwrap_or(DEFAULT_FOV_DEG),
    };
    (params, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn orbit_basis_is_right_handed_and_centred() {
        let p = OrbitParams {
            dist: 2.0,
            elev: 45.0,
            azim: 315.0,
            lookat: [0.0; 3],
            fov_deg: 50.0,
        };
        let cam = Camera::orbit(&p, 64, 32);
        assert_relative_eq!(cam.eye.length(), 2.0, epsilon = 1e-5);
        assert_relative_eq!(
            cam.right.cross(cam.up).dot(-cam.forward),
            1.0,
            epsilon = 1e-5
        );
        // Exact image centre (W/2, H/2) looks straight along forward.
        assert_relative_eq!(
            cam.ray_dir(32.0, 16.0).dot(cam.forward),
            1.0,
            epsilon = 1e-6
        );
        // Image x to the right, image y up.
        assert!(cam.ray_dir(63.5, 16.0).dot(cam.right) > 0.0);
        assert!(cam.ray_dir(32.0, 0.5).dot(cam.up) > 0.0);
        assert!(cam.up.z > 0.0);
    }

    #[test]
    fn straight_down_uses_y_up() {
        let cam = Camera::look_at(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 50.0, 8, 8);
        assert!(cam.right.is_finite() && cam.up.is_finite());
        assert_relative_eq!(cam.right.length(), 1.0, epsilon = 1e-6);
    }
}
