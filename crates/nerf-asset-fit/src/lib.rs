//! `nerf-asset-fit`: the trainer that *creates* ADOBE_nerf_asset models.
//!
//! What it is for: the forward and backward passes of the spec's fixed architecture (hash-grid
//! encoding, spatial and view-dependent MLPs, SEMANTICS.md's activations and colour path), the
//! optimizer, export to the format, and the sources of supervision (a textured mesh; posed
//! images). What it is not: a general autodiff library (the architecture is fixed, so its
//! gradients are written by hand), a renderer (it checks itself with the engine's render), or
//! a file writer of its own (it writes through the format's writer).

pub mod oracle;

pub use oracle::SurfaceOracle;
pub mod error;
pub mod kernels;
pub mod net;

pub use error::FitError;
pub use kernels::{
    AdamConfig, Batch, CpuKernels, DensityTarget, LossWeights, SampleGrad, StepStats, TrainKernels,
};
pub use net::{NetShape, Network, Preset};
pub mod analytic;
pub mod coarse;
pub mod distill;
pub mod eval;
pub mod export;
pub mod images;
pub mod mesh;
pub mod mesh_fit;
pub mod mesh_oracle;
pub mod metrics;
pub mod poses;
pub mod procedural;
pub mod reference;
pub mod request;

pub use mesh::{Mesh, MeshError};
pub use mesh_oracle::{Appearance, LightRig, MeshOracle};
pub use poses::{Dataset, PoseFrame, PosesError};
pub use reference::{render_reference, ReferenceOptions};
