//! Points and directions: 3-vectors, one per row, read in chunks from `.csv`, `.json` or
//! `.npy` and written (for tests and tools) in the same formats.
//!
//! NPY is read with the `npyz` crate (any of `<f4`, `>f4`, `<f8`, `>f8`, C or Fortran order,
//! shape (N, 3)). CSV: three comma-separated numbers per line; blank lines and `#` comments
//! are skipped, and a first line none of whose fields is a number is a header. JSON: an array
//! of `[x, y, z]`, or an object holding one under `"points"`, `"dirs"` or `"directions"`.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use nerf_asset_core::Vec3;

use super::{Columns, DataFormat, TableWriter, MAX_JSON_INPUT, READ_CHUNK};
use crate::error::ToolsError;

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
        // Before opening the file: a wrong extension is named even when the file is missing.
        let unsupported = || ToolsError::UnsupportedFormat {
            path: path.display().to_string(),
            expected: ".csv, .json or .npy",
        };
        let format = DataFormat::of(path).map_err(|_| unsupported())?;
        if format == DataFormat::Npz {
            return Err(unsupported());
        }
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
            DataFormat::Npz => return Err(unsupported()),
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
        let mut out = Vec::with_capacity(max.min(READ_CHUNK));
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
        let chunk = r.next_chunk(READ_CHUNK)?;
        if chunk.is_empty() {
            return Ok(all);
        }
        all.extend(chunk);
    }
}

/// Writes 3-vectors as `.csv` (header `x,y,z`), `.json` (array of [x, y, z]), `.npy` (N, 3)
/// f4 or `.npz` (one (N, 3) f4 array `point`).
pub fn write_vec3s(path: &Path, v: &[Vec3]) -> Result<(), ToolsError> {
    let cols = Columns::named("point", &["x", "y", "z"]);
    let mut w = TableWriter::create(path, cols)?.flat_json();
    for p in v {
        w.write_row(&p.to_array())?;
    }
    w.finish().map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
