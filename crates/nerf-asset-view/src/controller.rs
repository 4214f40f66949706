//! The orbit camera controller: mouse and wheel input to orbit parameters, every value kept
//! in the asset's ranges ([`CameraRanges`], the rule `render` applies) unless unclamped.

use glam::Vec3;
use nerf_asset::{Camera, CameraRanges, OrbitParams};

pub use nerf_asset::core::camera::{ORBIT_DEG_PER_PX, ZOOM_PER_STEP};

/// The orbit camera a viewer moves. `home` is the asset's default orbit (R returns to it).
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    ranges: CameraRanges,
    unclamped: bool,
    home: OrbitParams,
    orbit: OrbitParams,
}

impl Controller {
    /// A controller at `start` (already resolved like `render`'s flags), returning to `home`.
    pub fn new(
        ranges: CameraRanges,
        unclamped: bool,
        home: OrbitParams,
        start: OrbitParams,
    ) -> Self {
        let mut c = Controller {
            ranges,
            unclamped,
            home,
            orbit: start,
        };
        c.orbit = c.limit(start);
        c
    }

    pub fn orbit(&self) -> OrbitParams {
        self.orbit
    }

    pub fn ranges(&self) -> CameraRanges {
        self.ranges
    }

    pub fn unclamped(&self) -> bool {
        self.unclamped
    }

    /// The camera for a `width x height` view.
    pub fn camera(&self, width: u32, height: u32) -> Camera {
        Camera::orbit(&self.orbit, width, height)
    }

    /// Left-drag by (`dx`, `dy`) pixels: dragging right turns the object right (azimuth
    /// decreases), dragging down raises the camera.
    pub fn drag(&mut self, dx: f32, dy: f32) -> bool {
        self.set(OrbitParams {
            azim: self.orbit.azim - dx * ORBIT_DEG_PER_PX,
            elev: self.orbit.elev + dy * ORBIT_DEG_PER_PX,
            ..self.orbit
        })
    }

    /// `steps` wheel steps: positive moves closer.
    pub fn zoom(&mut self, steps: f32) -> bool {
        self.set(OrbitParams {
            dist: self.orbit.dist * ZOOM_PER_STEP.powf(steps),
            ..self.orbit
        })
    }

    /// Middle- or shift-drag by (`dx`, `dy`) pixels in a view `height` pixels high: the
    /// look-at point moves in the image plane so that the point under the cursor at the
    /// look-at depth stays under it.
    pub fn pan(&mut self, dx: f32, dy: f32, height: u32) -> bool {
        let cam = self.camera(height.max(1), height.max(1));
        let per_px = 2.0 * self.orbit.dist * cam.tan_half_fov / height.max(1) as f32;
        let target = Vec3::from_array(self.orbit.lookat) - per_px * (dx * cam.right - dy * cam.up);
        self.set(OrbitParams {
            lookat: target.to_array(),
            ..self.orbit
        })
    }

    /// Sets every value at once (the panel, a script's `set`), then limits it.
    pub fn set(&mut self, p: OrbitParams) -> bool {
        let next = self.limit(p);
        let changed = next != self.orbit;
        self.orbit = next;
        changed
    }

    /// Back to the asset's camera (key R), keeping the field of view.
    pub fn reset(&mut self) -> bool {
        self.set(OrbitParams {
            fov_deg: self.orbit.fov_deg,
            ..self.home
        })
    }

    fn limit(&self, p: OrbitParams) -> OrbitParams {
        if self.unclamped {
            self.ranges.unclamped(p)
        } else {
            self.ranges.clamp(p)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RANGES: CameraRanges = CameraRanges {
        dist: [1.0, 4.0],
        elev: [-10.0, 60.0],
        azim: [0.0, 360.0],
    };
    const HOME: OrbitParams = OrbitParams {
        dist: 2.0,
        elev: 20.0,
        azim: 10.0,
        lookat: [0.0, 0.0, 0.0],
        fov_deg: 50.0,
    };

    fn controller(ranges: CameraRanges, unclamped: bool) -> Controller {
        Controller::new(ranges, unclamped, HOME, HOME)
    }

    #[test]
    fn drag_clamps_elevation_and_wraps_azimuth() {
        let mut c = controller(RANGES, false);
        // 100 px right: azimuth 10 - 40 = -30, wrapped to 330.
        assert!(c.drag(100.0, 0.0));
        assert!((c.orbit().azim - 330.0).abs() < 1e-4, "{:?}", c.orbit());
        // A long drag down stops at the top of the elevation range, and a further drag there
        // changes nothing.
        c.drag(0.0, 1000.0);
        assert_eq!(c.orbit().elev, 60.0);
        assert!(!c.drag(0.0, 10.0));
        c.drag(0.0, -5000.0);
        assert_eq!(c.orbit().elev, -10.0);
        // Many turns stay in [0, 360).
        for _ in 0..50 {
            c.drag(-97.0, 0.0);
            assert!((0.0..360.0).contains(&c.orbit().azim), "{:?}", c.orbit());
        }
    }

    #[test]
    fn partial_azimuth_range_stops_at_its_ends() {
        let mut c = controller(
            CameraRanges {
                azim: [-20.0, 40.0],
                ..RANGES
            },
            false,
        );
        c.drag(1000.0, 0.0);
        assert_eq!(c.orbit().azim, -20.0);
        c.drag(-1000.0, 0.0);
        assert_eq!(c.orbit().azim, 40.0);
    }

    #[test]
    fn zoom_clamps_distance_and_unclamped_does_not() {
        let mut c = controller(RANGES, false);
        c.zoom(100.0);
        assert_eq!(c.orbit().dist, 1.0);
        c.zoom(-100.0);
        assert_eq!(c.orbit().dist, 4.0);
        let mut u = controller(RANGES, true);
        u.zoom(-20.0);
        assert!(u.orbit().dist > 4.0 * 1.5, "{:?}", u.orbit());
        u.drag(0.0, 1000.0);
        assert!(u.orbit().elev > 60.0 && u.orbit().elev < 90.0);
    }

    #[test]
    fn reset_returns_home_and_keeps_fov() {
        let mut c = controller(RANGES, false);
        c.drag(30.0, 40.0);
        c.zoom(3.0);
        c.pan(5.0, 5.0, 100);
        c.set(OrbitParams {
            fov_deg: 30.0,
            ..c.orbit()
        });
        assert!(c.reset());
        assert_eq!(
            c.orbit(),
            OrbitParams {
                fov_deg: 30.0,
                ..HOME
            }
        );
    }

    #[test]
    fn pan_keeps_the_lookat_under_the_cursor() {
        let mut c = controller(RANGES, false);
        let h = 200;
        let before = c.camera(h, h);
        // Pan right by 20 px: the old look-at point must now project 20 px right of centre.
        c.pan(20.0, 0.0, h);
        let after = c.camera(h, h);
        let old_target = Vec3::from_array(HOME.lookat);
        let d = (old_target - after.eye).normalize();
        let x = d.dot(after.right) / d.dot(after.forward);
        let px = (x / after.tan_half_fov + 1.0) * h as f32 / 2.0;
        assert!((px - (h as f32 / 2.0 + 20.0)).abs() < 0.05, "{px}");
        assert!((before.forward - after.forward).length() < 1e-6);
    }

    #[test]
    fn start_outside_the_ranges_is_clamped() {
        let c = Controller::new(
            RANGES,
            false,
            HOME,
            OrbitParams {
                dist: 10.0,
                elev: 80.0,
                ..HOME
            },
        );
        assert_eq!((c.orbit().dist, c.orbit().elev), (4.0, 60.0));
    }
}
