//! [`TableWriter`]: rows of f32 streamed to `.csv`, `.json`, `.npy` or `.npz`.

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::npy::{npy_header, NpzSpools};
use super::{is_scalar, Columns, DataFormat};
use crate::error::ToolsError;

/// Streams rows of f32 to `.csv`, `.json`, `.npy` or `.npz` (the layouts are in the
/// [module docs](super)).
pub struct TableWriter {
    path: PathBuf,
    format: DataFormat,
    pub(crate) columns: Columns,
    out: BufWriter<File>,
    /// `.npz`: the groups' values until [`TableWriter::finish`].
    npz: Option<NpzSpools>,
    rows: u64,
    /// JSON: write rows as bare arrays (for [`super::write_vec3s`]) instead of objects.
    flat_json: bool,
}

impl TableWriter {
    pub fn create(path: &Path, columns: Columns) -> Result<TableWriter, ToolsError> {
        let format = DataFormat::of(path)?;
        let file = File::create(path).map_err(|e| ToolsError::io(path, e))?;
        let npz = match format {
            DataFormat::Npz => {
                Some(NpzSpools::new(path, &columns).map_err(|e| ToolsError::io(path, e))?)
            }
            _ => None,
        };
        let mut w = TableWriter {
            path: path.to_path_buf(),
            format,
            columns,
            out: BufWriter::new(file),
            npz,
            rows: 0,
            flat_json: false,
        };
        let header = match format {
            DataFormat::Csv => format!("{}\n", w.columns.names().join(",")).into_bytes(),
            DataFormat::Json => b"[".to_vec(),
            DataFormat::Npy => npy_header(&[0, w.columns.width() as u64]),
            DataFormat::Npz => Vec::new(),
        };
        w.put(&header)?;
        Ok(w)
    }

    /// JSON rows as bare arrays of every column, without group names.
    pub(crate) fn flat_json(mut self) -> TableWriter {
        self.flat_json = true;
        self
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
            DataFormat::Npz => {
                if let Some(spools) = &mut self.npz {
                    spools
                        .push(row)
                        .map_err(|e| ToolsError::io(&self.path, e))?;
                }
                Vec::new()
            }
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
                            if is_scalar(key, names) {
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
        let path = self.path.clone();
        let io = |e| ToolsError::io(&path, e);
        match self.format {
            DataFormat::Csv | DataFormat::Npz => {}
            DataFormat::Json => self.put(b"\n]\n")?,
            DataFormat::Npy => {
                let header = npy_header(&[self.rows, self.columns.width() as u64]);
                self.out.flush().map_err(io)?;
                let file = self.out.get_mut();
                file.seek(SeekFrom::Start(0)).map_err(io)?;
                file.write_all(&header).map_err(io)?;
            }
        }
        let mut out = match self.npz.take() {
            Some(spools) => spools
                .finish(self.out, self.rows)
                .map_err(|e| io(std::io::Error::other(e)))?,
            None => self.out,
        };
        out.flush().map_err(io)?;
        Ok(self.rows)
    }
}
