//! `nerf-asset-tools`: synthetic assets, bake, calibrate and compare reports shared by the CLI and xtask.
//!
//! What it is for: building synthetic assets in memory ([`synth`]), rebaking density and
//! distance grids from the MLP ([`bake`], with the exact distance transform in [`edt`]),
//! the SEMANTICS.md section 8 consistency check ([`check_density`]), the `inspect --json`
//! overview ([`inspect`]), convention recovery
//! ([`calibrate`], section 13), table files ([`tables`]: CSV, JSON, NPY, NPZ) and the
//! query itself ([`query_io`]), per-stage benchmarks through the engine ([`bench`]), turntables ([`turntable`]: GIF, MP4, numbered PNGs). Everything is generic over `nerf_asset_core::Backend`. What it is not: no argument parsing or progress
//! bars (the CLI drives those through callbacks), no file format code (the format crate).

pub mod bake;
pub mod bench;
pub mod calibrate;
pub mod check_density;
pub mod compare;
pub mod edt;
pub mod error;
pub mod images;
pub mod inspect;
pub mod mesh;
pub mod query_io;
pub mod synth;
pub mod tables;
pub mod turntable;

pub use error::ToolsError;
