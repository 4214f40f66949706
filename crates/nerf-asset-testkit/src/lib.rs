//! `nerf-asset-testkit`: test-only helpers shared by the workspace's tests, benches, fuzz
//! seeds and `cargo xtask gen-fixtures` (never a dependency of a library or front end).
//!
//! What it is for: seeded example assets valid by construction ([`example`]), seeded random
//! assets of any shapes and a solid box known in closed form ([`shapes`]), the root suites'
//! asset specs with baked grids and the analytic sphere ([`specs`]), and the hostile
//! corpus of invalid and loadable-but-odd files with the code and path the reader must report
//! for each ([`hostile`]), transforms.json poses ([`poses`]) and the skip log `cargo xtask
//! test` counts ([`test_log`]). It depends on the format crate only, so any crate may use it.

pub mod example;
pub mod hostile;
pub mod poses;
pub mod shapes;
pub mod specs;
pub mod test_log;
