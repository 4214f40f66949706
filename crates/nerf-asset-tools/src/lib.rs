//! `nerf-asset-tools`: synthetic assets, bake, calibrate and compare reports shared by the CLI and xtask.

pub mod fixtures;
pub mod images;
