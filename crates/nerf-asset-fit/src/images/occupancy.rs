//! The occupancy grid that lets training skip empty space (instant-ngp's scheme): a cubic
//! grid of cells over the bbox, each holding a decayed maximum of the density sampled in it.
//! Every `update`, all cells decay by 0.95 and a random quarter of them take the max with
//! the network's sigma at a random point inside; a cell is occupied while its value exceeds
//! `min(mean, 0.01 / dt)` (instant-ngp's minimum optical thickness 0.01 per march step, or the
//! mean when the mean is lower). Cells start occupied (infinite), so training begins
//! brute-force and prunes as the network learns.

use glam::{UVec3, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::kernels::predict;
use crate::net::Network;

use super::march::sigma_of;

/// The decay of a cell's value per update.
pub const DECAY: f32 = 0.95;

#[derive(Debug, Clone)]
pub struct Occupancy {
    lo: Vec3,
    hi: Vec3,
    n: u32,
    value: Vec<f32>,
    occupied: Vec<bool>,
    min_threshold: f32,
}

impl Occupancy {
    /// `n`^3 cells over `bbox`, all occupied; `dt` the march step.
    pub fn new(bbox: (Vec3, Vec3), n: u32, dt: f32) -> Occupancy {
        let cells = (n as usize).pow(3);
        Occupancy {
            lo: bbox.0,
            hi: bbox.1,
            n,
            value: vec![f32::INFINITY; cells],
            occupied: vec![true; cells],
            min_threshold: 0.01 / dt,
        }
    }

    fn cell_of(&self, p: Vec3) -> usize {
        let g = ((p - self.lo) / (self.hi - self.lo) * self.n as f32)
            .clamp(Vec3::ZERO, Vec3::splat(self.n as f32 - 1.0));
        let c = g.as_uvec3();
        ((c.x * self.n + c.y) * self.n + c.z) as usize
    }

    /// Whether the training march evaluates a sample at `p`.
    #[inline]
    pub fn occupied(&self, p: Vec3) -> bool {
        self.occupied[self.cell_of(p)]
    }

    /// Fraction of cells occupied.
    pub fn occupied_fraction(&self) -> f64 {
        self.occupied.iter().filter(|&&o| o).count() as f64 / self.occupied.len() as f64
    }

    /// One update from `net` (see the module doc).
    pub fn update(&mut self, net: &Network, rng: &mut ChaCha8Rng) {
        let n = self.n;
        let cells = self.value.len();
        let size = (self.hi - self.lo) / n as f32;
        let picks: Vec<usize> = (0..cells / 4).map(|_| rng.gen_range(0..cells)).collect();
        let points: Vec<Vec3> = picks
            .iter()
            .map(|&i| {
                let i = i as u32;
                let c = UVec3::new(i / (n * n), i / n % n, i % n).as_vec3();
                let j = Vec3::new(rng.gen(), rng.gen(), rng.gen());
                self.lo + (c + j) * size
            })
            .collect();
        let dirs = vec![Vec3::Z; points.len()];
        let (s, _) = predict(net, &points, &dirs);
        let so = net.shape.spatial_out();
        self.value.iter_mut().for_each(|v| *v *= DECAY);
        for (k, &i) in picks.iter().enumerate() {
            let sigma = sigma_of(s[k * so]);
            let v = &mut self.value[i];
            *v = if v.is_finite() { v.max(sigma) } else { sigma };
        }
        let finite: Vec<f32> = self
            .value
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let mean = finite.iter().map(|&v| v as f64).sum::<f64>() / finite.len().max(1) as f64;
        let thr = (mean as f32).min(self.min_threshold);
        for (o, &v) in self.occupied.iter_mut().zip(&self.value) {
            *o = v > thr;
        }
    }
}
