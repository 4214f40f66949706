//! Array payloads: base64 data URIs holding raw, gzip or zlib bytes (SEMANTICS.md section 1).
//!
//! Decoding never allocates more than the expected size (already checked against the
//! `Limits`), and inflation stops as soon as it would exceed it (gzip bombs).

use crate::problem::Code;
use base64::engine::general_purpose::STANDARD;
use base64::Engine;
use flate2::Compression;
use std::io::{self, Read, Write};

/// The prefix the reference exporter writes and the writer reproduces.
pub const DATA_URI_PREFIX: &str = "data:application/octet-stream;base64,";

/// How a payload was (or is to be) stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compressed {
    Raw,
    Gzip,
    Zlib,
}

/// Strips a data URI's header (everything through the first `,`) when the string starts with
/// `data:`; otherwise the whole string is base64.
pub(crate) fn strip_data_uri(s: &str) -> Result<&str, String> {
    if let Some(rest) = s.strip_prefix("data:") {
        match rest.find(',') {
            Some(i) => Ok(&rest[i + 1..]),
            None => Err("data uri without ','".to_string()),
        }
    } else {
        Ok(s)
    }
}

/// Why a payload could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum DecodeError {
    Base64(String),
    Compression(String),
    /// Not compressed, and the decoded byte count is not the expected one.
    Length {
        actual: usize,
    },
}

impl DecodeError {
    pub(crate) fn code(&self) -> Code {
        match self {
            DecodeError::Base64(_) => Code::BadBase64,
            DecodeError::Compression(_) => Code::BadCompression,
            DecodeError::Length { .. } => Code::ShapeMismatch,
        }
    }
}

/// Decodes one payload string to exactly `expected` bytes.
pub(crate) fn decode(s: &str, expected: usize) -> Result<(Vec<u8>, Compressed), DecodeError> {
    let b64 = strip_data_uri(s).map_err(DecodeError::Base64)?;
    let bytes = STANDARD
        .decode(b64)
        .map_err(|e| DecodeError::Base64(format!("invalid base64: {e}")))?;
    let kind = detect(&bytes);
    let inflated = match kind {
        Compressed::Gzip => Some(inflate_gzip(&bytes, expected)),
        Compressed::Zlib => Some(inflate_zlib(&bytes, expected)),
        Compressed::Raw => None,
    };
    match inflated {
        Some(Ok(out)) => Ok((out, kind)),
        // A raw array can start with bytes that look like a header; its length decides.
        Some(Err(_)) if bytes.len() == expected => Ok((bytes, Compressed::Raw)),
        Some(Err(m)) => Err(DecodeError::Compression(m)),
        None if bytes.len() == expected => Ok((bytes, Compressed::Raw)),
        None => Err(DecodeError::Length {
            actual: bytes.len(),
        }),
    }
}

fn detect(b: &[u8]) -> Compressed {
    if b.len() >= 2 && b[0] == 0x1f && b[1] == 0x8b {
        Compressed::Gzip
    } else if b.len() >= 2 && is_zlib_header(b[0], b[1]) {
        Compressed::Zlib
    } else {
        Compressed::Raw
    }
}

/// RFC 1950: deflate method, window <= 32K, check bits, no preset dictionary.
fn is_zlib_header(cmf: u8, flg: u8) -> bool {
    cmf & 0x0f == 8
        && cmf >> 4 <= 7
        && (u16::from(cmf) * 256 + u16::from(flg)) % 31 == 0
        && flg & 0x20 == 0
}

fn inflate_gzip(bytes: &[u8], expected: usize) -> Result<Vec<u8>, String> {
    // Concatenated members are accepted; trailing non-gzip bytes make the decoder fail.
    read_exact_size(
        flate2::bufread::MultiGzDecoder::new(bytes),
        expected,
        "gzip",
    )
}

fn inflate_zlib(bytes: &[u8], expected: usize) -> Result<Vec<u8>, String> {
    let mut dec = flate2::bufread::ZlibDecoder::new(bytes);
    let out = read_exact_size(&mut dec, expected, "zlib")?;
    let trailing = dec.get_ref().len();
    if trailing > 0 {
        return Err(format!("{trailing} trailing bytes after the zlib stream"));
    }
    Ok(out)
}

/// Reads exactly `expected` bytes and checks that the stream then ends.
fn read_exact_size<R: Read>(mut r: R, expected: usize, what: &str) -> Result<Vec<u8>, String> {
    let mut out = vec![0u8; expected];
    let mut filled = 0;
    while filled < expected {
        match r.read(&mut out[filled..]) {
            Ok(0) => {
                return Err(format!(
                    "{what} stream inflates to {filled} bytes, expected {expected}"
                ))
            }
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(format!("{what} stream is corrupt: {e}")),
        }
    }
    let mut extra = [0u8; 1];
    loop {
        match r.read(&mut extra) {
            Ok(0) => return Ok(out),
            Ok(_) => {
                return Err(format!(
                    "{what} stream inflates to more than the expected {expected} bytes"
                ))
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => {
                return Err(format!(
                    "{what} stream is corrupt after {expected} bytes: {e}"
                ))
            }
        }
    }
}

/// Encodes bytes as a data URI, gzip-compressed or raw.
pub(crate) fn encode(bytes: &[u8], gzip: bool, level: Compression) -> String {
    let compressed;
    let payload: &[u8] = if gzip {
        let mut enc =
            flate2::write::GzEncoder::new(Vec::with_capacity(bytes.len() / 2 + 64), level);
        // Writing to a Vec cannot fail.
        enc.write_all(bytes).expect("write to vec");
        compressed = enc.finish().expect("write to vec");
        &compressed
    } else {
        bytes
    };
    let mut s = String::with_capacity(DATA_URI_PREFIX.len() + payload.len().div_ceil(3) * 4);
    s.push_str(DATA_URI_PREFIX);
    STANDARD.encode_string(payload, &mut s);
    s
}

/// Little-endian byte conversions. Payload bytes are unaligned, so no casts.
pub(crate) mod le {
    use half::f16;

    pub fn to_f32(b: &[u8]) -> Vec<f32> {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }
    pub fn to_i32(b: &[u8]) -> Vec<i32> {
        b.chunks_exact(4)
            .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }
    pub fn to_f16(b: &[u8]) -> Vec<f16> {
        b.chunks_exact(2)
            .map(|c| f16::from_le_bytes([c[0], c[1]]))
            .collect()
    }
    pub fn from_f32(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }
    pub fn from_i32(v: &[i32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }
    pub fn from_f16(v: &[f16]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gz(b: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), Compression::default());
        e.write_all(b).unwrap();
        e.finish().unwrap()
    }
    fn uri(b: &[u8]) -> String {
        format!("{DATA_URI_PREFIX}{}", STANDARD.encode(b))
    }

    #[test]
    fn raw_gzip_zlib_and_concatenated_members_decode() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i % 7) as u8).collect();
        assert_eq!(
            decode(&uri(&data), 1000).unwrap(),
            (data.clone(), Compressed::Raw)
        );
        assert_eq!(decode(&uri(&gz(&data)), 1000).unwrap().0, data);
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Compression::default());
        z.write_all(&data).unwrap();
        let z = z.finish().unwrap();
        assert_eq!(
            decode(&uri(&z), 1000).unwrap(),
            (data.clone(), Compressed::Zlib)
        );
        let mut two = gz(&data[..400]);
        two.extend(gz(&data[400..]));
        assert_eq!(decode(&uri(&two), 1000).unwrap().0, data);
        // Without the data: prefix the whole string is base64.
        assert_eq!(decode(&STANDARD.encode(&data), 1000).unwrap().0, data);
    }

    #[test]
    fn bombs_and_wrong_sizes_are_rejected() {
        let zeros = vec![0u8; 1 << 20];
        match decode(&uri(&gz(&zeros)), 1000).unwrap_err() {
            DecodeError::Compression(m) => assert!(m.contains("more than"), "{m}"),
            e => panic!("{e:?}"),
        }
        let e = decode(&uri(&gz(&zeros[..10])), 1000).unwrap_err();
        assert_eq!(e.code(), Code::BadCompression);
        let mut trailing = gz(&zeros[..1000]);
        trailing.extend_from_slice(b"junk");
        assert_eq!(
            decode(&uri(&trailing), 1000).unwrap_err().code(),
            Code::BadCompression
        );
        assert_eq!(
            decode(&uri(&[1, 2, 3]), 4).unwrap_err().code(),
            Code::ShapeMismatch
        );
        assert_eq!(decode("data:abc", 4).unwrap_err().code(), Code::BadBase64);
        // Unpadded base64 is rejected.
        assert_eq!(decode("AAE", 2).unwrap_err().code(), Code::BadBase64);
    }

    #[test]
    fn raw_bytes_that_look_like_a_header_are_raw() {
        let mut data = vec![0x1f, 0x8b];
        data.extend(std::iter::repeat_n(7u8, 30));
        assert_eq!(decode(&uri(&data), 32).unwrap(), (data, Compressed::Raw));
        let mut z = vec![0x78, 0x9c];
        z.extend(std::iter::repeat_n(7u8, 30));
        assert_eq!(decode(&uri(&z), 32).unwrap(), (z, Compressed::Raw));
    }
}
