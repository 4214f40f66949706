//! `nerf-asset-cpu`: the CPU reference backend (rayon). Placeholder until issue 3 lands.
