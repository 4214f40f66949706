//! Tables read back (for tests and tools): [`read_table`] for any format, [`read_npz`] for
//! the named arrays of an `.npz`.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use super::DataFormat;
use crate::error::ToolsError;

/// A result table read back (for tests and tools): rows of f32 and, for CSV/JSON, names.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub names: Option<Vec<String>>,
    pub rows: Vec<Vec<f32>>,
}

/// Reads a table written by [`super::TableWriter`] (CSV with header, JSON rows, NPY (N, C)
/// f4/f8, NPZ arrays side by side in archive order).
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
        DataFormat::Npz => {
            let arrays = read_npz(path)?;
            let n = arrays.first().map_or(0, |a| a.rows());
            if let Some(a) = arrays.iter().find(|a| a.rows() != n) {
                return Err(ToolsError::input(
                    path,
                    &a.name,
                    format!("{} rows, the first array has {n}", a.rows()),
                ));
            }
            let rows = (0..n)
                .map(|i| arrays.iter().flat_map(|a| a.row(i).to_vec()).collect())
                .collect();
            Ok(Table { names: None, rows })
        }
    }
}

/// One array of an `.npz`, as f32.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedArray {
    /// The name numpy gives it (the entry's file name without `.npy`).
    pub name: String,
    pub shape: Vec<u64>,
    /// C order.
    pub data: Vec<f32>,
}

impl NamedArray {
    /// Rows: the first dimension.
    pub fn rows(&self) -> usize {
        self.shape.first().map_or(0, |&n| n as usize)
    }

    /// Values per row: the product of the other dimensions.
    pub fn cols(&self) -> usize {
        self.shape[1..].iter().product::<u64>() as usize
    }

    pub fn row(&self, i: usize) -> &[f32] {
        let c = self.cols();
        &self.data[i * c..(i + 1) * c]
    }
}

/// Every array of an `.npz` (a zip of `.npy` files, stored or deflated), in archive order;
/// each must be f4 or f8.
pub fn read_npz(path: &Path) -> Result<Vec<NamedArray>, ToolsError> {
    let file = File::open(path).map_err(|e| ToolsError::io(path, e))?;
    let zip_err = |e: zip::result::ZipError| ToolsError::input(path, "zip", e.to_string());
    let mut zip = zip::ZipArchive::new(BufReader::new(file)).map_err(zip_err)?;
    let mut out = Vec::with_capacity(zip.len());
    for i in 0..zip.len() {
        let entry = zip.by_index(i).map_err(zip_err)?;
        let entry_name = entry.name().to_string();
        let Some(name) = entry_name.strip_suffix(".npy") else {
            continue;
        };
        let name = name.to_string();
        let npy = npyz::NpyFile::new(entry)
            .map_err(|e| ToolsError::input(path, &entry_name, e.to_string()))?;
        let shape = npy.shape().to_vec();
        if shape.len() > 1 && npy.order() == npyz::Order::Fortran {
            return Err(ToolsError::input(
                path,
                &entry_name,
                "Fortran-order arrays are not read (write them C-ordered)",
            ));
        }
        let data = match npy.try_data::<f32>() {
            Ok(r) => r.into_iter().collect::<Result<Vec<f32>, _>>(),
            Err(npy) => npy
                .data::<f64>()
                .map_err(|e| std::io::Error::other(e.to_string()))
                .and_then(|r| {
                    r.into_iter()
                        .map(|v| v.map(|v| v as f32))
                        .collect::<Result<Vec<f32>, _>>()
                }),
        }
        .map_err(|e| ToolsError::input(path, &entry_name, e.to_string()))?;
        out.push(NamedArray { name, shape, data });
    }
    Ok(out)
}
