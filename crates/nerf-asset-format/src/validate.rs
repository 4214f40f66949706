//! Value ranges and cross-field rules on a typed [`Asset`] (SEMANTICS.md sections 1, 3, 12).
//!
//! The reader runs these after decoding, skipping fields that already failed; the writer
//! runs them before encoding; callers can run them on assets they built.

use crate::asset::{Asset, Layer, EXTENSION_NAME};
use crate::problem::{Code, Report};
use half::f16;
use rayon::prelude::*;
use std::collections::BTreeSet;

/// Every problem of an in-memory asset, with paths under `nodes[node_index]`.
pub fn validate_asset(asset: &Asset, node_index: usize) -> Report {
    validate_asset_skipping(asset, node_index, &BTreeSet::new())
}

pub(crate) fn validate_asset_skipping(
    asset: &Asset,
    node_index: usize,
    broken: &BTreeSet<String>,
) -> Report {
    let mut c = Checker {
        base: format!("nodes[{node_index}].extensions.{EXTENSION_NAME}"),
        report: Report::new(),
        broken,
    };
    c.hash_grid(asset);
    c.mlps(asset);
    c.grids(asset);
    c.optional(asset);
    c.mesh(asset);
    c.unknown(asset);
    c.report
}

struct Checker<'a> {
    base: String,
    report: Report,
    broken: &'a BTreeSet<String>,
}

/// Count and first index of non-finite values.
fn non_finite<T: Sync>(v: &[T], finite: impl Fn(&T) -> bool + Sync) -> Option<(usize, usize)> {
    let count = v.par_iter().filter(|x| !finite(x)).count();
    (count > 0).then(|| (count, v.iter().position(|x| !finite(x)).unwrap_or(0)))
}

fn product(s: &[u64]) -> Option<u64> {
    s.iter().try_fold(1u64, |a, &b| a.checked_mul(b))
}

impl Checker<'_> {
    fn ok(&self, key: &str) -> bool {
        !self.broken.contains(key)
    }
    fn add(&mut self, key: &str, code: Code, msg: impl Into<String>) {
        let path = format!("{}.{key}", self.base);
        self.report.add(path, code, msg);
    }

    fn finite_f32(&mut self, key: &str, v: &[f32]) {
        if let Some((n, first)) = non_finite(v, |x| x.is_finite()) {
            self.add(
                key,
                Code::NonFinite,
                format!(
                    "{n} non-finite values, first at index {first} ({})",
                    v[first]
                ),
            );
        }
    }

    fn finite_f16(&mut self, key: &str, v: &[f16]) {
        if let Some((n, first)) = non_finite(v, |x| x.is_finite()) {
            self.add(
                key,
                Code::NonFinite,
                format!(
                    "{n} non-finite values, first at index {first} ({})",
                    v[first]
                ),
            );
        }
    }

    fn hash_grid(&mut self, a: &Asset) {
        let g = &a.hash_grid;
        let [l, t, f] = g.shape;
        if self.ok("hash_grid") && self.ok("hash_grid_shape") {
            let want = (l as u64)
                .checked_mul(t as u64)
                .and_then(|x| x.checked_mul(f as u64));
            if want != Some(g.table.len() as u64) {
                self.add(
                    "hash_grid",
                    Code::ShapeMismatch,
                    format!(
                        "length {}, expected {l} x {t} x {f} (hash_grid_shape)",
                        g.table.len()
                    ),
                );
            } else {
                self.finite_f16("hash_grid", &g.table);
            }
        }
        if self.ok("hash_grid_res") {
            if self.ok("hash_grid_shape") && g.res.len() != l {
                self.add(
                    "hash_grid_res",
                    Code::ShapeMismatch,
                    format!(
                        "length {}, expected {l} = hash_grid_shape[0] (levels)",
                        g.res.len()
                    ),
                );
            }
            for (i, &r) in g.res.iter().enumerate() {
                if !(1..=1 << 24).contains(&r) {
                    self.add(
                        "hash_grid_res",
                        Code::OutOfRange,
                        format!("hash_grid_res[{i}] = {r}, expected 1 ..= 16777216"),
                    );
                }
            }
        }
    }

    fn mlps(&mut self, a: &Asset) {
        let levels_ok = self.ok("hash_grid_shape");
        let [l, _, f] = a.hash_grid.shape;
        let spatial_in = levels_ok.then_some((l * f, format!("{l} levels x {f} features")));
        let spatial_out = self.chain(
            "spatial_mlp",
            &a.spatial_mlp,
            a.spatial_mlp_layer_num(),
            spatial_in,
        );
        if let Some(out) = spatial_out {
            if out < 4 {
                let k = a.spatial_mlp.len().saturating_sub(1);
                self.add(
                    &format!("spatial_mlp_l{k}_bias"),
                    Code::OutOfRange,
                    format!("the spatial mlp outputs {out} values, at least 4 are needed"),
                );
            }
        }
        let freq = a.viewdir_pos_freq() as usize;
        let vdep_in = spatial_out
            .filter(|&o| o >= 4 && self.ok("viewdir_pos_freq"))
            .map(|o| {
                (
                    o - 4 + 6 * freq,
                    format!("({o} spatial outputs - 4) + 6 x viewdir_pos_freq {freq}"),
                )
            });
        self.chain("vdep_mlp", &a.vdep_mlp, a.vdep_mlp_layer_num(), vdep_in);
    }

    /// Checks one MLP; returns its output count when every layer is sound.
    fn chain(
        &mut self,
        prefix: &str,
        layers: &[Layer],
        count: u32,
        mut expected_in: Option<(usize, String)>,
    ) -> Option<usize> {
        let count_key = format!("{prefix}_layer_num");
        if self.ok(&count_key) && layers.len() != count as usize {
            self.add(
                &count_key,
                Code::ShapeMismatch,
                format!("{} layers present, {count_key} = {count}", layers.len()),
            );
        }
        if !(1..=64).contains(&count) {
            self.add(
                &count_key,
                Code::OutOfRange,
                format!("{count} is outside 1 ..= 64"),
            );
        }
        let mut sound = !layers.is_empty();
        let mut last_out = None;
        for (k, layer) in layers.iter().enumerate() {
            let wk = format!("{prefix}_l{k}_weight");
            let bk = format!("{prefix}_l{k}_bias");
            if !self.ok(&wk) || !self.ok(&bk) {
                sound = false;
                expected_in = None;
                continue;
            }
            let mut layer_ok = true;
            for (key, len, shape) in [
                (&wk, layer.weight.len(), &layer.weight_shape),
                (&bk, layer.bias.len(), &layer.bias_shape),
            ] {
                if product(shape) != Some(len as u64) {
                    self.add(
                        &format!("{key}_shape"),
                        Code::ShapeMismatch,
                        format!("{key}_shape {shape:?} does not match length {len}"),
                    );
                    layer_ok = false;
                }
            }
            self.finite_f32(&wk, &layer.weight);
            self.finite_f32(&bk, &layer.bias);
            let n_out = layer.bias.len();
            if n_out == 0 {
                self.add(&bk, Code::ShapeMismatch, "bias is empty (n_out = 0)");
                sound = false;
                expected_in = None;
                continue;
            }
            if n_out % 4 != 0 {
                self.add(
                    &bk,
                    Code::NotMultipleOf4,
                    format!("n_out = bias length {n_out} is not a multiple of 4"),
                );
                layer_ok = false;
            }
            let len = layer.weight.len();
            match &expected_in {
                Some((n_in, why)) if len != n_in * n_out => {
                    self.add(
                        &wk,
                        Code::MlpChain,
                        format!(
                            "length {len}, expected {} = {n_in} x {n_out} (n_in = {why}, n_out = bias length)",
                            n_in * n_out
                        ),
                    );
                    layer_ok = false;
                }
                None if len % n_out != 0 => {
                    self.add(
                        &wk,
                        Code::MlpChain,
                        format!("length {len} is not a multiple of n_out = bias length {n_out}"),
                    );
                    layer_ok = false;
                }
                _ => {
                    let n_in = len / n_out;
                    if n_in % 4 != 0 {
                        self.add(
                            &wk,
                            Code::NotMultipleOf4,
                            format!("n_in = {len} / {n_out} = {n_in} is not a multiple of 4"),
                        );
                        layer_ok = false;
                    }
                }
            }
            sound &= layer_ok;
            expected_in = Some((n_out, format!("{prefix}_l{k} outputs")));
            last_out = Some(n_out);
        }
        if sound {
            last_out
        } else {
            None
        }
    }

    fn grids(&mut self, a: &Asset) {
        for (key, shape_key, max_key, g) in [
            ("density", "density_shape", "density_max", &a.density),
            (
                "distance_grid",
                "distance_grid_shape",
                "distance_max",
                &a.distance,
            ),
        ] {
            if self.ok(key) && self.ok(shape_key) {
                let [x, y, z] = g.shape;
                let want = (x as u64)
                    .checked_mul(y as u64)
                    .and_then(|v| v.checked_mul(z as u64));
                if want != Some(g.data.len() as u64) {
                    self.add(
                        key,
                        Code::ShapeMismatch,
                        format!(
                            "length {}, expected {x} x {y} x {z} ({shape_key})",
                            g.data.len()
                        ),
                    );
                }
            }
            if self.ok(max_key) {
                if !g.max.is_finite() {
                    self.add(max_key, Code::NonFinite, format!("{max_key} is {}", g.max));
                } else if g.max < 0.0 {
                    self.add(
                        max_key,
                        Code::OutOfRange,
                        format!("{max_key} = {}, expected >= 0", g.max),
                    );
                }
            }
        }
        if self.ok("sigma_threshold") {
            let s = a.sigma_threshold;
            if !s.is_finite() {
                self.add(
                    "sigma_threshold",
                    Code::NonFinite,
                    format!("sigma_threshold is {s}"),
                );
            } else if s <= 0.0 {
                self.add(
                    "sigma_threshold",
                    Code::OutOfRange,
                    format!("sigma_threshold = {s}, expected > 0"),
                );
            }
        }
    }

    fn optional(&mut self, a: &Asset) {
        let o = &a.optional;
        let scalars = [
            ("camera_dist", o.camera_dist, false),
            ("camera_elev", o.camera_elev, false),
            ("camera_azim", o.camera_azim, false),
            ("exposure", o.exposure, false),
            ("gamma", o.gamma, true),
            ("color_temperature", o.color_temperature, true),
            ("warp_bound", o.warp_bound, true),
        ];
        for (key, v, positive) in scalars {
            let Some(v) = v else { continue };
            if !self.ok(key) {
                continue;
            }
            if !v.is_finite() {
                self.add(key, Code::NonFinite, format!("{key} is {v}"));
            } else if positive && v <= 0.0 {
                self.add(key, Code::OutOfRange, format!("{key} = {v}, expected > 0"));
            }
        }
        let vectors: [(&str, Option<&[f32]>); 7] = [
            ("bbox_min_xzy", o.bbox_min_xzy.as_ref().map(|v| &v[..])),
            ("bbox_max_xzy", o.bbox_max_xzy.as_ref().map(|v| &v[..])),
            (
                "camera_dist_minmax",
                o.camera_dist_minmax.as_ref().map(|v| &v[..]),
            ),
            (
                "camera_elev_minmax",
                o.camera_elev_minmax.as_ref().map(|v| &v[..]),
            ),
            (
                "camera_azim_minmax",
                o.camera_azim_minmax.as_ref().map(|v| &v[..]),
            ),
            (
                "camera_lookat_xyz",
                o.camera_lookat_xyz.as_ref().map(|v| &v[..]),
            ),
            (
                "background_color",
                o.background_color.as_ref().map(|v| &v[..]),
            ),
        ];
        let mut vec_ok = BTreeSet::new();
        for (key, v) in vectors {
            let Some(v) = v else { continue };
            if !self.ok(key) {
                continue;
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                self.add(key, Code::NonFinite, format!("element {i} is {}", v[i]));
            } else {
                vec_ok.insert(key);
            }
        }
        let usable = |key: &str, present: bool| !present || vec_ok.contains(key);
        if usable("bbox_min_xzy", o.bbox_min_xzy.is_some())
            && usable("bbox_max_xzy", o.bbox_max_xzy.is_some())
            && (o.bbox_min_xzy.is_some() || o.bbox_max_xzy.is_some())
        {
            let (lo, hi) = (a.bbox_min_xzy(), a.bbox_max_xzy());
            for i in 0..3 {
                if hi[i] <= lo[i] {
                    self.add(
                        "bbox_max_xzy",
                        Code::BboxOrder,
                        format!(
                            "bbox_max_xzy[{i}] = {} is not greater than bbox_min_xzy[{i}] = {}",
                            hi[i], lo[i]
                        ),
                    );
                }
            }
        }
        let ranges = [
            (
                "camera_dist",
                o.camera_dist_minmax,
                a.camera_dist_minmax(),
                o.camera_dist,
                a.camera_dist(),
            ),
            (
                "camera_elev",
                o.camera_elev_minmax,
                a.camera_elev_minmax(),
                o.camera_elev,
                a.camera_elev(),
            ),
            (
                "camera_azim",
                o.camera_azim_minmax,
                a.camera_azim_minmax(),
                o.camera_azim,
                a.camera_azim(),
            ),
        ];
        for (key, mm_stored, [lo, hi], v_stored, v) in ranges {
            let mm_key = format!("{key}_minmax");
            if mm_stored.is_some() && !vec_ok.contains(mm_key.as_str()) {
                continue;
            }
            if lo > hi {
                self.add(&mm_key, Code::MinmaxOrder, format!("min {lo} > max {hi}"));
                continue;
            }
            let present = mm_stored.is_some() || v_stored.is_some();
            if present && self.ok(key) && v.is_finite() && !(lo..=hi).contains(&v) {
                self.add(
                    key,
                    Code::DefaultOutsideRange,
                    format!("{key} = {v} is outside {mm_key} [{lo}, {hi}]"),
                );
            }
        }
    }

    fn mesh(&mut self, a: &Asset) {
        let Some(m) = &a.mesh else { return };
        let (vk, fk) = ("mesh_verts", "mesh_faces");
        if self.ok(vk) {
            if m.verts.len() % 3 != 0 {
                self.add(
                    vk,
                    Code::ShapeMismatch,
                    format!("length {} is not a multiple of 3", m.verts.len()),
                );
            }
            self.finite_f16(vk, &m.verts);
        }
        if self.ok(fk) {
            if m.faces.len() % 3 != 0 {
                self.add(
                    fk,
                    Code::ShapeMismatch,
                    format!("length {} is not a multiple of 3", m.faces.len()),
                );
            }
            if self.ok(vk) {
                let n = m.vertex_count() as i64;
                let bad = m
                    .faces
                    .par_iter()
                    .filter(|&&i| i < 0 || i as i64 >= n)
                    .count();
                if bad > 0 {
                    let first = m
                        .faces
                        .iter()
                        .position(|&i| i < 0 || i as i64 >= n)
                        .unwrap_or(0);
                    self.add(
                        fk,
                        Code::MeshIndex,
                        format!(
                            "{bad} indices outside [0, {n}), first mesh_faces[{first}] = {}",
                            m.faces[first]
                        ),
                    );
                }
            }
        }
    }

    fn unknown(&mut self, a: &Asset) {
        for key in a.unknown.keys() {
            let layer_like = ["spatial_mlp_l", "vdep_mlp_l"].iter().any(|p| {
                key.strip_prefix(p)
                    .is_some_and(|rest| rest.starts_with(|c: char| c.is_ascii_digit()))
            });
            if layer_like {
                self.add(
                    key,
                    Code::ExtraLayer,
                    format!("{key} is beyond the layer count in force; kept verbatim, not used"),
                );
            } else {
                self.add(
                    key,
                    Code::UnknownKey,
                    format!("unknown key {key}; kept verbatim"),
                );
            }
        }
    }
}
