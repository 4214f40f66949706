//! `nerf-asset-wgpu`: the GPU backend (wgpu, WGSL compute). Placeholder until issue 5 lands.
