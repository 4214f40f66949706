//! Export of a trained [`Network`] to a complete `ADOBE_nerf_asset`: the f16 table, the MLPs
//! in the spec's 4 x 4 packing (the format crate's `mlp::pack`, `readme` layout), the bbox,
//! `warp_bound`, the sigma threshold, camera defaults and ranges that frame the object and the
//! background; then the density and distance grids baked from the network with the tools'
//! bake, so the asset renders as it trained.

use glam::Vec3;
use half::f16;
use serde_json::Map;

use nerf_asset_core::{Backend, CancelToken, Conventions, WeightLayout};
use nerf_asset_format::{defaults, mlp, Asset, Grid, HashGrid, Layer, Optional};
use nerf_asset_tools::bake::{self, BakeOptions, BakeProgress};

use crate::error::FitError;
use crate::net::{Dense, Network};

/// The vertical field of view the camera defaults are framed for (SEMANTICS.md section 10).
const FOV_DEG: f32 = 50.0;

/// Where the asset is and how it is shown.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    pub bbox_min: Vec3,
    pub bbox_max: Vec3,
    /// The bounds of the content itself (the camera frames these).
    pub content_min: Vec3,
    pub content_max: Vec3,
    pub background: [f32; 3],
    pub density_shape: [usize; 3],
    pub distance_shape: [usize; 3],
    pub cancel: Option<CancelToken>,
}

/// The march step of SEMANTICS.md section 9 for a bbox: its diagonal over 1000 steps.
pub fn march_step(bbox_min: Vec3, bbox_max: Vec3) -> f32 {
    (bbox_max - bbox_min).length() / 1000.0
}

/// The sigma threshold written: instant-ngp's minimum optical thickness 0.01 per march step
/// (`0.01 / dt`, SEMANTICS.md section 9; the spec's default for the default box).
pub fn sigma_threshold(bbox_min: Vec3, bbox_max: Vec3) -> f32 {
    0.01 / march_step(bbox_min, bbox_max)
}

fn pack(l: &Dense) -> Layer {
    Layer {
        weight: mlp::pack(WeightLayout::Readme, &l.w, l.n_in, l.n_out),
        weight_shape: vec![(l.n_in * l.n_out) as u64],
        bias: l.b.clone(),
        bias_shape: vec![l.n_out as u64],
    }
}

/// Camera defaults that frame a box of content: looking at its centre from a distance at
/// which its bounding sphere fills about 80% of the vertical field of view.
fn camera(o: &mut Optional, lo: Vec3, hi: Vec3) {
    let centre = (lo + hi) / 2.0;
    let radius = ((hi - lo).length() / 2.0).max(1e-6);
    let dist = radius / (FOV_DEG.to_radians() / 2.0).sin() / 0.8;
    o.camera_lookat_xyz = Some(centre.to_array());
    o.camera_dist = Some(dist);
    o.camera_dist_minmax = Some([radius * 1.05, dist * 4.0]);
    o.camera_elev = Some(30.0);
    o.camera_elev_minmax = Some([-80.0, 80.0]);
    o.camera_azim = Some(defaults::CAMERA_AZIM);
    o.camera_azim_minmax = Some([0.0, 360.0]);
}

/// The network as an asset with placeholder grids (bake replaces them).
pub fn unbaked_asset(net: &Network, opt: &ExportOptions) -> Result<Asset, FitError> {
    if net.table.iter().any(|v| !v.is_finite())
        || net
            .spatial
            .iter()
            .chain(&net.vdep)
            .any(|l| l.w.iter().chain(&l.b).any(|v| !v.is_finite()))
    {
        return Err(FitError::Options(
            "the network has non-finite parameters".into(),
        ));
    }
    let s = &net.shape;
    let mut o = Optional {
        bbox_min_xzy: Some(opt.bbox_min.to_array()),
        bbox_max_xzy: Some(opt.bbox_max.to_array()),
        background_color: Some(opt.background),
        warp_bound: Some(net.warp_bound),
        ..Optional::default()
    };
    camera(&mut o, opt.content_min, opt.content_max);
    if net.spatial.len() as u32 != defaults::SPATIAL_MLP_LAYER_NUM {
        o.spatial_mlp_layer_num = Some(net.spatial.len() as u32);
    }
    if net.vdep.len() as u32 != defaults::VDEP_MLP_LAYER_NUM {
        o.vdep_mlp_layer_num = Some(net.vdep.len() as u32);
    }
    if s.viewdir_pos_freq as u32 != defaults::VIEWDIR_POS_FREQ {
        o.viewdir_pos_freq = Some(s.viewdir_pos_freq as u32);
    }
    let grid = |shape: [usize; 3], max: f32| Grid {
        shape,
        data: vec![0; shape.iter().product()],
        max,
    };
    Ok(Asset {
        hash_grid: HashGrid {
            shape: [s.levels, s.table_size, s.features],
            res: s.res.clone(),
            table: net.table.iter().map(|&v| f16::from_f32(v)).collect(),
        },
        spatial_mlp: net.spatial.iter().map(pack).collect(),
        vdep_mlp: net.vdep.iter().map(pack).collect(),
        density: grid(opt.density_shape, 1.0),
        distance: grid(opt.distance_shape, 0.0),
        sigma_threshold: sigma_threshold(opt.bbox_min, opt.bbox_max),
        optional: o,
        mesh: None,
        unknown: Map::new(),
    })
}

/// The complete asset: [`unbaked_asset`] with both grids baked on the CPU backend under the
/// default conventions (the ones the network was trained under).
pub fn export(
    net: &Network,
    opt: &ExportOptions,
    progress: &mut dyn FnMut(BakeProgress),
) -> Result<Asset, FitError> {
    export_on(nerf_asset::Engine::cpu().backend(), net, opt, progress)
}

/// [`export`] with the grids baked on `backend` (`gen-fixtures` bakes its fitted fixture on
/// a one-thread generic CPU, so its bytes do not depend on the machine).
pub fn export_on<B: Backend>(
    backend: &B,
    net: &Network,
    opt: &ExportOptions,
    progress: &mut dyn FnMut(BakeProgress),
) -> Result<Asset, FitError> {
    let asset = unbaked_asset(net, opt)?;
    let options = BakeOptions {
        cancel: opt.cancel.clone(),
        ..BakeOptions::default()
    };
    let (asset, _) = bake::bake(backend, &asset, &Conventions::default(), &options, progress)?;
    Ok(asset)
}
