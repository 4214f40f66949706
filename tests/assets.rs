//! The testkit's asset specs ([`nerf_asset_testkit::specs`]) with the core functions they
//! take filled in, and every `Conventions` combination.

use nerf_asset_core::model::q_tau;
use nerf_asset_core::reference::hash_vertex;
use nerf_asset_format::Asset;
use nerf_asset_testkit::specs;

pub use nerf_asset_testkit::specs::{directions, points, quantize_density, Spec};

/// The asset of `spec` ([`specs::build`]).
pub fn build(spec: &Spec) -> Asset {
    specs::build(spec, q_tau)
}

/// The analytic sphere ([`specs::sphere`]) with placeholder grids.
pub fn sphere() -> Asset {
    specs::sphere(hash_vertex)
}

/// `asset` with grids from `s0` ([`specs::with_baked_grids`]).
pub fn with_baked_grids(
    asset: &Asset,
    s0: &[f32],
    density_shape: [usize; 3],
    distance_shape: [usize; 3],
) -> Asset {
    specs::with_baked_grids(asset, s0, density_shape, distance_shape, q_tau)
}

/// Every `Conventions` combination that can change a result (2^8 * 3 = 768 values).
pub fn all_conventions() -> Vec<nerf_asset_core::Conventions> {
    use nerf_asset_core::*;
    let mut out = Vec::new();
    for bits in 0u32..256 {
        for cm in [
            ColorMode::Additive,
            ColorMode::LogitSum,
            ColorMode::Deferred,
        ] {
            let b = |i: u32| bits >> i & 1 == 1;
            out.push(Conventions {
                bbox_order: if b(0) { BboxOrder::Xzy } else { BboxOrder::Xyz },
                weight_layout: if b(1) {
                    WeightLayout::ImporterTransposed
                } else {
                    WeightLayout::Readme
                },
                warp: if b(2) { Warp::Bbox } else { Warp::Bound },
                grid_mode: if b(3) {
                    GridMode::Tcnn
                } else {
                    GridMode::UniformHash
                },
                feature_activation: if b(4) {
                    FeatureActivation::Sigmoid
                } else {
                    FeatureActivation::None
                },
                dir_encoding: if b(5) {
                    DirEncoding::Interleaved
                } else {
                    DirEncoding::Sin3cos3
                },
                dir_pi: b(6),
                color_mode: cm,
                grid_order: if b(7) { GridOrder::F } else { GridOrder::C },
                grid_align: if bits % 3 == 0 {
                    GridAlign::Cell
                } else {
                    GridAlign::Node
                },
            });
        }
    }
    out
}
