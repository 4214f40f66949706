//! Render options, the output image and render statistics, shared by every backend.

use crate::camera::Camera;

/// How a frame is rendered (SEMANTICS.md sections 9-11).
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Samples per pixel; must be a perfect square n^2 (stratified n x n grid).
    pub spp: u32,
    /// Section 9 distance skip (default on).
    pub distance_skip: bool,
    /// Section 9 occupancy skip (default on).
    pub occupancy_skip: bool,
    /// The march's exact shortcuts (default on): empty blocks of the density grid crossed
    /// without reading the grids ([`crate::blocks`]); on the CPU also 8 rays marched at once
    /// in SIMD lanes. They visit and skip exactly the steps the plain march does, so the
    /// image and the statistics do not change; off only to measure or test that.
    pub block_skip: bool,
    pub background: [f32; 3],
    pub exposure: f32,
    pub gamma: f32,
    pub color_temperature: f32,
    /// Also produce the expected termination distance per pixel.
    pub depth: bool,
}

impl RenderOptions {
    /// Options taking the asset's background and colour settings, 1 spp, both skips on.
    pub fn from_asset(asset: &nerf_asset_format::Asset) -> RenderOptions {
        RenderOptions {
            spp: 1,
            distance_skip: true,
            occupancy_skip: true,
            block_skip: true,
            background: asset.background_color(),
            exposure: asset.exposure(),
            gamma: asset.gamma(),
            color_temperature: asset.color_temperature(),
            depth: false,
        }
    }

    /// `n` with `n * n == spp`, or `None` when spp is not a positive perfect square.
    pub fn spp_side(&self) -> Option<u32> {
        let n = (self.spp as f64).sqrt().round() as u32;
        (n > 0 && n * n == self.spp).then_some(n)
    }
}

/// A rendered frame: final clamped RGBA in [0, 1] (alpha = 1 - final transmittance),
/// row-major from the top-left, plus optional depth.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    /// `rgba[(y * width + x) * 4 + c]`.
    pub rgba: Vec<f32>,
    /// Expected termination distance per pixel (`sum w_i t_i / sum w_i`, 0 where nothing was hit).
    pub depth: Option<Vec<f32>>,
    pub stats: RenderStats,
}

/// Counters a render reports in its summary.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RenderStats {
    /// Primary rays (pixels x spp).
    pub rays: u64,
    /// Marching steps visited (evaluated + skipped by occupancy); distance jumps count once each.
    pub steps: u64,
    /// Samples at which the MLPs were evaluated.
    pub samples_evaluated: u64,
    /// Steps skipped by the occupancy test.
    pub skipped_occupancy: u64,
    /// Distance-skip jumps taken.
    pub skipped_distance: u64,
}

impl RenderStats {
    pub fn add(&mut self, o: &RenderStats) {
        self.rays += o.rays;
        self.steps += o.steps;
        self.samples_evaluated += o.samples_evaluated;
        self.skipped_occupancy += o.skipped_occupancy;
        self.skipped_distance += o.skipped_distance;
    }
}

/// A camera plus options: everything `Backend::render` needs besides the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub camera: Camera,
    pub options: RenderOptions,
}
