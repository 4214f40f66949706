//! NPY headers written by hand, and the NPZ archive assembled from spooled groups.
//!
//! NPY is written by hand because `npyz` wants the row count before the first row: a v1.0
//! header of fixed length with `<f4` and the shape, rewritten (or, in an NPZ, written) with
//! the real row count once it is known.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

use super::{is_scalar, Columns};

/// Length of every NPY header written here (10 bytes of magic, version and length, then the
/// dictionary padded with spaces and ended by a newline, a multiple of 64 as numpy wants).
pub(super) const NPY_HEADER_LEN: usize = 128;

/// The header of a little-endian f32, C-order array of this shape.
pub(super) fn npy_header(shape: &[u64]) -> Vec<u8> {
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {dims}, }}");
    let mut h = b"\x93NUMPY\x01\x00".to_vec();
    let body_len = NPY_HEADER_LEN - 10;
    h.extend_from_slice(&(body_len as u16).to_le_bytes());
    let mut body = dict.into_bytes();
    body.resize(body_len - 1, b' ');
    body.push(b'\n');
    h.extend_from_slice(&body);
    h
}

/// One group's values, spooled to an anonymous temporary file until the row count is known.
struct Spool {
    name: String,
    cols: usize,
    scalar: bool,
    data: BufWriter<File>,
}

/// The groups of an NPZ table being written: each row's values go to its group's spool;
/// [`NpzSpools::finish`] writes the archive, one `NAME.npy` per group.
pub(super) struct NpzSpools {
    spools: Vec<Spool>,
}

impl NpzSpools {
    /// Spools beside `out` (the same filesystem as the output, removed by the OS when
    /// dropped or when the process dies).
    pub(super) fn new(out: &Path, columns: &Columns) -> io::Result<NpzSpools> {
        let dir = match out.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let spools = columns
            .groups
            .iter()
            .map(|(name, names)| {
                Ok(Spool {
                    name: name.clone(),
                    cols: names.len(),
                    scalar: is_scalar(name, names),
                    data: BufWriter::new(tempfile::tempfile_in(dir)?),
                })
            })
            .collect::<io::Result<_>>()?;
        Ok(NpzSpools { spools })
    }

    /// One row, all groups' columns in order.
    pub(super) fn push(&mut self, row: &[f32]) -> io::Result<()> {
        let mut at = 0;
        for s in &mut self.spools {
            for v in &row[at..at + s.cols] {
                s.data.write_all(&v.to_le_bytes())?;
            }
            at += s.cols;
        }
        Ok(())
    }

    /// Writes the archive of `rows` rows to `out` (stored, not deflated, as `np.savez` does;
    /// ZIP64 for an array over 4 GiB). Entries carry the DOS epoch as their time, so the same
    /// table gives the same bytes.
    pub(super) fn finish<W: Write + Seek>(self, out: W, rows: u64) -> zip::result::ZipResult<W> {
        let mut zip = ZipWriter::new(out);
        for s in self.spools {
            let mut data = s.data.into_inner().map_err(|e| e.into_error())?;
            data.seek(SeekFrom::Start(0))?;
            let shape = if s.scalar {
                vec![rows]
            } else {
                vec![rows, s.cols as u64]
            };
            let size = NPY_HEADER_LEN as u64 + rows * s.cols as u64 * 4;
            let options = SimpleFileOptions::default()
                .compression_method(CompressionMethod::Stored)
                .large_file(size >= u64::from(u32::MAX));
            zip.start_file(format!("{}.npy", s.name), options)?;
            zip.write_all(&npy_header(&shape))?;
            io::copy(&mut data, &mut zip)?;
        }
        zip.finish()
    }
}
