//! The one test binary: conformance per backend and the CPU-vs-wgpu differential suite.

#[macro_use]
mod conformance;
mod differential;
mod fitted;
mod fullsize;
mod skew;

mod cpu {
    conformance!(|_name: &str| Some(nerf_asset_cpu::Cpu::new()));
}

mod wgpu {
    conformance!(nerf_asset_tests::gpu::wgpu_for);
}

mod facade;
mod golden;
