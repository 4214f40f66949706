//! Array payloads: base64 data URIs holding raw, gzip or zlib bytes (SEMANTICS.md section 1).
//!
//! Decoding never allocates more than the expected size (already checked against the
//! `Limits`), and inflation stops as soon as it would exceed it (gzip bombs).

use crate::problem::Code;
use base64::engine::general_purpose::STANDARD;
use base64::Engine;
use flate2::Compression;
use std::io::{self, Read};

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
pub fn strip_data_uri(s: &str) -> Result<&str, String> {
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
    let mut out = vec![0u8; expected];
    let kind = decode_into(s, &mut out)?;
    Ok((out, kind))
}

/// Decodes one payload string into `out`, which has exactly the expected size: compressed
/// payloads inflate straight into it, so the only other buffer is the base64-decoded bytes.
pub(crate) fn decode_into(s: &str, out: &mut [u8]) -> Result<Compressed, DecodeError> {
    let b64 = strip_data_uri(s).map_err(DecodeError::Base64)?;
    if let Some(kind) = stream_compressed(b64, out) {
        return Ok(kind);
    }
    decode_whole(b64, out)
}

/// The common case without the compressed bytes in memory at once: a gzip or zlib payload
/// inflated while its base64 is decoded, straight into `out` (for a full-size density grid
/// that saves a 70 MiB buffer at the peak of a load). `None` when the payload is anything
/// else (raw, corrupt, another size): [`decode_whole`] then decides and reports it, so every
/// message stays what it was.
fn stream_compressed(b64: &str, out: &mut [u8]) -> Option<Compressed> {
    let head = STANDARD.decode(b64.get(..4)?).ok()?;
    let kind = detect(&head);
    // A raw array of exactly the expected size may start like a header: the whole path
    // knows what to do with it.
    if kind == Compressed::Raw || decoded_len(b64) == Some(out.len()) {
        return None;
    }
    let bytes = io::BufReader::with_capacity(
        1 << 16,
        base64::read::DecoderReader::new(b64.as_bytes(), &STANDARD),
    );
    let inflated = match kind {
        Compressed::Gzip => {
            read_exact_size(flate2::bufread::MultiGzDecoder::new(bytes), out, "gzip").is_ok()
        }
        Compressed::Zlib => {
            let mut dec = flate2::bufread::ZlibDecoder::new(bytes);
            // The zlib stream must also be the whole payload (no trailing bytes).
            read_exact_size(&mut dec, out, "zlib").is_ok()
                && matches!(dec.into_inner().read(&mut [0u8; 1]), Ok(0))
        }
        Compressed::Raw => false,
    };
    inflated.then_some(kind)
}

/// Bytes that canonical, padded base64 of this length decodes to (`None`: not a multiple
/// of 4 characters).
fn decoded_len(b64: &str) -> Option<usize> {
    if !b64.len().is_multiple_of(4) {
        return None;
    }
    let padding = b64.bytes().rev().take(2).filter(|&c| c == b'=').count();
    Some((b64.len() / 4 * 3).saturating_sub(padding))
}

/// [`decode_into`] with the base64 decoded in full first: raw payloads, and every error.
fn decode_whole(b64: &str, out: &mut [u8]) -> Result<Compressed, DecodeError> {
    let bytes = STANDARD
        .decode(b64)
        .map_err(|e| DecodeError::Base64(format!("invalid base64: {}", lower(&e.to_string()))))?;
    let kind = detect(&bytes);
    let inflated = match kind {
        Compressed::Gzip => Some(inflate_gzip(&bytes, out)),
        Compressed::Zlib => Some(inflate_zlib(&bytes, out)),
        Compressed::Raw => None,
    };
    match inflated {
        Some(Ok(())) => Ok(kind),
        // A raw array can start with bytes that look like a header; its length decides.
        Some(Err(_)) | None if bytes.len() == out.len() => {
            out.copy_from_slice(&bytes);
            Ok(Compressed::Raw)
        }
        Some(Err(m)) => Err(DecodeError::Compression(m)),
        None => Err(DecodeError::Length {
            actual: bytes.len(),
        }),
    }
}

/// No deflate stream inflates more than 1032-fold (a 258-byte match per 2 bits).
const MAX_DEFLATE_RATIO: usize = 1032;

/// Checks that a payload could decode to `expected` bytes before a buffer of that size is
/// allocated, so that a tiny payload cannot make the reader allocate what its shape claims
/// (a shape at the limit with 8 bytes of data). The common case looks only at the string's
/// length and first 4 characters; only a payload that fails is decoded in full, to report
/// exactly what [`decode_into`] would. A payload that passes may still fail there.
pub(crate) fn precheck(s: &str, expected: usize) -> Result<(), DecodeError> {
    let b64 = strip_data_uri(s).map_err(DecodeError::Base64)?;
    let inflatable = |kind: Compressed, len: usize| {
        kind != Compressed::Raw
            && expected <= len.saturating_mul(MAX_DEFLATE_RATIO).saturating_add(1024)
    };
    if b64.len() % 4 == 0 {
        let padding = b64.bytes().rev().take(2).filter(|&c| c == b'=').count();
        let len = (b64.len() / 4 * 3).saturating_sub(padding);
        if len == expected {
            return Ok(());
        }
        if let Some(Ok(head)) = b64.get(..4).map(|h| STANDARD.decode(h)) {
            if inflatable(detect(&head), len) {
                return Ok(());
            }
        }
    }
    let bytes = STANDARD
        .decode(b64)
        .map_err(|e| DecodeError::Base64(format!("invalid base64: {}", lower(&e.to_string()))))?;
    match detect(&bytes) {
        _ if bytes.len() == expected => Ok(()),
        Compressed::Raw => Err(DecodeError::Length {
            actual: bytes.len(),
        }),
        kind if inflatable(kind, bytes.len()) => Ok(()),
        kind => Err(DecodeError::Compression(format!(
            "a {}-byte {} stream cannot inflate to the expected {expected} bytes",
            bytes.len(),
            if kind == Compressed::Gzip {
                "gzip"
            } else {
                "zlib"
            }
        ))),
    }
}

/// Library messages in this crate's style: lower-case, no trailing period.
pub(crate) fn lower(s: &str) -> String {
    s.trim_end_matches('.').to_lowercase()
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

fn inflate_gzip(bytes: &[u8], out: &mut [u8]) -> Result<(), String> {
    // Concatenated members are accepted; trailing non-gzip bytes make the decoder fail.
    read_exact_size(flate2::bufread::MultiGzDecoder::new(bytes), out, "gzip")
}

fn inflate_zlib(bytes: &[u8], out: &mut [u8]) -> Result<(), String> {
    let mut dec = flate2::bufread::ZlibDecoder::new(bytes);
    read_exact_size(&mut dec, out, "zlib")?;
    let trailing = dec.get_ref().len();
    if trailing > 0 {
        return Err(format!("{trailing} trailing bytes after the zlib stream"));
    }
    Ok(())
}

/// Fills `out` exactly and checks that the stream then ends: inflation never writes past
/// the expected size, whatever the stream holds (gzip bombs).
fn read_exact_size<R: Read>(mut r: R, out: &mut [u8], what: &str) -> Result<(), String> {
    let expected = out.len();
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
            Err(e) => {
                return Err(format!(
                    "{what} stream is corrupt: {}",
                    lower(&e.to_string())
                ))
            }
        }
    }
    let mut extra = [0u8; 1];
    loop {
        match r.read(&mut extra) {
            Ok(0) => return Ok(()),
            Ok(_) => {
                return Err(format!(
                    "{what} stream inflates to more than the expected {expected} bytes"
                ))
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => {
                return Err(format!(
                    "{what} stream is corrupt after {expected} bytes (trailing data?): {}",
                    lower(&e.to_string())
                ))
            }
        }
    }
}

/// Bytes per independently compressed piece of a parallel gzip stream.
const PIECE: usize = 4 << 20;

/// gzip at `level` (0 ..= 9): one standard gzip member, compressed in parallel the way pigz
/// does it. Each 4 MiB piece is deflated on its own and ends with a sync flush (byte-aligned,
/// not final); the last piece ends the stream. Any inflater reads it as a single stream.
pub fn gzip(bytes: &[u8], level: u32) -> Vec<u8> {
    use rayon::prelude::*;
    let level = Compression::new(level.min(9));
    let pieces: Vec<&[u8]> = if bytes.is_empty() {
        vec![bytes]
    } else {
        bytes.chunks(PIECE).collect()
    };
    let last = pieces.len() - 1;
    let parts: Vec<(Vec<u8>, crc32fast::Hasher)> = pieces
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let mut crc = crc32fast::Hasher::new();
            crc.update(p);
            (deflate_piece(p, level, i == last), crc)
        })
        .collect();
    let mut crc = crc32fast::Hasher::new();
    let mut out = Vec::with_capacity(18 + parts.iter().map(|p| p.0.len()).sum::<usize>());
    // Header: magic, deflate, no flags, mtime 0, no extra flags, OS unknown.
    out.extend_from_slice(&[0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 255]);
    for (data, c) in &parts {
        out.extend_from_slice(data);
        crc.combine(c);
    }
    out.extend_from_slice(&crc.finalize().to_le_bytes());
    out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
    out
}

/// Raw deflate of one piece: sync-flushed, or finished when it is the last.
fn deflate_piece(input: &[u8], level: Compression, last: bool) -> Vec<u8> {
    use flate2::{Compress, FlushCompress, Status};
    let mut c = Compress::new(level, false);
    let mut out = Vec::with_capacity(input.len() + input.len() / 8 + 1024);
    let flush = if last {
        FlushCompress::Finish
    } else {
        FlushCompress::Sync
    };
    loop {
        if out.capacity() - out.len() < 1024 {
            out.reserve(out.capacity() / 2 + 1024);
        }
        let consumed = c.total_in() as usize;
        // Compressing into a Vec with spare room cannot fail.
        let status = c
            .compress_vec(&input[consumed..], &mut out, flush)
            .expect("deflate into a vec");
        let all_in = c.total_in() as usize == input.len();
        // A flush is complete when the compressor stops short of filling the output.
        let done = if last {
            status == Status::StreamEnd
        } else {
            all_in && out.len() < out.capacity()
        };
        if done {
            return out;
        }
    }
}

/// `data:application/octet-stream;base64,` followed by standard padded base64 of `bytes`.
pub fn data_uri(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(DATA_URI_PREFIX.len() + bytes.len().div_ceil(3) * 4);
    s.push_str(DATA_URI_PREFIX);
    STANDARD.encode_string(bytes, &mut s);
    s
}

/// Decodes a payload string (data URI or bare base64; raw, gzip or zlib) to exactly
/// `expected` bytes, as the reader does. For tools and tests that inspect written files.
pub fn decode_payload(s: &str, expected: usize) -> Result<Vec<u8>, String> {
    decode(s, expected).map(|(b, _)| b).map_err(|e| match e {
        DecodeError::Base64(m) | DecodeError::Compression(m) => m,
        DecodeError::Length { actual } => format!("decoded {actual} bytes, expected {expected}"),
    })
}

/// Encodes bytes as a data URI, gzip-compressed or raw.
pub(crate) fn encode(bytes: &[u8], compress: bool, level: u32) -> String {
    if compress {
        data_uri(&gzip(bytes, level))
    } else {
        data_uri(bytes)
    }
}

/// Little-endian byte conversions. Payload bytes are unaligned, so no casts.
#[allow(missing_docs)]
pub mod le {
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
        let mut out = Vec::with_capacity(v.len() * 4);
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }
    pub fn from_i32(v: &[i32]) -> Vec<u8> {
        let mut out = Vec::with_capacity(v.len() * 4);
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }
    pub fn from_f16(v: &[f16]) -> Vec<u8> {
        let mut out = Vec::with_capacity(v.len() * 2);
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn gz(b: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), Compression::default());
        e.write_all(b).unwrap();
        e.finish().unwrap()
    }
    fn uri(b: &[u8]) -> String {
        format!("{DATA_URI_PREFIX}{}", STANDARD.encode(b))
    }

    /// A payload that cannot fill its buffer is refused before the buffer exists; one
    /// that can (or whose failure needs inflating to see) passes, with the same error
    /// kinds as a full decode.
    #[test]
    fn precheck_refuses_payloads_that_cannot_fill_their_buffer() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i % 7) as u8).collect();
        assert_eq!(precheck(&uri(&data), 1000), Ok(()));
        assert_eq!(precheck(&uri(&gz(&data)), 1000), Ok(()));
        assert_eq!(
            precheck(&uri(&data), 1 << 30),
            Err(DecodeError::Length { actual: 1000 })
        );
        assert!(matches!(
            precheck(&uri(&gz(&data)), 1 << 30),
            Err(DecodeError::Compression(_))
        ));
        // 16 MiB of zeros compress about 1030-fold: within the bound, refused only when
        // inflating (decode stops at the expected size).
        let bomb = uri(&gz(&vec![0u8; 16 << 20]));
        assert_eq!(precheck(&bomb, 16 << 20), Ok(()));
        assert!(matches!(
            decode(&bomb, 512),
            Err(DecodeError::Compression(_))
        ));
        for bad in ["@@@@", "QUJD\nRA==", "data:application/octet-stream;base64"] {
            assert!(
                matches!(precheck(bad, 1 << 20), Err(DecodeError::Base64(_))),
                "{bad}"
            );
        }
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
        // A zlib stream followed by bytes is refused whole, streamed or not.
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), Compression::default());
        std::io::Write::write_all(&mut z, &zeros[..1000]).unwrap();
        let mut zlib = z.finish().unwrap();
        assert_eq!(
            decode(&uri(&zlib), 1000).unwrap(),
            (zeros[..1000].to_vec(), Compressed::Zlib)
        );
        zlib.extend_from_slice(b"xyz");
        match decode(&uri(&zlib), 1000).unwrap_err() {
            DecodeError::Compression(m) => assert!(m.contains("3 trailing bytes"), "{m}"),
            e => panic!("{e:?}"),
        }
        // A corrupt base64 character inside a gzip payload is still a base64 error.
        let mut bad = uri(&gz(&zeros[..1000]));
        bad.replace_range(bad.len() - 9..bad.len() - 8, "*");
        assert_eq!(decode(&bad, 1000).unwrap_err().code(), Code::BadBase64);
        // Unpadded base64 is rejected.
        assert_eq!(decode("AAE", 2).unwrap_err().code(), Code::BadBase64);
    }

    #[test]
    fn parallel_gzip_is_one_standard_member() {
        use std::io::Read;
        for n in [0usize, 1, 1000, PIECE, PIECE * 2 + 12345] {
            let data: Vec<u8> = (0..n).map(|i| ((i * 7919) % 251 / 50) as u8).collect();
            let gz = gzip(&data, 6);
            // GzDecoder reads a single member only, and checks the CRC and length.
            let mut back = Vec::new();
            flate2::read::GzDecoder::new(&gz[..])
                .read_to_end(&mut back)
                .unwrap();
            assert_eq!(back, data, "n = {n}");
            assert_eq!(decode(&uri(&gz), n).unwrap().0, data);
        }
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
