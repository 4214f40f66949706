//! Saving a rendered [`Image`] as a PNG, the way `nerf-asset render` does (SEMANTICS.md
//! section 11 quantization: `round(255 v)` of the clamped value, NaN becoming 0).

use std::io::Write;
use std::path::Path;

use nerf_asset_core::Image;

use crate::Error;

/// PNG sample depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BitDepth {
    #[default]
    Eight,
    Sixteen,
}

fn clamp01(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// SEMANTICS.md section 11: `round(255 v)` of the clamped value (NaN becomes 0).
#[inline]
pub fn quantize8(v: f32) -> u8 {
    (clamp01(v) * 255.0).round() as u8
}

/// SEMANTICS.md section 11: `round(65535 v)` of the clamped value (NaN becomes 0).
#[inline]
pub fn quantize16(v: f32) -> u16 {
    (clamp01(v) * 65535.0).round() as u16
}

/// Encodes `channels`-channel (1 gray, 3 RGB, 4 RGBA) float samples in [0, 1] as a PNG.
pub fn encode_png(
    width: u32,
    height: u32,
    channels: usize,
    data: &[f32],
    depth: BitDepth,
) -> Result<Vec<u8>, Error> {
    let color = match channels {
        1 => png::ColorType::Grayscale,
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        n => {
            return Err(Error::Image(format!(
                "{n} channels per pixel (expected 1, 3 or 4)"
            )))
        }
    };
    if data.len() as u64 != width as u64 * height as u64 * channels as u64 {
        return Err(Error::Image(format!(
            "{} samples for a {width} x {height} image of {channels} channels",
            data.len()
        )));
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(color);
        let bytes: Vec<u8> = match depth {
            BitDepth::Eight => {
                enc.set_depth(png::BitDepth::Eight);
                data.iter().map(|&v| quantize8(v)).collect()
            }
            BitDepth::Sixteen => {
                enc.set_depth(png::BitDepth::Sixteen);
                // PNG stores 16-bit samples big-endian.
                data.iter()
                    .flat_map(|&v| quantize16(v).to_be_bytes())
                    .collect()
            }
        };
        let mut w = enc
            .write_header()
            .map_err(|e| Error::Image(e.to_string()))?;
        w.write_image_data(&bytes)
            .map_err(|e| Error::Image(e.to_string()))?;
    }
    Ok(out)
}

/// Writes `image` to `path` as an 8-bit RGBA PNG. The file is written beside its destination
/// and renamed into place when complete, so a failure never leaves a partial PNG; an
/// existing file is replaced.
pub fn save_png(image: &Image, path: impl AsRef<Path>) -> Result<(), Error> {
    let path = path.as_ref();
    let bytes = encode_png(image.width, image.height, 4, &image.rgba, BitDepth::Eight)?;
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".nerf-asset-")
        .suffix(".png.tmp")
        .tempfile_in(dir)
        .map_err(io)?;
    tmp.write_all(&bytes).map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}
