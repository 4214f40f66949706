//! Tolerant extraction of typed values from one extension object (SEMANTICS.md section 1):
//! shapes as arrays of non-negative integers (`2.0` accepted), scalars as numbers or
//! one-element arrays, booleans and strings strictly typed.
//!
//! [`field_list`] is the list of every key the reader knows, with its JSON type: the
//! hostile-input corpus is generated from it (one missing-key and one wrong-type file per
//! key), and a test keeps it equal to the set of keys the reader consumes.

use crate::problem::{Code, Report};
use serde_json::{Map, Value};
use std::collections::BTreeSet;

/// Element type of an array payload, as stored (little-endian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Element {
    F16,
    F32,
    U8,
    I32,
}

/// The JSON type a key's value must have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// A string holding a base64 data URI of an array of this element type.
    Payload(Element),
    /// An array of non-negative integers (`*_shape`, `hash_grid_res`).
    Shape,
    /// A number (or a one-element array holding one), finite as f32.
    Scalar,
    /// An integer (or a one-element array holding one; `2.0` accepted) in a range.
    Integer,
    /// An array of exactly this many numbers.
    Vector(usize),
    Bool,
    String,
}

/// One key of the extension object.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldSpec {
    pub key: String,
    pub kind: FieldKind,
    /// Required in every file. The four mesh keys are not, but once one is present all
    /// four are (SEMANTICS.md section 12).
    pub required: bool,
}

/// Every key the reader knows, in FORMAT-SPEC.txt order, for `spatial_layers` and
/// `vdep_layers` MLP layers (the counts in force decide which layer keys exist).
pub fn field_list(spatial_layers: u32, vdep_layers: u32) -> Vec<FieldSpec> {
    use FieldKind::*;
    let mut out = Vec::new();
    let mut add = |key: &str, kind: FieldKind, required: bool| {
        out.push(FieldSpec {
            key: key.to_string(),
            kind,
            required,
        })
    };
    add("hash_grid", Payload(Element::F16), true);
    add("hash_grid_shape", Shape, true);
    add("hash_grid_res", Shape, true);
    for (prefix, n) in [("spatial_mlp", spatial_layers), ("vdep_mlp", vdep_layers)] {
        for k in 0..n {
            for part in ["weight", "bias"] {
                add(
                    &format!("{prefix}_l{k}_{part}"),
                    Payload(Element::F32),
                    true,
                );
                add(&format!("{prefix}_l{k}_{part}_shape"), Shape, true);
            }
        }
    }
    add("distance_grid", Payload(Element::U8), true);
    add("distance_grid_shape", Shape, true);
    add("distance_max", Scalar, true);
    add("density", Payload(Element::U8), true);
    add("density_shape", Shape, true);
    add("density_max", Scalar, true);
    add("sigma_threshold", Scalar, true);
    add("model_type", String, false);
    add("version", String, false);
    for key in ["bbox_min_xzy", "bbox_max_xzy"] {
        add(key, Vector(3), false);
    }
    for key in ["camera_dist", "camera_elev", "camera_azim"] {
        add(&format!("{key}_minmax"), Vector(2), false);
        add(key, Scalar, false);
    }
    add("camera_lookat_xyz", Vector(3), false);
    add("background_color", Vector(3), false);
    for key in ["exposure", "gamma", "color_temperature"] {
        add(key, Scalar, false);
    }
    add("mesh_verts", Payload(Element::F16), false);
    add("mesh_verts_shape", Shape, false);
    add("mesh_faces", Payload(Element::I32), false);
    add("mesh_faces_shape", Shape, false);
    add("split_diffuse_vdep", Bool, false);
    add("warp_bound", Scalar, false);
    add("spatial_mlp_layer_num", Integer, false);
    add("vdep_mlp_layer_num", Integer, false);
    add("viewdir_pos_freq", Integer, false);
    out
}

/// An extension object being read, with the path prefix for its problems and the set of
/// keys that failed (so later rules skip them instead of piling on).
pub(crate) struct Fields<'r> {
    pub map: Map<String, Value>,
    pub base: String,
    pub report: &'r mut Report,
    pub broken: BTreeSet<String>,
    /// Keys consumed by the reader; everything else is unknown.
    pub known: BTreeSet<String>,
}

pub(crate) fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

/// A JSON number as an exact non-negative integer, accepting `2.0`.
fn as_uint(v: &Value) -> Option<u64> {
    if let Some(u) = v.as_u64() {
        return Some(u);
    }
    let f = v.as_f64()?;
    (f >= 0.0 && f.fract() == 0.0 && f < 9.007_199_254_740_992e15).then_some(f as u64)
}

/// A JSON number as an exact integer (possibly negative), accepting `2.0`.
fn as_int(v: &Value) -> Option<i64> {
    if let Some(i) = v.as_i64() {
        return Some(i);
    }
    let f = v.as_f64()?;
    (f.fract() == 0.0 && f.abs() < 9.007_199_254_740_992e15).then_some(f as i64)
}

/// A number or a one-element array holding one.
fn unwrap_scalar(v: &Value) -> &Value {
    match v {
        Value::Array(a) if a.len() == 1 => &a[0],
        v => v,
    }
}

impl<'r> Fields<'r> {
    pub fn new(map: Map<String, Value>, base: String, report: &'r mut Report) -> Self {
        Fields {
            map,
            base,
            report,
            broken: BTreeSet::new(),
            known: BTreeSet::new(),
        }
    }

    pub fn path(&self, key: &str) -> String {
        format!("{}.{key}", self.base)
    }

    pub fn fail(&mut self, key: &str, code: Code, message: impl Into<String>) {
        let path = self.path(key);
        self.report.add(path, code, message);
        self.broken.insert(key.to_string());
    }

    /// The value of a key, marking it known; reports `MISSING_KEY` when required and absent.
    fn get(&mut self, key: &str, required: bool) -> Option<Value> {
        self.known.insert(key.to_string());
        match self.map.get(key) {
            Some(v) => Some(v.clone()),
            None => {
                if required {
                    self.fail(
                        key,
                        Code::MissingKey,
                        format!("required key {key} is missing"),
                    );
                }
                None
            }
        }
    }

    pub fn has(&self, key: &str) -> bool {
        self.map.contains_key(key)
    }

    /// `*_shape`: an array of non-negative integers.
    pub fn shape(&mut self, key: &str, required: bool) -> Option<Vec<u64>> {
        let v = self.get(key, required)?;
        let Value::Array(items) = &v else {
            self.fail(
                key,
                Code::WrongType,
                format!(
                    "expected an array of non-negative integers, found {}",
                    type_name(&v)
                ),
            );
            return None;
        };
        let mut out = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            match as_uint(item) {
                Some(u) => out.push(u),
                None => {
                    self.fail(
                        key,
                        Code::WrongType,
                        format!("element {i} is {item}, expected a non-negative integer"),
                    );
                    return None;
                }
            }
        }
        Some(out)
    }

    /// A 3-dimensional shape `[a, b, c]`.
    pub fn shape3(&mut self, key: &str, what: &str) -> Option<[u64; 3]> {
        let s = self.shape(key, true)?;
        match s.as_slice() {
            &[a, b, c] => Some([a, b, c]),
            _ => {
                self.fail(
                    key,
                    Code::ShapeMismatch,
                    format!("{} dimensions {s:?}, expected 3 {what}", s.len()),
                );
                None
            }
        }
    }

    /// An f32 scalar (number or one-element array), finite as f32.
    pub fn f32(&mut self, key: &str, required: bool) -> Option<f32> {
        let v = self.get(key, required)?;
        let Some(f) = unwrap_scalar(&v).as_f64() else {
            self.fail(
                key,
                Code::WrongType,
                format!("expected a number, found {}", type_name(&v)),
            );
            return None;
        };
        let x = f as f32;
        if !x.is_finite() {
            self.fail(key, Code::NonFinite, format!("{f:e} is not a finite f32"));
            return None;
        }
        Some(x)
    }

    /// An integer (number or one-element array; `2.0` accepted) within `lo..=hi`.
    pub fn int(&mut self, key: &str, lo: i64, hi: i64) -> Option<u32> {
        let v = self.get(key, false)?;
        let Some(i) = as_int(unwrap_scalar(&v)) else {
            self.fail(
                key,
                Code::WrongType,
                format!("expected an integer, found {}", unwrap_scalar(&v)),
            );
            return None;
        };
        if i < lo || i > hi {
            self.fail(
                key,
                Code::OutOfRange,
                format!("{i} is outside {lo} ..= {hi}"),
            );
            return None;
        }
        Some(i as u32)
    }

    /// A fixed-length f32 vector.
    pub fn vec<const N: usize>(&mut self, key: &str) -> Option<[f32; N]> {
        let v = self.get(key, false)?;
        let Value::Array(items) = &v else {
            self.fail(
                key,
                Code::WrongType,
                format!("expected an array of {N} numbers, found {}", type_name(&v)),
            );
            return None;
        };
        if items.len() != N {
            self.fail(
                key,
                Code::ShapeMismatch,
                format!("length {}, expected {N}", items.len()),
            );
            return None;
        }
        let mut out = [0.0f32; N];
        for (i, item) in items.iter().enumerate() {
            let Some(f) = item.as_f64() else {
                self.fail(
                    key,
                    Code::WrongType,
                    format!("element {i} is {}, expected a number", type_name(item)),
                );
                return None;
            };
            out[i] = f as f32;
            if !out[i].is_finite() {
                self.fail(
                    key,
                    Code::NonFinite,
                    format!("element {i} ({f:e}) is not a finite f32"),
                );
                return None;
            }
        }
        Some(out)
    }

    pub fn string(&mut self, key: &str) -> Option<String> {
        match self.get(key, false)? {
            Value::String(s) => Some(s),
            v => {
                self.fail(
                    key,
                    Code::WrongType,
                    format!("expected a string, found {}", type_name(&v)),
                );
                None
            }
        }
    }

    pub fn bool(&mut self, key: &str) -> Option<bool> {
        match self.get(key, false)? {
            Value::Bool(b) => Some(b),
            v => {
                self.fail(
                    key,
                    Code::WrongType,
                    format!("expected a boolean, found {}", type_name(&v)),
                );
                None
            }
        }
    }

    /// Takes a payload string out of the map (it is large; it is not cloned).
    /// `Ok(None)` = absent; `allow_empty` accepts `null` and `[]` as an empty payload.
    pub fn payload(&mut self, key: &str, required: bool, allow_empty: bool) -> Option<String> {
        self.known.insert(key.to_string());
        let Some(v) = self.map.get_mut(key) else {
            if required {
                self.fail(
                    key,
                    Code::MissingKey,
                    format!("required key {key} is missing"),
                );
            }
            return None;
        };
        match v {
            Value::String(s) => Some(std::mem::take(s)),
            Value::Null if allow_empty => Some(String::new()),
            Value::Array(a) if allow_empty && a.is_empty() => Some(String::new()),
            other => {
                let t = type_name(other);
                self.fail(
                    key,
                    Code::WrongType,
                    format!("expected a base64 data uri string, found {t}"),
                );
                None
            }
        }
    }

    /// The keys nobody consumed, in file order, with their values.
    pub fn unknown(&mut self) -> Map<String, Value> {
        let mut out = Map::new();
        for (k, v) in std::mem::take(&mut self.map) {
            if !self.known.contains(&k) {
                out.insert(k, v);
            }
        }
        out
    }
}
