//! Turning logical weights and a table into a [`nerf_asset_format::Asset`].

use half::f16;
use nerf_asset_core::{BboxOrder, Conventions};
use nerf_asset_format::{defaults, mlp, Asset, Grid, HashGrid, Layer, Optional};
use serde_json::Map;

use super::shape::SynthShape;

/// A layer as logical row-major `w[i * n_out + o]` plus bias.
#[derive(Debug, Clone)]
pub(crate) struct Logical {
    pub n_in: usize,
    pub n_out: usize,
    pub w: Vec<f32>,
    pub b: Vec<f32>,
}

impl Logical {
    pub fn zeros(n_in: usize, n_out: usize) -> Logical {
        Logical {
            n_in,
            n_out,
            w: vec![0.0; n_in * n_out],
            b: vec![0.0; n_out],
        }
    }

    pub fn set(&mut self, i: usize, o: usize, v: f32) {
        self.w[i * self.n_out + o] = v;
    }

    /// Packs under the conventions' weight layout, so the asset means the same thing when read
    /// under those conventions.
    pub fn pack(&self, conventions: &Conventions) -> Layer {
        Layer {
            weight: mlp::pack(conventions.weight_layout, &self.w, self.n_in, self.n_out),
            weight_shape: vec![(self.n_in * self.n_out) as u64],
            bias: self.b.clone(),
            bias_shape: vec![self.n_out as u64],
        }
    }
}

/// The (n_in, n_out) of every layer of an MLP with `widths` fed `n_in` inputs.
pub(crate) fn layer_dims(n_in: usize, widths: &[usize]) -> Vec<(usize, usize)> {
    let mut dims = Vec::with_capacity(widths.len());
    let mut prev = n_in;
    for &w in widths {
        dims.push((prev, w));
        prev = w;
    }
    dims
}

/// Stores a bbox under the conventions' `bbox_order`.
pub(crate) fn stored_bbox(v: [f32; 3], conventions: &Conventions) -> [f32; 3] {
    match conventions.bbox_order {
        BboxOrder::Xyz => v,
        BboxOrder::Xzy => [v[0], v[2], v[1]],
    }
}

/// Placeholder grids of the right shapes; `bake` replaces them.
fn placeholder(shape: [usize; 3], max: f32) -> Grid {
    Grid {
        shape,
        data: vec![0; shape.iter().product()],
        max,
    }
}

/// Builds the asset (grids left as placeholders: density all 0 with density_max 1, distance
/// all 0 with distance_max 0). Optional keys are set only where the shape differs from the
/// spec default, so default-shaped assets carry the reference exporter's key set.
pub(crate) fn asset(
    shape: &SynthShape,
    res: Vec<u32>,
    table: Vec<f16>,
    spatial: &[Logical],
    vdep: &[Logical],
    conventions: &Conventions,
    mut optional: Optional,
) -> Asset {
    let spatial_n = spatial.len() as u32;
    let vdep_n = vdep.len() as u32;
    if spatial_n != defaults::SPATIAL_MLP_LAYER_NUM {
        optional.spatial_mlp_layer_num = Some(spatial_n);
    }
    if vdep_n != defaults::VDEP_MLP_LAYER_NUM {
        optional.vdep_mlp_layer_num = Some(vdep_n);
    }
    if shape.viewdir_pos_freq != defaults::VIEWDIR_POS_FREQ {
        optional.viewdir_pos_freq = Some(shape.viewdir_pos_freq);
    }
    Asset {
        hash_grid: HashGrid {
            shape: [shape.levels, shape.table_size, shape.features],
            res,
            table,
        },
        spatial_mlp: spatial.iter().map(|l| l.pack(conventions)).collect(),
        vdep_mlp: vdep.iter().map(|l| l.pack(conventions)).collect(),
        density: placeholder(shape.density_shape, 1.0),
        distance: placeholder(shape.distance_shape, 0.0),
        sigma_threshold: defaults::sigma_threshold(),
        optional,
        mesh: None,
        unknown: Map::new(),
    }
}
