//! `nerf-asset`: the facade users depend on. Re-exports the format and core crates and the backends.
pub use nerf_asset_core as core;
pub use nerf_asset_cpu as cpu;
pub use nerf_asset_format as format;
#[cfg(feature = "wgpu")]
pub use nerf_asset_wgpu as wgpu;
