//! The model prepared for the CPU: the core [`Model`] plus per-level constants the hot loops
//! need. The hash table stays f16 (decoded on load with F16C where available): half the
//! footprint of f32 measured faster, as lookups are cache-miss bound.

use std::sync::OnceLock;

use half::f16;
use nerf_asset_core::conventions::GridMode;
use nerf_asset_core::grid::GridGeometry;
use nerf_asset_core::reference::level_is_dense;
use nerf_asset_core::{Model, SkipBlocks};

use crate::huge::HugeTable;

/// Per-level constants of the hash-grid encoding.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Level {
    pub res: u32,
    pub dense: bool,
    /// Dense and every vertex index below twice the table size (`R + R^2 + R^3 < 2T`,
    /// vertices reach `R`): the index's `% T` is one conditional subtraction. A division
    /// per corner was the encoder's costliest instruction on the demo torus's dense levels.
    pub wraps_once: bool,
    /// The rows this level can touch exceed [`PREFETCH_ABOVE`] bytes: worth prefetching
    /// (a smaller level stays in L1 / L2, where the prefetch loop is pure overhead).
    pub prefetch: bool,
}

impl Level {
    /// The constants of a level of resolution `res` in a table of `table_size` rows of
    /// `row_bytes` each.
    pub(crate) fn new(mode: GridMode, res: u32, table_size: u32, row_bytes: u64) -> Level {
        let dense = level_is_dense(mode, res, table_size);
        let (r, t) = (res as u64, table_size as u64);
        // A dense level reads rows 0..=R + R^2 + R^3 (wrapped into the table).
        let rows = if dense {
            (r + r * r + r * r * r + 1).min(t)
        } else {
            t
        };
        Level {
            res,
            dense,
            wraps_once: dense && r + r * r + r * r * r < 2 * t,
            prefetch: rows.saturating_mul(row_bytes) > PREFETCH_ABOVE,
        }
    }
}

/// Level footprint above which the encoder prefetches its corner rows: half a Zen 2 core's
/// L2 (the measured machine's), about a quarter of most desktop cores'.
const PREFETCH_ABOVE: u64 = 256 << 10;

/// An asset prepared for [`crate::Cpu`]: built by `Backend::prepare`.
#[derive(Debug, Clone)]
pub struct CpuModel {
    pub(crate) core: Model,
    pub(crate) levels: Vec<Level>,
    /// Widest layer input or output of either MLP.
    pub(crate) max_width: usize,
    pub(crate) density: GridGeometry,
    pub(crate) distance: GridGeometry,
    /// The hash table the encoder reads (a copy of `core.table` on huge pages).
    pub(crate) table: HugeTable<f16>,
    /// Empty blocks the march consults instead of the density grid, built by the first
    /// render that uses them (nothing else does: queries, bakes and calibration skip the
    /// ~30 ms a full-size grid takes).
    blocks: OnceLock<SkipBlocks>,
}

impl CpuModel {
    pub(crate) fn new(model: &Model) -> CpuModel {
        let core = model.clone();
        let levels = core
            .res
            .iter()
            .map(|&res| {
                let row_bytes = (core.features * std::mem::size_of::<f16>()) as u64;
                Level::new(
                    core.conventions.grid_mode,
                    res,
                    core.table_size as u32,
                    row_bytes,
                )
            })
            .collect();
        let max_width = core
            .spatial
            .iter()
            .chain(core.vdep.iter())
            .flat_map(|l| [l.n_in, l.n_out])
            .max()
            .unwrap_or(0);
        let geom = |shape: [usize; 3]| GridGeometry {
            shape,
            order: core.conventions.grid_order,
            align: core.conventions.grid_align,
            bbox_min: core.bbox_min,
            bbox_max: core.bbox_max,
        };
        let density = geom(core.density.shape);
        let distance = geom(core.distance.shape);
        CpuModel {
            table: HugeTable::new(&core.table),
            blocks: OnceLock::new(),
            core,
            levels,
            max_width,
            density,
            distance,
        }
    }

    /// The skip blocks of the density grid (built on first use).
    pub(crate) fn blocks(&self) -> &SkipBlocks {
        self.blocks.get_or_init(|| SkipBlocks::new(&self.core))
    }

    /// The backend-independent model this was prepared from.
    pub fn core(&self) -> &Model {
        &self.core
    }

    /// Geometry of the density grid (shape, conventions, bbox).
    pub fn density_geometry(&self) -> &GridGeometry {
        &self.density
    }

    /// Geometry of the distance grid.
    pub fn distance_geometry(&self) -> &GridGeometry {
        &self.distance
    }

    /// Geometry of a grid of `shape` over this model's bbox under its conventions (e.g. a bake target).
    pub fn grid_geometry(&self, shape: [usize; 3]) -> GridGeometry {
        GridGeometry {
            shape,
            ..self.density
        }
    }
}
