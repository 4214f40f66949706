//! Per-point queries (SEMANTICS.md sections 5-7): what [`Backend::query`] returns, and the
//! one composition of raw MLP outputs into density, diffuse, features and sample colour.
//!
//! Backends compute the raw outputs; [`QueryOutput::compose`] turns them into the named
//! fields with core's reference functions. The CPU backend's fused query pass applies the
//! same functions lane by lane (so the two agree bit for bit); tools only read and write
//! tables of these fields.
//!
//! [`Backend::query`]: crate::Backend::query

use glam::Vec3;

use crate::error::BackendError;
use crate::model::Model;
use crate::reference::{activate_feature, density_from_raw, sample_color, sigmoid};

/// Everything a query reports per point; flat arrays, one stride per field, point-major.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryOutput {
    /// Number of points.
    pub len: usize,
    /// Raw spatial MLP output `s`, stride [`QueryOutput::spatial_stride`].
    pub spatial: Vec<f32>,
    pub spatial_stride: usize,
    /// `exp(min(s0, 15))`.
    pub sigma: Vec<f32>,
    /// `sigmoid(s[1..4])`.
    pub diffuse: Vec<[f32; 3]>,
    /// `s[4..]` after `feature_activation`, stride [`QueryOutput::feature_stride`].
    pub features: Vec<f32>,
    pub feature_stride: usize,
    /// Raw vdep output `v`, stride [`QueryOutput::vdep_stride`]; empty without directions.
    pub vdep: Vec<f32>,
    pub vdep_stride: usize,
    /// Per-sample colour (section 7); empty without directions. Under `deferred` this is
    /// the colour the pixel would get from this one sample alone with full weight
    /// (`min(diffuse + spec, 1)`, i.e. the additive value).
    pub color: Vec<[f32; 3]>,
}

impl QueryOutput {
    /// Composes the named fields from raw spatial outputs (stride `model.spatial_outputs()`)
    /// and, when directions were given, raw vdep outputs (stride `model.vdep_outputs()`).
    pub fn compose(
        model: &Model,
        spatial: Vec<f32>,
        vdep: Option<Vec<f32>>,
    ) -> Result<QueryOutput, BackendError> {
        let (so, nf, vo) = (
            model.spatial_outputs(),
            model.n_spatial_features,
            model.vdep_outputs(),
        );
        let len = spatial.len().checked_div(so).unwrap_or(0);
        if len * so != spatial.len() || vdep.as_ref().is_some_and(|v| v.len() != len * vo) {
            return Err(BackendError::Other(format!(
                "query: raw outputs of {} spatial and {:?} vdep values do not match strides {so} and {vo}",
                spatial.len(),
                vdep.as_ref().map(Vec::len)
            )));
        }
        let act = model.conventions.feature_activation;
        let mut q = QueryOutput {
            len,
            sigma: Vec::with_capacity(len),
            diffuse: Vec::with_capacity(len),
            features: Vec::with_capacity(len * nf),
            feature_stride: nf,
            vdep: Vec::new(),
            vdep_stride: vo,
            color: Vec::new(),
            spatial_stride: so,
            spatial: Vec::new(),
        };
        for s in spatial.chunks_exact(so.max(1)).take(len) {
            q.sigma.push(density_from_raw(s[0]));
            q.diffuse.push([1, 2, 3].map(|j| sigmoid(s[j])));
            q.features
                .extend(s[4..4 + nf].iter().map(|&f| activate_feature(act, f)));
        }
        if let Some(v) = vdep {
            q.color = spatial
                .chunks_exact(so.max(1))
                .zip(v.chunks_exact(vo.max(1)))
                .map(|(s, v)| {
                    sample_color(
                        model.conventions.color_mode,
                        model.split_diffuse_vdep,
                        [s[1], s[2], s[3]],
                        [v[0], v[1], v[2]],
                    )
                })
                .collect();
            q.vdep = v;
        }
        q.spatial = spatial;
        Ok(q)
    }

    /// The raw features `s[4..]` of every point (the vdep MLP's spatial input).
    pub fn raw_features(spatial: &[f32], model: &Model) -> Vec<f32> {
        let (so, nf) = (model.spatial_outputs(), model.n_spatial_features);
        spatial
            .chunks_exact(so.max(1))
            .flat_map(|s| s[4..4 + nf].iter().copied())
            .collect()
    }
}

/// Error unless `dirs` (when given) has one direction per point.
pub fn check_query_lengths(pts: &[Vec3], dirs: Option<&[Vec3]>) -> Result<(), BackendError> {
    match dirs {
        Some(d) if d.len() != pts.len() => Err(BackendError::InvalidInput(format!(
            "query: {} points but {} directions",
            pts.len(),
            d.len()
        ))),
        _ => Ok(()),
    }
}
