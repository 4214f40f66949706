//! Shared helpers for the test suites: seeded synthetic assets of any shape, the shared
//! wgpu device (with the skip rules), and SEMANTICS.md section 14 comparisons that report
//! the worst cases.

pub mod assets;
pub mod compare;
pub mod gpu;
