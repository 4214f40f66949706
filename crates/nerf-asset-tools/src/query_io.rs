//! `query` input and output files: points and directions from `.csv`, `.json` or `.npy`;
//! results (raw spatial output, sigma, diffuse, features, raw vdep output, final colour) to
//! `.csv`, `.json` or `.npy`, chosen by extension.
//!
//! Inputs are read in chunks and results written as they come, so memory is bounded by the
//! chunk size on huge `.csv` and `.npy` files (`.json` inputs are parsed whole and limited
//! to [`MAX_JSON_INPUT`] bytes). NPY is read with the `npyz` crate (any of `<f4`, `>f4`,
//! `<f8`, `>f8`, C or Fortran order, shape (N, 3)); it is written by hand, because `npyz`
//! wants the row count before the first row: a v1.0 header of fixed length with `<f4` and
//! shape (N, C), rewritten with the real N at the end.
//!
//! Columns (CSV header names; NPY has the same columns in this order; JSON groups them
//! per row as `{"point": [..], "dir": [..], "spatial": [..], "sigma": x, "diffuse": [..],
//! "features": [..], "vdep": [..], "color": [..]}`): `x y z`, then with directions
//! `dx dy dz`, `s0 ..` (raw spatial output), `sigma`, `diffuse_r diffuse_g diffuse_b`,
//! `f0 ..` (features after `feature_activation`), and with directions `v0 ..` (raw vdep
//! output) and `color_r color_g color_b` (SEMANTICS.md section 7 per-sample colour; under
//! `deferred` the additive value a lone sample would give).

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use nerf_asset_core::{Backend, Model, Vec3};

use crate::error::ToolsError;

/// Largest `.json` input accepted (it is parsed whole).
pub const MAX_JSON_INPUT: u64 = 256 << 20;
/// Points evaluated per backend call.
pub const QUERY_CHUNK: usize = 1 << 16;

/// A query file format, from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataFormat {
    Csv,
    Json,
    Npy,
}

impl DataFormat {
    pub fn of(path: &Path) -> Result<DataFormat, ToolsError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("csv") => Ok(DataFormat::Csv),
            Some("json") => Ok(DataFormat::Json),
            Some("npy") => Ok(DataFormat::Npy),
            _ => Err(ToolsError::UnsupportedFormat {
                path: path.display().to_string(),
                expected: ".csv, .json or .npy",
            }),
        }
    }
}

enum NpyData {
    F32(npyz::NpyReader<f32, BufReader<File>>),
    F64(npyz::NpyReader<f64, BufReader<File>>),
}

impl NpyData {
    fn read_at(&mut self, i: u64) -> std::io::Result<f64> {
        match self {
            NpyData::F32(r) => r.read_at(i).map(f64::from),
            NpyData::F64(r) => r.read_at(i),
        }
    }
    fn next(&mut self) -> Option<std::io::Result<f64>> {
        match self {
            NpyData::F32(r) => r.next().map(|v| v.map(f64::from)),
            NpyData::F64(r) => r.next(),
        }
    }
}

enum Source {
    Csv {
        lines: std::io::Lines<BufReader<File>>,
        line: usize,
    },
    Json {
        items: std::vec::IntoIter<Vec3>,
    },
    Npy {
        data: NpyData,
        rows: u64,
        next_row: u64,
        fortran: bool,
    },
}

/// A streaming reader of 3-vectors (points or directions), one per row.
pub struct Vec3Reader {
    path: PathBuf,
    source: Source,
}

fn parse_row(path: &Path, line: usize, text: &str) -> Result<Vec3, ToolsError> {
    let fields: Vec<&str> = text.split(',').map(str::trim).collect();
    if fields.len() != 3 {
        return Err(ToolsError::input(
            path,
            format!("line {line}"),
            format!(
                "expected 3 comma-separated numbers, found {} fields",
                fields.len()
            ),
        ));
    }
    let mut v = [0.0f32; 3];
    for (k, f) in fields.iter().enumerate() {
        let x: f32 = f.parse().map_err(|_| {
            ToolsError::input(
                path,
                format!("line {line}, field {}", k + 1),
                format!("cannot parse {f:?} as a number"),
            )
        })?;
        if !x.is_finite() {
            return Err(ToolsError::input(
                path,
                format!("line {line}, field {}", k + 1),
                "value is not finite",
            ));
        }
        v[k] = x;
    }
    Ok(Vec3::from(v))
}

fn json_vec3s(path: &Path, value: &serde_json::Value) -> Result<Vec<Vec3>, ToolsError> {
    let (rows, at) = match value {
        serde_json::Value::Array(a) => (a, String::new()),
        serde_json::Value::Object(o) => {
            let key = ["points", "dirs", "directions"]
                .into_iter()
                .find(|k| o.contains_key(*k))
                .ok_or_else(|| {
                    ToolsError::input(
                        path,
                        "top level",
                        "expected an array of [x, y, z] or an object with \"points\" or \"dirs\"",
                    )
                })?;
            match &o[key] {
                serde_json::Value::Array(a) => (a, format!(".{key}")),
                _ => return Err(ToolsError::input(path, key, "expected an array")),
            }
        }
        _ => {
            return Err(ToolsError::input(
                path,
                "top level",
                "expected an array of [x, y, z]",
            ))
        }
    };
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            let bad = |m: &str| ToolsError::input(path, format!("{at}[{i}]"), m.to_string());
            let a = row.as_array().ok_or_else(|| bad("expected [x, y, z]"))?;
            if a.len() != 3 {
                return Err(bad(&format!("expected 3 numbers, found {}", a.len())));
            }
            let mut v = [0.0f32; 3];
            for (k, x) in a.iter().enumerate() {
                let f = x.as_f64().ok_or_else(|| {
                    ToolsError::input(path, format!("{at}[{i}][{k}]"), "expected a number")
                })? as f32;
                if !f.is_finite() {
                    return Err(ToolsError::input(
                        path,
                        format!("{at}[{i}][{k}]"),
                        "value is not finite in f32",
                    ));
                }
                v[k] = f;
            }
            Ok(Vec3::from(v))
        })
        .collect()
}

impl Vec3Reader {
    pub fn open(path: &Path) -> Result<Vec3Reader, ToolsError> {
        let format = DataFormat::of(path)?;
        let file = File::open(path).map_err(|e| ToolsError::io(path, e))?;
        let source = match format {
            DataFormat::Csv => Source::Csv {
                lines: BufReader::new(file).lines(),
                line: 0,
            },
            DataFormat::Json => {
                let len = file.metadata().map_err(|e| ToolsError::io(path, e))?.len();
                if len > MAX_JSON_INPUT {
                    return Err(ToolsError::input(
                        path,
                        "file",
                        format!(
                            "{len} bytes is more than the {MAX_JSON_INPUT} bytes accepted for .json input (use .csv or .npy)"
                        ),
                    ));
                }
                let value: serde_json::Value = serde_json::from_reader(BufReader::new(file))
                    .map_err(|e| {
                        ToolsError::input(
                            path,
                            format!("line {}, column {}", e.line(), e.column()),
                            e.to_string(),
                        )
                    })?;
                Source::Json {
                    items: json_vec3s(path, &value)?.into_iter(),
                }
            }
            DataFormat::Npy => {
                let npy = npyz::NpyFile::new(BufReader::new(file))
                    .map_err(|e| ToolsError::input(path, "npy header", e.to_string()))?;
                let shape = npy.shape().to_vec();
                if shape.len() != 2 || shape[1] != 3 {
                    return Err(ToolsError::input(
                        path,
                        "npy header",
                        format!("expected shape (N, 3), found {shape:?}"),
                    ));
                }
                let fortran = npy.order() == npyz::Order::Fortran;
                let dtype = format!("{:?}", npy.dtype());
                let data = match npy.try_data::<f32>() {
                    Ok(r) => NpyData::F32(r),
                    Err(npy) => NpyData::F64(npy.data::<f64>().map_err(|_| {
                        ToolsError::input(
                            path,
                            "npy header",
                            format!("dtype {dtype} is not f4 or f8"),
                        )
                    })?),
                };
                Source::Npy {
                    data,
                    rows: shape[0],
                    next_row: 0,
                    fortran,
                }
            }
        };
        Ok(Vec3Reader {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Up to `max` more rows; empty at the end.
    pub fn next_chunk(&mut self, max: usize) -> Result<Vec<Vec3>, ToolsError> {
        let path = &self.path;
        let mut out = Vec::with_capacity(max.min(QUERY_CHUNK));
        match &mut self.source {
            Source::Csv { lines, line } => {
                while out.len() < max {
                    let Some(text) = lines.next() else { break };
                    *line += 1;
                    let text = text.map_err(|e| ToolsError::io(path, e))?;
                    let t = text.trim();
                    if t.is_empty() || t.starts_with('#') {
                        continue;
                    }
                    match parse_row(path, *line, t) {
                        Ok(v) => out.push(v),
                        // A first line none of whose fields is a number is a header.
                        Err(_)
                            if *line == 1
                                && t.split(',').all(|f| f.trim().parse::<f32>().is_err()) => {}
                        Err(e) => return Err(e),
                    }
                }
            }
            Source::Json { items } => out.extend(items.by_ref().take(max)),
            Source::Npy {
                data,
                rows,
                next_row,
                fortran,
            } => {
                let n = (*rows - *next_row).min(max as u64);
                let err = |e: std::io::Error, r: u64| {
                    ToolsError::input(path, format!("row {r}"), e.to_string())
                };
                let mut vals = vec![[0.0f64; 3]; n as usize];
                if *fortran {
                    for (k, _) in [0, 1, 2].iter().enumerate() {
                        for (i, v) in vals.iter_mut().enumerate() {
                            let r = *next_row + i as u64;
                            v[k] = data.read_at(k as u64 * *rows + r).map_err(|e| err(e, r))?;
                        }
                    }
                } else {
                    for (i, v) in vals.iter_mut().enumerate() {
                        let r = *next_row + i as u64;
                        for x in v.iter_mut() {
                            *x = data
                                .next()
                                .ok_or_else(|| {
                                    ToolsError::input(path, format!("row {r}"), "file ends early")
                                })?
                                .map_err(|e| err(e, r))?;
                        }
                    }
                }
                for (i, v) in vals.iter().enumerate() {
                    let f = v.map(|x| x as f32);
                    if let Some(k) = f.iter().position(|x| !x.is_finite()) {
                        return Err(ToolsError::input(
                            path,
                            format!("row {}, column {k}", *next_row + i as u64),
                            "value is not finite in f32",
                        ));
                    }
                    out.push(Vec3::from(f));
                }
                *next_row += n;
            }
        }
        Ok(out)
    }
}

/// Reads every row of a points or directions file.
pub fn read_vec3s(path: &Path) -> Result<Vec<Vec3>, ToolsError> {
    let mut r = Vec3Reader::open(path)?;
    let mut all = Vec::new();
    loop {
        let chunk = r.next_chunk(QUERY_CHUNK)?;
        if chunk.is_empty() {
            return Ok(all);
        }
        all.extend(chunk);
    }
}

/// Writes 3-vectors as `.csv` (header `x,y,z`), `.json` (array of [x, y, z]) or `.npy` (N, 3) f4.
pub fn write_vec3s(path: &Path, v: &[Vec3]) -> Result<(), ToolsError> {
    let cols = Columns::named(&["x", "y", "z"]);
    let mut w = TableWriter::create(path, cols)?;
    w.flat_json = true;
    for p in v {
        w.write_row(&p.to_array())?;
    }
    w.finish().map(|_| ())
}

/// Named column groups of a result table.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// (JSON key, CSV column names) per group.
    pub groups: Vec<(String, Vec<String>)>,
}

impl Columns {
    fn named(names: &[&str]) -> Columns {
        Columns {
            groups: vec![(
                "point".into(),
                names.iter().map(|s| s.to_string()).collect(),
            )],
        }
    }

    /// The query columns for a model (with or without directions).
    pub fn query(model: &Model, dirs: bool) -> Columns {
        let names = |p: &str, n: usize| (0..n).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        let mut groups = vec![("point".to_string(), s(&["x", "y", "z"]))];
        if dirs {
            groups.push(("dir".into(), s(&["dx", "dy", "dz"])));
        }
        groups.push(("spatial".into(), names("s", model.spatial_outputs())));
        groups.push(("sigma".into(), s(&["sigma"])));
        groups.push((
            "diffuse".into(),
            s(&["diffuse_r", "diffuse_g", "diffuse_b"]),
        ));
        groups.push(("features".into(), names("f", model.n_spatial_features)));
        if dirs {
            groups.push(("vdep".into(), names("v", model.vdep_outputs())));
            groups.push(("color".into(), s(&["color_r", "color_g", "color_b"])));
        }
        Columns { groups }
    }

    /// Total number of columns.
    pub fn width(&self) -> usize {
        self.groups.iter().map(|g| g.1.len()).sum()
    }

    /// CSV header names, in order.
    pub fn names(&self) -> Vec<String> {
        self.groups.iter().flat_map(|g| g.1.clone()).collect()
    }
}

/// NPY v1.0 header of fixed length (so it can be rewritten with the final row count).
const NPY_HEADER_LEN: usize = 128;

fn npy_header(rows: u64, cols: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    let mut h = b"\x93NUMPY\x01\x00".to_vec();
    let body_len = NPY_HEADER_LEN - 10;
    h.extend_from_slice(&(body_len as u16).to_le_bytes());
    let mut body = dict.into_bytes();
    body.resize(body_len - 1, b' ');
    body.push(b'\n');
    h.extend_from_slice(&body);
    h
}

/// Streams rows of f32 to `.csv`, `.json` or `.npy`.
pub struct TableWriter {
    path: PathBuf,
    format: DataFormat,
    columns: Columns,
    out: BufWriter<File>,
    rows: u64,
    /// JSON: write rows as bare arrays (for [`write_vec3s`]) instead of objects.
    flat_json: bool,
}

impl TableWriter {
    pub fn create(path: &Path, columns: Columns) -> Result<TableWriter, ToolsError> {
        let format = DataFormat::of(path)?;
        let file = File::create(path).map_err(|e| ToolsError::io(path, e))?;
        let mut w = TableWriter {
            path: path.to_path_buf(),
            format,
            columns,
            out: BufWriter::new(file),
            rows: 0,
            flat_json: false,
        };
        let header = match format {
            DataFormat::Csv => format!("{}\n", w.columns.names().join(",")).into_bytes(),
            DataFormat::Json => b"[".to_vec(),
            DataFormat::Npy => npy_header(0, w.columns.width()),
        };
        w.put(&header)?;
        Ok(w)
    }

    fn put(&mut self, b: &[u8]) -> Result<(), ToolsError> {
        self.out
            .write_all(b)
            .map_err(|e| ToolsError::io(&self.path, e))
    }

    /// One row of `columns.width()` values.
    pub fn write_row(&mut self, row: &[f32]) -> Result<(), ToolsError> {
        debug_assert_eq!(row.len(), self.columns.width());
        let text = match self.format {
            DataFormat::Csv => {
                let mut s = String::with_capacity(row.len() * 12);
                for (i, v) in row.iter().enumerate() {
                    if i > 0 {
                        s.push(',');
                    }
                    s.push_str(&v.to_string());
                }
                s.push('\n');
                s.into_bytes()
            }
            DataFormat::Npy => row.iter().flat_map(|v| v.to_le_bytes()).collect(),
            DataFormat::Json => {
                let num = |v: f32| serde_json::Value::from(v);
                let value = if self.flat_json {
                    serde_json::Value::Array(row.iter().map(|&v| num(v)).collect())
                } else {
                    let mut obj = serde_json::Map::new();
                    let mut at = 0;
                    for (key, names) in &self.columns.groups {
                        let vals = &row[at..at + names.len()];
                        at += names.len();
                        obj.insert(
                            key.clone(),
                            if key == "sigma" {
                                num(vals[0])
                            } else {
                                vals.iter().map(|&v| num(v)).collect()
                            },
                        );
                    }
                    serde_json::Value::Object(obj)
                };
                let sep = if self.rows == 0 { "\n" } else { ",\n" };
                format!("{sep}{value}").into_bytes()
            }
        };
        self.put(&text)?;
        self.rows += 1;
        Ok(())
    }

    /// Finishes the file; returns the number of rows.
    pub fn finish(mut self) -> Result<u64, ToolsError> {
        match self.format {
            DataFormat::Csv => {}
            DataFormat::Json => self.put(b"\n]\n")?,
            DataFormat::Npy => {
                let header = npy_header(self.rows, self.columns.width());
                let path = self.path.clone();
                let io = |e| ToolsError::io(&path, e);
                self.out.flush().map_err(io)?;
                let file = self.out.get_mut();
                file.seek(SeekFrom::Start(0)).map_err(io)?;
                file.write_all(&header).map_err(io)?;
            }
        }
        self.out
            .flush()
            .map_err(|e| ToolsError::io(&self.path, e))?;
        Ok(self.rows)
    }
}

/// A result table read back (for tests and tools): rows of f32 and, for CSV/JSON, names.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub names: Option<Vec<String>>,
    pub rows: Vec<Vec<f32>>,
}

/// Reads a table written by [`TableWriter`] (CSV with header, JSON rows, NPY (N, C) f4/f8).
pub fn read_table(path: &Path) -> Result<Table, ToolsError> {
    let text = || std::fs::read_to_string(path).map_err(|e| ToolsError::io(path, e));
    match DataFormat::of(path)? {
        DataFormat::Csv => {
            let text = text()?;
            let mut lines = text.lines();
            let names: Vec<String> = lines
                .next()
                .unwrap_or_default()
                .split(',')
                .map(str::to_string)
                .collect();
            let rows = lines
                .enumerate()
                .map(|(i, l)| {
                    l.split(',')
                        .enumerate()
                        .map(|(k, f)| {
                            f.trim().parse::<f32>().map_err(|_| {
                                ToolsError::input(
                                    path,
                                    format!("line {}, field {}", i + 2, k + 1),
                                    format!("cannot parse {f:?} as a number"),
                                )
                            })
                        })
                        .collect()
                })
                .collect::<Result<_, _>>()?;
            Ok(Table {
                names: Some(names),
                rows,
            })
        }
        DataFormat::Json => {
            let v: serde_json::Value = serde_json::from_str(&text()?)
                .map_err(|e| ToolsError::input(path, "json", e.to_string()))?;
            let rows = v
                .as_array()
                .ok_or_else(|| ToolsError::input(path, "top level", "expected an array"))?;
            let mut names = None;
            let mut out = Vec::with_capacity(rows.len());
            for (i, r) in rows.iter().enumerate() {
                let flat = |v: &serde_json::Value| -> Vec<f32> {
                    match v {
                        serde_json::Value::Array(a) => a
                            .iter()
                            .filter_map(|x| x.as_f64())
                            .map(|x| x as f32)
                            .collect(),
                        x => x.as_f64().map(|x| vec![x as f32]).unwrap_or_default(),
                    }
                };
                match r {
                    serde_json::Value::Object(o) => {
                        names.get_or_insert_with(|| o.keys().cloned().collect::<Vec<_>>());
                        out.push(o.values().flat_map(flat).collect());
                    }
                    serde_json::Value::Array(_) => out.push(flat(r)),
                    _ => return Err(ToolsError::input(path, format!("[{i}]"), "expected a row")),
                }
            }
            Ok(Table { names, rows: out })
        }
        DataFormat::Npy => {
            let file = File::open(path).map_err(|e| ToolsError::io(path, e))?;
            let npy = npyz::NpyFile::new(BufReader::new(file))
                .map_err(|e| ToolsError::input(path, "npy header", e.to_string()))?;
            let shape = npy.shape().to_vec();
            if shape.len() != 2 {
                return Err(ToolsError::input(
                    path,
                    "npy header",
                    "expected a 2-D array",
                ));
            }
            let vals: Vec<f32> = npy
                .into_vec::<f32>()
                .map_err(|e| ToolsError::input(path, "data", e.to_string()))?;
            let cols = shape[1] as usize;
            Ok(Table {
                names: None,
                rows: vals.chunks(cols.max(1)).map(<[f32]>::to_vec).collect(),
            })
        }
    }
}

/// What a query run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QuerySummary {
    pub points: u64,
    pub with_dirs: bool,
}

/// `nerf-asset query`: reads `points` (and `dirs`, one per point), evaluates them with
/// `backend` and streams the results to `out` (format by extension). `progress` gets the
/// number of points done.
pub fn run_query<B: Backend>(
    backend: &B,
    model: &Model,
    prepared: &B::Model,
    points: &Path,
    dirs: Option<&Path>,
    out: &Path,
    progress: &mut dyn FnMut(u64),
) -> Result<QuerySummary, ToolsError> {
    let mut pr = Vec3Reader::open(points)?;
    let mut dr = dirs.map(Vec3Reader::open).transpose()?;
    let columns = Columns::query(model, dr.is_some());
    let mut w = TableWriter::create(out, columns)?;
    let (ns, nf, nv) = (
        model.spatial_outputs(),
        model.n_spatial_features,
        model.vdep_outputs(),
    );
    let mut done = 0u64;
    let mut row = Vec::with_capacity(w.columns.width());
    loop {
        let pts = pr.next_chunk(QUERY_CHUNK)?;
        let ds = match &mut dr {
            Some(r) => Some(r.next_chunk(pts.len().max(1))?),
            None => None,
        };
        if let (Some(ds), Some(dpath)) = (&ds, dirs) {
            if ds.len() != pts.len() {
                let which = if ds.len() < pts.len() {
                    "fewer"
                } else {
                    "more"
                };
                return Err(ToolsError::input(
                    dpath,
                    format!("row {}", done + ds.len().min(pts.len()) as u64),
                    format!(
                        "has {which} directions than {} has points",
                        points.display()
                    ),
                ));
            }
        }
        if pts.is_empty() {
            break;
        }
        let q = backend.query(prepared, model, &pts, ds.as_deref())?;
        for (i, p) in pts.iter().enumerate() {
            row.clear();
            row.extend_from_slice(&p.to_array());
            if let Some(ds) = &ds {
                row.extend_from_slice(&ds[i].normalize_or_zero().to_array());
            }
            row.extend_from_slice(&q.spatial[i * ns..(i + 1) * ns]);
            row.push(q.sigma[i]);
            row.extend_from_slice(&q.diffuse[i]);
            row.extend_from_slice(&q.features[i * nf..(i + 1) * nf]);
            if ds.is_some() {
                row.extend_from_slice(&q.vdep[i * nv..(i + 1) * nv]);
                row.extend_from_slice(&q.color[i]);
            }
            w.write_row(&row)?;
        }
        done += pts.len() as u64;
        progress(done);
    }
    let with_dirs = dr.is_some();
    w.finish()?;
    Ok(QuerySummary {
        points: done,
        with_dirs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{AnalyticKind, SynthKind, SynthSpec};
    use nerf_asset::cpu::Cpu;
    use nerf_asset_core::Conventions;

    fn pts() -> Vec<Vec3> {
        vec![
            Vec3::new(0.1, -0.25, 0.3),
            Vec3::new(-0.7, 0.125, 1.0e-7),
            Vec3::new(0.333_333_34, 0.5, -0.9),
        ]
    }

    #[test]
    fn points_round_trip_in_every_format() {
        let dir = tempfile::tempdir().unwrap();
        for ext in ["csv", "json", "npy"] {
            let p = dir.path().join(format!("pts.{ext}"));
            write_vec3s(&p, &pts()).unwrap();
            assert_eq!(read_vec3s(&p).unwrap(), pts(), "{ext}");
        }
        // Fortran-order f8 NPY written by hand, as numpy would.
        let p = dir.path().join("f.npy");
        let dict = "{'descr': '<f8', 'fortran_order': True, 'shape': (3, 3), }";
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        let mut body = dict.as_bytes().to_vec();
        while !(10 + body.len() + 1).is_multiple_of(64) {
            body.push(b' ');
        }
        body.push(b'\n');
        bytes.extend_from_slice(&(body.len() as u16).to_le_bytes());
        bytes.extend_from_slice(&body);
        for k in 0..3 {
            for p in pts() {
                bytes.extend_from_slice(&(p[k] as f64).to_le_bytes());
            }
        }
        std::fs::write(&p, bytes).unwrap();
        assert_eq!(read_vec3s(&p).unwrap(), pts());
        // JSON object form and a CSV with a header and comments.
        let p = dir.path().join("o.json");
        std::fs::write(&p, r#"{"points": [[1, 2, 3], [4.5, -6, 0]]}"#).unwrap();
        assert_eq!(
            read_vec3s(&p).unwrap(),
            vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.5, -6.0, 0.0)]
        );
        let p = dir.path().join("h.csv");
        std::fs::write(&p, "x,y,z\n# a comment\n1, 2, 3\n\n4,5,6\n").unwrap();
        assert_eq!(read_vec3s(&p).unwrap().len(), 2);
    }

    #[test]
    fn bad_inputs_name_the_file_and_place() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            ("a.csv", "1,2,3\n4,five,6\n", "line 2, field 2"),
            ("b.csv", "1,2,3\n4,5\n", "line 2"),
            ("c.csv", "1,2,inf\n", "field 3"),
            ("d.json", "[[1,2,3],[1,2]]", "[1]"),
            ("e.json", "[[1,2,3],[1,\"x\",2]]", "[1][1]"),
            ("f.json", "[[1,2,3]", "line"),
            ("g.npy", "not an npy file at all", "npy header"),
        ];
        for (name, body, place) in cases {
            let p = dir.path().join(name);
            std::fs::write(&p, body).unwrap();
            let e = read_vec3s(&p).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(place), "{name}: {e}");
        }
        let e = read_vec3s(&dir.path().join("pts.txt"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unsupported"), "{e}");
        let e = read_vec3s(&dir.path().join("missing.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.csv"), "{e}");
    }

    #[test]
    fn query_results_round_trip_and_match_the_backend() {
        let cpu = Cpu::new();
        let spec = SynthSpec::new(SynthKind::Random, false).with_seed(4);
        let (asset, _) = crate::synth::synthesize(&cpu, &spec, &mut |_| {}).unwrap();
        let model = Model::new(&asset, &spec.conventions).unwrap();
        let prepared = cpu.prepare(&model).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let pin = dir.path().join("p.csv");
        let din = dir.path().join("d.npy");
        let ds = vec![
            Vec3::X,
            Vec3::new(0.0, 3.0, 4.0),
            Vec3::new(-1.0, -1.0, 0.0),
        ];
        write_vec3s(&pin, &pts()).unwrap();
        write_vec3s(&din, &ds).unwrap();
        let want = cpu.query(&prepared, &model, &pts(), Some(&ds)).unwrap();
        let mut tables = Vec::new();
        for ext in ["csv", "json", "npy"] {
            let out = dir.path().join(format!("out.{ext}"));
            let s =
                run_query(&cpu, &model, &prepared, &pin, Some(&din), &out, &mut |_| {}).unwrap();
            assert_eq!(s.points, 3);
            let t = read_table(&out).unwrap();
            let cols = Columns::query(&model, true);
            assert_eq!(t.rows.len(), 3);
            assert!(t.rows.iter().all(|r| r.len() == cols.width()), "{ext}");
            for (i, r) in t.rows.iter().enumerate() {
                let ns = model.spatial_outputs();
                assert_eq!(&r[6..6 + ns], &want.spatial[i * ns..(i + 1) * ns], "{ext}");
                let color = &r[r.len() - 3..];
                for (c, w) in color.iter().zip(want.color[i]) {
                    assert!((c - w).abs() < 1e-6, "{ext}");
                }
            }
            tables.push(t.rows);
        }
        assert_eq!(tables[0], tables[1]);
        assert_eq!(tables[0], tables[2]);
        // Without directions there are no vdep or colour columns.
        let out = dir.path().join("nodir.csv");
        run_query(&cpu, &model, &prepared, &pin, None, &out, &mut |_| {}).unwrap();
        let t = read_table(&out).unwrap();
        assert_eq!(t.names.unwrap(), Columns::query(&model, false).names());
        // Mismatched direction count is an error naming the directions file.
        let short = dir.path().join("short.csv");
        write_vec3s(&short, &ds[..2]).unwrap();
        let e = run_query(
            &cpu,
            &model,
            &prepared,
            &pin,
            Some(&short),
            &out,
            &mut |_| {},
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("short.csv") && e.contains("fewer"), "{e}");
    }

    #[test]
    fn analytic_colours_through_the_cpu_backend() {
        let cpu = Cpu::new();
        for c in [
            Conventions::default(),
            Conventions {
                color_mode: ColorMode::LogitSum,
                grid_mode: nerf_asset_core::GridMode::Tcnn,
                ..Conventions::default()
            },
        ] {
            for kind in [
                AnalyticKind::Sphere,
                AnalyticKind::TwoSpheres,
                AnalyticKind::Highlight,
            ] {
                let spec = SynthSpec::new(SynthKind::Analytic(kind), false).with_conventions(c);
                let (asset, _) = crate::synth::build_unbaked(&spec).unwrap();
                let model = Model::new(&asset, &c).unwrap();
                let prepared = cpu.prepare(&model).unwrap();
                // Points on the surfaces, seen head-on from outside.
                let mut p = Vec::new();
                let mut d = Vec::new();
                let balls: Vec<(Vec3, f32)> = match kind {
                    AnalyticKind::TwoSpheres => crate::synth::analytic::TWO_SPHERES
                        .iter()
                        .map(|b| (Vec3::from(b.center), b.radius))
                        .collect(),
                    _ => vec![(Vec3::ZERO, 0.5)],
                };
                for (center, r) in balls {
                    for n in [
                        Vec3::X,
                        -Vec3::Y,
                        Vec3::Z,
                        Vec3::new(1.0, 1.0, 0.5).normalize(),
                    ] {
                        p.push(center + r * n);
                        d.push(-n);
                    }
                }
                let q = cpu.query(&prepared, &model, &p, Some(&d)).unwrap();
                for i in 0..p.len() {
                    let want = kind.expected_color(p[i], d[i], &c);
                    for ch in 0..3 {
                        assert!(
                            (q.color[i][ch] - want[ch]).abs() < 2e-3,
                            "{kind:?} {c:?} at {}: {:?} vs {want:?}",
                            p[i],
                            q.color[i]
                        );
                    }
                    // sigma dt = 1 on the analytic surface, up to the interpolation error.
                    assert!(q.sigma[i] > 1.0, "{kind:?}: surface sigma {}", q.sigma[i]);
                }
            }
        }
    }
}
