//! [`CameraRanges`]: the orbit ranges an asset lets a viewer move in, and the clamping rule
//! every front end (the `render` flags, the interactive viewer, a future web viewer) shares.

use nerf_asset_core::{Asset, OrbitParams};

/// Elevation an unclamped interactive orbit stops at: past +-90 degrees the orbit flips over
/// the pole and `Camera::look_at` swaps its up vector, which reads as the view jumping.
pub const UNCLAMPED_ELEV_LIMIT: f32 = 89.9;

/// The asset's `camera_dist_minmax`, `camera_elev_minmax` and `camera_azim_minmax`
/// (SEMANTICS.md section 10), as [`resolve_orbit`](nerf_asset_core::resolve_orbit) applies them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraRanges {
    pub dist: [f32; 2],
    pub elev: [f32; 2],
    pub azim: [f32; 2],
}

impl CameraRanges {
    pub fn of(asset: &Asset) -> CameraRanges {
        CameraRanges {
            dist: asset.camera_dist_minmax(),
            elev: asset.camera_elev_minmax(),
            azim: asset.camera_azim_minmax(),
        }
    }

    /// Whether the azimuth range spans a full turn, so azimuth wraps modulo 360 instead of
    /// stopping at the range's ends.
    pub fn azim_wraps(&self) -> bool {
        self.azim[1] - self.azim[0] >= 360.0
    }

    /// `p` with distance, elevation and azimuth in range: the same values
    /// [`resolve_orbit`](nerf_asset_core::resolve_orbit) gives for them (a full-turn azimuth
    /// range wraps into [0, 360) first, then every value is clamped). Look-at and field of
    /// view are not ranged.
    pub fn clamp(&self, p: OrbitParams) -> OrbitParams {
        OrbitParams {
            dist: p.dist.clamp(self.dist[0], self.dist[1]),
            elev: p.elev.clamp(self.elev[0], self.elev[1]),
            azim: self.wrap_azim(p.azim).clamp(self.azim[0], self.azim[1]),
            ..p
        }
    }

    /// `p` for an interactive orbit under `--unclamped`: azimuth wrapped as in
    /// [`CameraRanges::clamp`], distance kept positive, elevation within
    /// +-[`UNCLAMPED_ELEV_LIMIT`] so that dragging never flips the view.
    pub fn unclamped(&self, p: OrbitParams) -> OrbitParams {
        OrbitParams {
            dist: p.dist.max(1e-4),
            elev: p.elev.clamp(-UNCLAMPED_ELEV_LIMIT, UNCLAMPED_ELEV_LIMIT),
            azim: self.wrap_azim(p.azim),
            ..p
        }
    }

    fn wrap_azim(&self, azim: f32) -> f32 {
        if self.azim_wraps() {
            azim.rem_euclid(360.0)
        } else {
            azim
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nerf_asset_core::{resolve_orbit, CameraRequest};
    use rand::{Rng, SeedableRng};

    fn asset_with(dist: [f32; 2], elev: [f32; 2], azim: [f32; 2]) -> Asset {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/valid/two-spheres.gltf"
        );
        let mut asset = crate::open(path).unwrap().asset().clone();
        asset.optional.camera_dist_minmax = Some(dist);
        asset.optional.camera_elev_minmax = Some(elev);
        asset.optional.camera_azim_minmax = Some(azim);
        asset
    }

    #[test]
    fn clamp_agrees_with_resolve_orbit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        for azim in [[0.0, 360.0], [-30.0, 60.0], [90.0, 450.0]] {
            let asset = asset_with([1.0, 3.0], [-10.0, 70.0], azim);
            let ranges = CameraRanges::of(&asset);
            for _ in 0..500 {
                let req = CameraRequest {
                    dist: Some(rng.gen_range(0.1..6.0)),
                    elev: Some(rng.gen_range(-100.0..100.0)),
                    azim: Some(rng.gen_range(-800.0..800.0)),
                    lookat: Some([rng.gen(), rng.gen(), rng.gen()]),
                    fov_deg: Some(rng.gen_range(10.0..90.0)),
                    ..CameraRequest::default()
                };
                let (resolved, _) = resolve_orbit(&asset, &req);
                let raw = OrbitParams {
                    dist: req.dist.unwrap(),
                    elev: req.elev.unwrap(),
                    azim: req.azim.unwrap(),
                    lookat: req.lookat.unwrap(),
                    fov_deg: req.fov_deg.unwrap(),
                };
                assert_eq!(ranges.clamp(raw), resolved, "request {req:?}");
            }
        }
    }

    #[test]
    fn full_turn_wraps_and_partial_range_stops() {
        let full = CameraRanges {
            dist: [1.0, 2.0],
            elev: [-20.0, 20.0],
            azim: [0.0, 360.0],
        };
        let p = OrbitParams {
            dist: 1.5,
            elev: 0.0,
            azim: -30.0,
            lookat: [0.0; 3],
            fov_deg: 50.0,
        };
        assert!(full.azim_wraps());
        assert_eq!(full.clamp(p).azim, 330.0);
        assert_eq!(full.clamp(OrbitParams { azim: 725.0, ..p }).azim, 5.0);
        let part = CameraRanges {
            azim: [-45.0, 45.0],
            ..full
        };
        assert!(!part.azim_wraps());
        assert_eq!(part.clamp(OrbitParams { azim: 100.0, ..p }).azim, 45.0);
        assert_eq!(part.clamp(OrbitParams { azim: -100.0, ..p }).azim, -45.0);
        // Unclamped keeps values outside the ranges but never flips over a pole.
        let u = part.unclamped(OrbitParams {
            dist: 9.0,
            elev: 120.0,
            azim: 100.0,
            ..p
        });
        assert_eq!((u.dist, u.elev, u.azim), (9.0, UNCLAMPED_ELEV_LIMIT, 100.0));
    }
}
