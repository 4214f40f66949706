//! [`FrameRequest`]: a frame asked for by value (camera and tone overrides of the asset's
//! defaults), resolved against an asset into the [`Camera`] and [`RenderOptions`] to render.
//! The CLI's `render` flags and the server's `/render` query both go through it, so the same
//! numbers give the same frame whichever front end asked.

use nerf_asset_core::{
    resolve_orbit, Asset, Camera, CameraRequest, CoreError, OrbitParams, RenderOptions,
};

use crate::Error;

/// Overrides of an asset's defaults for one frame; `None` keeps the asset's value.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameRequest {
    /// Orbit overrides, the image size, the field of view and whether to clamp.
    pub camera: CameraRequest,
    /// Background R, G, B in [0, 1].
    pub background: Option<[f32; 3]>,
    /// Exposure in stops.
    pub exposure: Option<f32>,
    /// Gamma (> 0).
    pub gamma: Option<f32>,
    /// Colour temperature in kelvin (> 0).
    pub color_temperature: Option<f32>,
    /// Samples per pixel (a perfect square; default 1).
    pub spp: Option<u32>,
    /// Turn off both skips (the brute-force reference).
    pub no_skip: bool,
    /// Also produce the depth.
    pub depth: bool,
}

/// A resolved frame: what to render, the orbit actually used and the clamping warnings.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedFrame {
    pub camera: Camera,
    pub orbit: OrbitParams,
    pub options: RenderOptions,
    pub warnings: Vec<String>,
}

/// The most pixels one frame may have (2^28: 4 GiB of RGBA f32); front ends may ask less.
pub const MAX_FRAME_PIXELS: u64 = 1 << 28;

fn bad(option: &'static str, message: String) -> Error {
    Error::Core(CoreError::Option { option, message })
}

impl FrameRequest {
    /// Checks every value given (finite, in range) without an asset: what a front end can
    /// refuse before it opens the file. `CoreError::Option`'s `option` names the field
    /// (`dist`, `fov`, `color_temperature`, `size`, `spp`, ...).
    pub fn check(&self) -> Result<(), Error> {
        let c = &self.camera;
        if c.width == 0 || c.height == 0 {
            return Err(bad(
                "size",
                format!("{} x {} has no pixels", c.width, c.height),
            ));
        }
        if c.width as u64 * c.height as u64 > MAX_FRAME_PIXELS {
            return Err(bad(
                "size",
                format!("{} x {} is more than 2^28 pixels", c.width, c.height),
            ));
        }
        for (name, v) in [
            ("dist", c.dist),
            ("elev", c.elev),
            ("azim", c.azim),
            ("fov", c.fov_deg),
            ("exposure", self.exposure),
            ("gamma", self.gamma),
            ("color_temperature", self.color_temperature),
        ] {
            if let Some(v) = v.filter(|v| !v.is_finite()) {
                return Err(bad(name, format!("{v} is not a finite number")));
            }
        }
        if let Some(l) = c.lookat {
            if l.iter().any(|v| !v.is_finite()) {
                return Err(bad("lookat", "is not three finite numbers".into()));
            }
        }
        if c.dist.is_some_and(|d| d <= 0.0) {
            return Err(bad("dist", "must be > 0".into()));
        }
        if c.fov_deg.is_some_and(|f| !(f > 0.0 && f < 180.0)) {
            return Err(bad("fov", "must be in (0, 180) degrees".into()));
        }
        if self.gamma.is_some_and(|g| g <= 0.0) {
            return Err(bad("gamma", "must be > 0".into()));
        }
        if self.color_temperature.is_some_and(|t| t <= 0.0) {
            return Err(bad("color_temperature", "must be > 0".into()));
        }
        if let Some(b) = self.background {
            if b.iter().any(|v| !(0.0..=1.0).contains(v)) {
                return Err(bad(
                    "background",
                    format!("{},{},{} is outside [0, 1]", b[0], b[1], b[2]),
                ));
            }
        }
        if let Some(spp) = self.spp {
            let n = (spp as f64).sqrt().round() as u32;
            if spp == 0 || n * n != spp {
                return Err(bad(
                    "spp",
                    format!("{spp} is not a perfect square (1, 4, 9, 16, ...)"),
                ));
            }
        }
        Ok(())
    }

    /// [`FrameRequest::check`], then applies the asset's defaults and clamps the orbit to
    /// the asset's ranges unless `camera.unclamped`.
    pub fn resolve(&self, asset: &Asset) -> Result<ResolvedFrame, Error> {
        self.check()?;
        let c = &self.camera;
        let mut options = RenderOptions::from_asset(asset);
        if let Some(spp) = self.spp {
            options.spp = spp;
        }
        options.distance_skip = !self.no_skip;
        options.occupancy_skip = !self.no_skip;
        if let Some(b) = self.background {
            options.background = b;
        }
        if let Some(x) = self.exposure {
            options.exposure = x;
        }
        if let Some(g) = self.gamma {
            options.gamma = g;
        }
        if let Some(t) = self.color_temperature {
            options.color_temperature = t;
        }
        options.depth = self.depth;
        let (orbit, warnings) = resolve_orbit(asset, c);
        Ok(ResolvedFrame {
            camera: Camera::orbit(&orbit, c.width, c.height),
            orbit,
            options,
            warnings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn asset() -> Asset {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/valid/two-spheres.gltf"
        );
        crate::open(path).unwrap().asset().clone()
    }

    fn request(w: u32, h: u32) -> FrameRequest {
        FrameRequest {
            camera: CameraRequest {
                width: w,
                height: h,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn defaults_are_the_asset_defaults() {
        let a = asset();
        let f = request(32, 16).resolve(&a).unwrap();
        let (orbit, _) = resolve_orbit(&a, &request(32, 16).camera);
        assert_eq!(f.camera, Camera::orbit(&orbit, 32, 16));
        assert_eq!(f.options, RenderOptions::from_asset(&a));
        assert!(f.warnings.is_empty());
    }

    #[test]
    fn overrides_apply_and_the_orbit_is_clamped() {
        let a = asset();
        let mut r = request(8, 8);
        r.camera.dist = Some(1.0e6);
        r.camera.azim = Some(-90.0);
        r.exposure = Some(-1.5);
        r.background = Some([0.0, 0.5, 1.0]);
        r.no_skip = true;
        let f = r.resolve(&a).unwrap();
        assert_eq!(f.orbit.dist, a.camera_dist_minmax()[1]);
        assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
        assert_eq!(f.orbit.azim, 270.0);
        assert_eq!(f.options.exposure, -1.5);
        assert_eq!(f.options.background, [0.0, 0.5, 1.0]);
        assert!(!f.options.distance_skip && !f.options.occupancy_skip);
    }

    #[test]
    fn bad_values_name_the_option() {
        let a = asset();
        type Spoil = Box<dyn Fn(&mut FrameRequest)>;
        let cases: Vec<(&str, Spoil)> = vec![
            ("dist", Box::new(|r| r.camera.dist = Some(-1.0))),
            ("elev", Box::new(|r| r.camera.elev = Some(f32::NAN))),
            ("gamma", Box::new(|r| r.gamma = Some(0.0))),
            (
                "background",
                Box::new(|r| r.background = Some([2.0, 0.0, 0.0])),
            ),
            ("spp", Box::new(|r| r.spp = Some(3))),
            ("size", Box::new(|r| r.camera.width = 0)),
            (
                "size",
                Box::new(|r| {
                    r.camera.width = 1 << 15;
                    r.camera.height = (1 << 13) + 1;
                }),
            ),
        ];
        for (option, set) in cases {
            let mut r = request(4, 4);
            set(&mut r);
            let e = r.resolve(&a).unwrap_err().to_string();
            assert!(e.contains(option), "{option}: {e}");
            // The same refusal before any asset is opened.
            assert_eq!(r.check().unwrap_err().to_string(), e);
        }
    }
}
