//! Table files: rows of f32 in named column groups, as `.csv`, `.json`, `.npy` or `.npz`
//! (chosen by extension), and the 3-vector inputs (points, directions) `query` reads.
//!
//! What it is for: streaming a result table to disk ([`TableWriter`]) and reading one back
//! ([`read_table`], [`read_npz`]); reading points or directions in chunks ([`Vec3Reader`]).
//! What it is not: it knows nothing of models or of what the columns mean ([`crate::query_io`]
//! names the query's columns and runs the query).
//!
//! One table in each format, for columns grouped as `point: x y z`, `sigma: sigma`,
//! `color: color_r color_g color_b`:
//! * `.csv`: a header row naming every column (`x,y,z,sigma,color_r,color_g,color_b`), then
//!   one row per line.
//! * `.json`: an array of one object per row, one field per group:
//!   `{"point": [x, y, z], "sigma": s, "color": [r, g, b]}`. A group of one column named like
//!   the group (`sigma`) is a number, every other group an array.
//! * `.npz`: one float32 array per group, named like the group: `point` (N, 3), `sigma` (N,),
//!   `color` (N, 3); numpy reads it as a dict (`np.load(f)["sigma"]`). Stored uncompressed,
//!   as `np.savez` writes it.
//! * `.npy`: one float32 array (N, C) with the CSV's columns in the CSV's order (the names are
//!   not in the file: whoever documents the table documents its column list).
//!
//! Memory is bounded by the chunk size: inputs are read in chunks (`.json` inputs are parsed
//! whole and limited to [`MAX_JSON_INPUT`] bytes), rows are written as they come (`.npz` spools
//! each group to an anonymous temporary file beside the output and assembles the archive at
//! [`TableWriter::finish`]).

mod npy;
mod points;
mod reader;
mod writer;

use std::path::Path;

use crate::error::ToolsError;

pub use points::{read_vec3s, write_vec3s, Vec3Reader};
pub use reader::{read_npz, read_table, NamedArray, Table};
pub use writer::TableWriter;

/// Largest `.json` input accepted (it is parsed whole).
pub const MAX_JSON_INPUT: u64 = 256 << 20;
/// Rows read per chunk by [`read_vec3s`].
pub const READ_CHUNK: usize = 1 << 16;

/// A table file format, from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataFormat {
    Csv,
    Json,
    Npy,
    Npz,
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
            Some("npz") => Ok(DataFormat::Npz),
            _ => Err(ToolsError::UnsupportedFormat {
                path: path.display().to_string(),
                expected: ".csv, .json, .npy or .npz",
            }),
        }
    }
}

/// Named column groups of a table.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// (group name: JSON key and NPZ array name, CSV column names) per group.
    pub groups: Vec<(String, Vec<String>)>,
}

impl Columns {
    /// One group called `group` with these columns.
    pub fn named(group: &str, names: &[&str]) -> Columns {
        Columns {
            groups: vec![(
                group.to_string(),
                names.iter().map(|s| s.to_string()).collect(),
            )],
        }
    }

    /// Total number of columns.
    pub fn width(&self) -> usize {
        self.groups.iter().map(|g| g.1.len()).sum()
    }

    /// CSV header names, in order.
    pub fn names(&self) -> Vec<String> {
        self.groups.iter().flat_map(|g| g.1.clone()).collect()
    }

    /// Group names, in order (JSON keys, NPZ array names).
    pub fn group_names(&self) -> Vec<&str> {
        self.groups.iter().map(|g| g.0.as_str()).collect()
    }
}

/// Whether a group is a scalar per row: one column named like the group (`sigma`). It is a
/// JSON number and a 1-D NPZ array; every other group is a JSON array and an (N, k) NPZ array.
fn is_scalar(group: &str, names: &[String]) -> bool {
    names.len() == 1 && names[0] == group
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns() -> Columns {
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        Columns {
            groups: vec![
                ("point".into(), s(&["x", "y", "z"])),
                ("sigma".into(), s(&["sigma"])),
                ("f".into(), s(&["f0"])),
            ],
        }
    }

    fn rows() -> Vec<Vec<f32>> {
        vec![
            vec![0.5, -1.0, 2.0, 3.25, -0.0],
            vec![1e-7, 4.0, -5.5, 0.0, 1e30],
        ]
    }

    fn write(path: &Path) {
        let mut w = TableWriter::create(path, columns()).unwrap();
        for r in rows() {
            w.write_row(&r).unwrap();
        }
        assert_eq!(w.finish().unwrap(), 2);
    }

    #[test]
    fn every_format_reads_back_the_same_rows() {
        let dir = tempfile::tempdir().unwrap();
        for ext in ["csv", "json", "npy", "npz"] {
            let p = dir.path().join(format!("t.{ext}"));
            write(&p);
            let t = read_table(&p).unwrap();
            assert_eq!(t.rows, rows(), "{ext}");
            match ext {
                "csv" => assert_eq!(t.names.unwrap(), ["x", "y", "z", "sigma", "f0"]),
                "json" => assert_eq!(t.names.unwrap(), ["point", "sigma", "f"]),
                _ => assert!(t.names.is_none()),
            }
        }
        // JSON: a one-column group named like its column is a number, any other an array.
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("t.json")).unwrap())
                .unwrap();
        assert_eq!(
            v[0],
            serde_json::json!({"point": [0.5, -1.0, 2.0], "sigma": 3.25, "f": [-0.0]})
        );
        // NPZ: one array per group, (N,) for the scalar, (N, k) otherwise; nothing else, and
        // no temporary spool left beside the output.
        let a = read_npz(&dir.path().join("t.npz")).unwrap();
        let shapes: Vec<(&str, &[u64])> =
            a.iter().map(|a| (a.name.as_str(), &a.shape[..])).collect();
        assert_eq!(
            shapes,
            [
                ("point", &[2, 3][..]),
                ("sigma", &[2][..]),
                ("f", &[2, 1][..])
            ]
        );
        assert_eq!(a[1].data, [3.25, 0.0]);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 4);
        // An empty table is still a valid archive of empty arrays.
        let p = dir.path().join("empty.npz");
        TableWriter::create(&p, columns())
            .unwrap()
            .finish()
            .unwrap();
        let a = read_npz(&p).unwrap();
        assert_eq!(a.len(), 3);
        assert!(a.iter().all(|a| a.shape[0] == 0 && a.data.is_empty()));
    }

    #[test]
    fn npz_is_deterministic_and_stored() {
        let dir = tempfile::tempdir().unwrap();
        let (p, q) = (dir.path().join("a.npz"), dir.path().join("b.npz"));
        write(&p);
        write(&q);
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(bytes, std::fs::read(&q).unwrap());
        assert_eq!(&bytes[..4], b"PK\x03\x04");
        // Stored entries: each .npy (magic included) appears verbatim in the archive.
        let magic = b"\x93NUMPY\x01\x00";
        assert_eq!(bytes.windows(magic.len()).filter(|w| w == magic).count(), 3);
    }

    #[test]
    fn points_are_not_read_from_npz() {
        let e = read_vec3s(Path::new("points.npz")).unwrap_err().to_string();
        assert!(
            e.contains("points.npz") && e.contains(".csv, .json or .npy"),
            "{e}"
        );
    }
}
