//! The progressive scheduler: which frame to render next. While the camera moves, a reduced
//! resolution chosen from the measured rays per second holds the target frame time; once it
//! rests, full resolution at 1 spp, then the chosen spp. Input restarts the sequence and
//! tells the caller to cancel a refinement in flight.

use std::time::Duration;

/// The default target frame time while the camera moves (30 fps).
pub const DEFAULT_TARGET: Duration = Duration::from_micros(33_333);
/// The smallest fraction of the window's width and height an interactive frame uses.
pub const MIN_SCALE: f32 = 1.0 / 16.0;
/// The scale of the first interactive frame, before any rate has been measured.
const FIRST_SCALE: f32 = 0.25;
/// Weight of the newest measurement in the running rays/s estimate.
const RATE_WEIGHT: f64 = 0.5;
/// The share of the target an interactive frame is sized for. Sized for all of it, the
/// median frame landed just over the target (33.8 ms for 33.3 on the 2-core VM under Xvfb:
/// small frames render fewer rays per second than the estimate from larger ones, and the
/// presenting thread competes for the cores); 85% leaves room for that jitter.
const HEADROOM: f64 = 0.85;

/// What a frame is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Reduced resolution while the camera moves (never cancelled: it is short).
    Moving,
    /// Full resolution, 1 spp, once the camera rests.
    Full,
    /// Full resolution at the chosen spp.
    Refine,
    /// Nothing left to render until the next input.
    Converged,
}

/// One frame to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub stage: Stage,
}

impl Job {
    pub fn rays(&self) -> u64 {
        self.width as u64 * self.height as u64 * self.spp as u64
    }

    /// Whether input cancels this job in flight (refinements only).
    pub fn cancellable(&self) -> bool {
        matches!(self.stage, Stage::Full | Stage::Refine)
    }
}

#[derive(Debug, Clone)]
pub struct Scheduler {
    target: Duration,
    spp: u32,
    stage: Stage,
    /// Input arrived since the current interactive frame was handed out.
    dirty: bool,
    rays_per_s: Option<f64>,
}

impl Scheduler {
    pub fn new(target: Duration, spp: u32) -> Scheduler {
        Scheduler {
            target,
            spp: spp.max(1),
            stage: Stage::Moving,
            dirty: false,
            rays_per_s: None,
        }
    }

    pub fn stage(&self) -> Stage {
        self.stage
    }

    pub fn converged(&self) -> bool {
        self.stage == Stage::Converged
    }

    /// The running estimate of rays per second, once one frame has finished.
    pub fn rays_per_s(&self) -> Option<f64> {
        self.rays_per_s
    }

    /// The spp the view refines to.
    pub fn set_spp(&mut self, spp: u32) {
        self.spp = spp.max(1);
    }

    /// The camera, the options or the window changed: start over from a moving frame.
    /// Returns whether a job `in_flight` should be cancelled.
    pub fn input(&mut self, in_flight: Option<&Job>) -> bool {
        self.dirty = true;
        self.stage = Stage::Moving;
        in_flight.is_some_and(Job::cancellable)
    }

    /// A measured rate is per backend: forget it when the backend changes.
    pub fn forget_rate(&mut self) {
        self.rays_per_s = None;
    }

    /// The next frame for a `width x height` view, or `None` when converged.
    pub fn next(&mut self, width: u32, height: u32) -> Option<Job> {
        let (width, height) = (width.max(1), height.max(1));
        match self.stage {
            Stage::Moving => {
                self.dirty = false;
                let scale = self.scale(width, height);
                Some(Job {
                    width: ((width as f32 * scale).round() as u32).clamp(1, width),
                    height: ((height as f32 * scale).round() as u32).clamp(1, height),
                    spp: 1,
                    stage: Stage::Moving,
                })
            }
            Stage::Full => Some(Job {
                width,
                height,
                spp: 1,
                stage: Stage::Full,
            }),
            Stage::Refine => Some(Job {
                width,
                height,
                spp: self.spp,
                stage: Stage::Refine,
            }),
            Stage::Converged => None,
        }
    }

    /// `job` finished in `elapsed` for a view of `width x height`; moves on when nothing
    /// changed meanwhile.
    pub fn finished(&mut self, job: &Job, elapsed: Duration, width: u32, height: u32) {
        let secs = elapsed.as_secs_f64().max(1e-6);
        let rate = job.rays() as f64 / secs;
        self.rays_per_s = Some(match self.rays_per_s {
            None => rate,
            Some(r) => r + RATE_WEIGHT * (rate - r),
        });
        if self.stage != job.stage || (job.stage == Stage::Moving && self.dirty) {
            // Input arrived while it ran: the next frame is a moving one again.
            return;
        }
        let full = job.width == width.max(1) && job.height == height.max(1);
        self.stage = match job.stage {
            Stage::Moving if !full => Stage::Full,
            Stage::Moving | Stage::Full if self.spp > 1 && job.spp < self.spp => Stage::Refine,
            _ => Stage::Converged,
        };
    }

    /// The fraction of the window's width and height that renders in the target time.
    fn scale(&self, width: u32, height: u32) -> f32 {
        let Some(rate) = self.rays_per_s else {
            return FIRST_SCALE;
        };
        let budget = rate * self.target.as_secs_f64() * HEADROOM;
        let s = (budget / (width as f64 * height as f64)).sqrt() as f32;
        s.clamp(MIN_SCALE, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn moving_resolution_follows_the_measured_rate() {
        let mut s = Scheduler::new(DEFAULT_TARGET, 1);
        let first = s.next(800, 800).unwrap();
        assert_eq!((first.width, first.stage), (200, Stage::Moving));
        // Input during the frame: stays moving, and the next size is from the rate:
        // 40000 rays in 20 ms = 2e6 rays/s; 85% of 33.3 ms holds 56667 rays = 238 x 238.
        s.input(None);
        s.finished(&first, 20 * MS, 800, 800);
        assert_eq!(s.stage(), Stage::Moving);
        let next = s.next(800, 800).unwrap();
        assert!((236..=240).contains(&next.width), "{next:?}");
        assert_eq!(next.width, next.height);
        // A very slow backend stops at the smallest scale, a fast one at full size.
        let mut slow = Scheduler::new(DEFAULT_TARGET, 1);
        let j = slow.next(800, 600).unwrap();
        slow.input(None);
        slow.finished(&j, Duration::from_secs(100), 800, 600);
        assert_eq!(slow.next(800, 600).unwrap().width, 50);
        let mut fast = Scheduler::new(DEFAULT_TARGET, 1);
        let j = fast.next(800, 600).unwrap();
        fast.input(None);
        fast.finished(&j, Duration::from_micros(1), 800, 600);
        let j = fast.next(800, 600).unwrap();
        assert_eq!((j.width, j.height), (800, 600));
    }

    #[test]
    fn rest_refines_to_full_resolution_then_spp_then_converges() {
        let mut s = Scheduler::new(DEFAULT_TARGET, 4);
        let moving = s.next(100, 50).unwrap();
        s.finished(&moving, MS, 100, 50);
        let full = s.next(100, 50).unwrap();
        assert_eq!(
            full,
            Job {
                width: 100,
                height: 50,
                spp: 1,
                stage: Stage::Full
            }
        );
        assert!(full.cancellable() && !moving.cancellable());
        s.finished(&full, 10 * MS, 100, 50);
        let refine = s.next(100, 50).unwrap();
        assert_eq!((refine.spp, refine.stage), (4, Stage::Refine));
        s.finished(&refine, 40 * MS, 100, 50);
        assert!(s.converged());
        assert_eq!(s.next(100, 50), None);
    }

    #[test]
    fn input_cancels_refinement_and_starts_over() {
        let mut s = Scheduler::new(DEFAULT_TARGET, 1);
        let moving = s.next(64, 64).unwrap();
        s.finished(&moving, MS, 64, 64);
        let full = s.next(64, 64).unwrap();
        assert!(s.input(Some(&full)), "a refinement in flight is cancelled");
        assert_eq!(s.stage(), Stage::Moving);
        // A cancelled job reports nothing; the next frame is a moving one.
        assert_eq!(s.next(64, 64).unwrap().stage, Stage::Moving);
        // Input during a moving frame does not cancel it.
        let moving = s.next(64, 64).unwrap();
        assert!(!s.input(Some(&moving)));
    }

    #[test]
    fn full_size_moving_frame_skips_the_full_stage() {
        let mut s = Scheduler::new(DEFAULT_TARGET, 1);
        let j = s.next(4, 4).unwrap();
        s.input(None);
        s.finished(&j, Duration::from_micros(1), 4, 4);
        let j = s.next(4, 4).unwrap();
        assert_eq!((j.width, j.stage), (4, Stage::Moving));
        s.finished(&j, Duration::from_micros(1), 4, 4);
        assert!(s.converged());
    }
}
