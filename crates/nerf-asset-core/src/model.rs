//! The prepared, backend-independent model: an [`Asset`] read under a [`Conventions`].
//!
//! Both backends build from this one value, so the decisions that must be identical on
//! every backend (weight unpacking, bbox order, `q_tau`, step length) are made once, here,
//! on the CPU (SEMANTICS.md sections 3, 8 and 9).

use std::sync::Arc;

use glam::Vec3;
use half::f16;
use nerf_asset_format::{mlp, Asset, Grid, Layer};

use crate::conventions::{BboxOrder, Conventions};
use crate::error::CoreError;

/// SEMANTICS.md section 9: the bbox diagonal is marched in this many steps.
pub const MARCH_STEPS: f32 = 1000.0;

/// One dense layer, logical row-major `w[i * n_out + o]` (row = input).
#[derive(Debug, Clone, PartialEq)]
pub struct DenseLayer {
    pub n_in: usize,
    pub n_out: usize,
    pub w: Vec<f32>,
    pub b: Vec<f32>,
}

/// The large arrays of a model, shared.
struct Payloads {
    table: Arc<Vec<f16>>,
    density: Arc<Grid>,
    distance: Arc<Grid>,
}

/// The asset prepared for inference.
#[derive(Debug, Clone)]
pub struct Model {
    pub conventions: Conventions,
    /// Hash grid `[L, T, F]`.
    pub levels: usize,
    pub table_size: usize,
    pub features: usize,
    pub res: Vec<u32>,
    /// `table[(l * T + t) * F + f]`, as stored (decode with `f16::to_f32`, exact). The
    /// table and the grids are shared (`Arc`): backends and scenes keep the model without
    /// copying the hundreds of MiB a full-size asset holds.
    pub table: Arc<Vec<f16>>,
    pub spatial: Vec<DenseLayer>,
    pub vdep: Vec<DenseLayer>,
    pub density: Arc<Grid>,
    pub distance: Arc<Grid>,
    pub sigma_threshold: f32,
    /// SEMANTICS.md section 8: smallest q with `density_max * q / 255 > ln(sigma_threshold)`; 256 if none.
    pub q_tau: u32,
    /// Asset-frame bbox after `bbox_order`.
    pub bbox_min: Vec3,
    pub bbox_max: Vec3,
    pub warp_bound: f32,
    pub viewdir_pos_freq: usize,
    pub split_diffuse_vdep: bool,
    /// Spatial outputs beyond the first 4 (density + diffuse): the features fed to vdep.
    pub n_spatial_features: usize,
    /// SEMANTICS.md section 9: `|bbox_max - bbox_min| / 1000`.
    pub dt: f32,
    /// SEMANTICS.md section 9: length of the vector of distance-grid node spacings.
    pub distance_spacing: f32,
}

fn dense_layers(
    layers: &[Layer],
    layout: mlp::WeightLayout,
    which: &str,
) -> Result<Vec<DenseLayer>, CoreError> {
    let mut out = Vec::with_capacity(layers.len());
    for (k, layer) in layers.iter().enumerate() {
        let (n_in, n_out) = (layer.n_in(), layer.n_out());
        if n_out == 0 || n_in * n_out != layer.weight.len() || n_in % 4 != 0 || n_out % 4 != 0 {
            return Err(CoreError::Shape(format!(
                "{which}_mlp_l{k}: weight length {} and bias length {} do not form an n_in x n_out layer with multiples of 4",
                layer.weight.len(),
                layer.bias.len()
            )));
        }
        if let Some(prev) = out.last().map(|p: &DenseLayer| p.n_out) {
            if prev != n_in {
                return Err(CoreError::Shape(format!(
                    "{which}_mlp_l{k}: n_in {n_in} does not match the previous layer's n_out {prev}"
                )));
            }
        }
        out.push(DenseLayer {
            n_in,
            n_out,
            w: mlp::unpack(layout, &layer.weight, n_in, n_out),
            b: layer.bias.clone(),
        });
    }
    if out.is_empty() {
        return Err(CoreError::Shape(format!("{which}_mlp has no layers")));
    }
    Ok(out)
}

/// SEMANTICS.md section 8: `q_tau`, computed in f32 in the stated order.
pub fn q_tau(density_max: f32, sigma_threshold: f32) -> u32 {
    let tau = sigma_threshold.ln();
    (0u32..=255)
        .find(|&q| (density_max * q as f32) / 255.0 > tau)
        .unwrap_or(256)
}

impl Model {
    /// Prepares `asset` under `conventions`. Fails only on shapes that do not chain (an asset
    /// that passed the format crate's validation always prepares). The hash table and the
    /// grids are copied; [`Model::from_asset`] moves them instead.
    pub fn new(asset: &Asset, conventions: &Conventions) -> Result<Model, CoreError> {
        let payloads = Payloads {
            table: Arc::new(asset.hash_grid.table.clone()),
            density: Arc::new(asset.density.clone()),
            distance: Arc::new(asset.distance.clone()),
        };
        Model::assemble(asset, payloads, conventions)
    }

    /// [`Model::new`] taking the asset: its hash table and grids (nearly all of a full-size
    /// asset's memory) move into the model instead of being copied.
    pub fn from_asset(mut asset: Asset, conventions: &Conventions) -> Result<Model, CoreError> {
        let take = |g: &mut Grid| Grid {
            shape: g.shape,
            data: std::mem::take(&mut g.data),
            max: g.max,
        };
        let payloads = Payloads {
            table: Arc::new(std::mem::take(&mut asset.hash_grid.table)),
            density: Arc::new(take(&mut asset.density)),
            distance: Arc::new(take(&mut asset.distance)),
        };
        Model::assemble(&asset, payloads, conventions)
    }

    /// The model of `asset` whose large arrays are `payloads` (the asset's own are not read).
    fn assemble(
        asset: &Asset,
        payloads: Payloads,
        conventions: &Conventions,
    ) -> Result<Model, CoreError> {
        let Payloads {
            table,
            density,
            distance,
        } = payloads;
        let [levels, table_size, features] = asset.hash_grid.shape;
        if asset.hash_grid.res.len() != levels
            || table.len() != levels * table_size * features
            || table_size == 0
        {
            return Err(CoreError::Shape(
                "hash_grid: shape, resolutions and table length disagree".into(),
            ));
        }
        let spatial = dense_layers(&asset.spatial_mlp, conventions.weight_layout, "spatial")?;
        let vdep = dense_layers(&asset.vdep_mlp, conventions.weight_layout, "vdep")?;
        if spatial[0].n_in != levels * features {
            return Err(CoreError::Shape(format!(
                "spatial_mlp_l0: n_in {} != levels x features = {levels} x {features}",
                spatial[0].n_in
            )));
        }
        let spatial_out = spatial.last().map(|l| l.n_out).unwrap_or(0);
        if spatial_out < 4 {
            return Err(CoreError::Shape(format!(
                "spatial MLP outputs {spatial_out} values, at least 4 needed"
            )));
        }
        let n_spatial_features = spatial_out - 4;
        let viewdir_pos_freq = asset.viewdir_pos_freq() as usize;
        if vdep[0].n_in != n_spatial_features + 6 * viewdir_pos_freq {
            return Err(CoreError::Shape(format!(
                "vdep_mlp_l0: n_in {} != (spatial out - 4) + 6 x viewdir_pos_freq = {n_spatial_features} + 6 x {viewdir_pos_freq}",
                vdep[0].n_in
            )));
        }
        if vdep.last().map(|l| l.n_out).unwrap_or(0) < 3 {
            return Err(CoreError::Shape(
                "vdep MLP must output at least 3 values".into(),
            ));
        }
        for (name, g) in [("density", &*density), ("distance_grid", &*distance)] {
            if g.shape.contains(&0) || g.data.len() != g.shape.iter().product::<usize>() {
                return Err(CoreError::Shape(format!(
                    "{name}: shape {:?} does not match {} values",
                    g.shape,
                    g.data.len()
                )));
            }
        }
        let read = |v: [f32; 3]| match conventions.bbox_order {
            BboxOrder::Xyz => Vec3::from_array(v),
            BboxOrder::Xzy => Vec3::new(v[0], v[2], v[1]),
        };
        let bbox_min = read(asset.bbox_min_xzy());
        let bbox_max = read(asset.bbox_max_xzy());
        let extent = bbox_max - bbox_min;
        let spacing = |n: usize| match conventions.grid_align {
            crate::GridAlign::Node => 1.0 / (n.max(2) - 1) as f32,
            crate::GridAlign::Cell => 1.0 / n as f32,
        };
        let s = distance.shape;
        let distance_spacing =
            (extent * Vec3::new(spacing(s[0]), spacing(s[1]), spacing(s[2]))).length();
        Ok(Model {
            conventions: *conventions,
            levels,
            table_size,
            features,
            res: asset.hash_grid.res.clone(),
            q_tau: q_tau(density.max, asset.sigma_threshold),
            table,
            spatial,
            vdep,
            density,
            distance,
            sigma_threshold: asset.sigma_threshold,
            bbox_min,
            bbox_max,
            warp_bound: asset.warp_bound(),
            viewdir_pos_freq,
            split_diffuse_vdep: asset.split_diffuse_vdep(),
            n_spatial_features,
            dt: extent.length() / MARCH_STEPS,
            distance_spacing,
        })
    }

    /// Number of spatial MLP outputs (16 by default).
    pub fn spatial_outputs(&self) -> usize {
        self.spatial.last().map(|l| l.n_out).unwrap_or(0)
    }

    /// Number of vdep MLP outputs (4 by default).
    pub fn vdep_outputs(&self) -> usize {
        self.vdep.last().map(|l| l.n_out).unwrap_or(0)
    }

    /// Length of the encoded vector, `L * F`.
    pub fn encoded_len(&self) -> usize {
        self.levels * self.features
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q_tau_default_threshold() {
        // tau = ln(sqrt(25/3)) = 1.0601; with density_max = 10, q/255*10 > 1.0601 first at q = 28.
        assert_eq!(q_tau(10.0, (25.0f32 / 3.0).sqrt()), 28);
        assert_eq!(q_tau(0.5, (25.0f32 / 3.0).sqrt()), 256);
        // sigma_threshold below 1 gives tau < 0, so every node is occupied (q = 0 included).
        assert_eq!(q_tau(1.0, 0.5), 0);
    }
}
