//! PNG output of rendered pixels, the one encoder the CLI, the tools and library users share:
//! 8 or 16-bit, an sRGB chunk, SEMANTICS.md section 11 quantization (`round(255 v)` of the
//! clamped value, NaN becoming 0).

use std::path::Path;

use nerf_asset_core::Image;
use nerf_asset_format::{FormatError, Overwrite};

use crate::Error;

/// PNG sample depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BitDepth {
    #[default]
    Eight,
    Sixteen,
}

/// How hard the PNG's deflate stream is compressed. The pixels are the same whichever.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PngCompression {
    /// fdeflate's PNG-tuned fast mode: the default, a few milliseconds for a frame.
    #[default]
    Fast,
    /// The png crate's balanced level (its own default).
    Balanced,
    /// The smallest file, at several times the encoding time.
    Smallest,
}

impl PngCompression {
    fn level(self) -> png::Compression {
        match self {
            PngCompression::Fast => png::Compression::Fast,
            PngCompression::Balanced => png::Compression::Balanced,
            PngCompression::Smallest => png::Compression::High,
        }
    }
}

/// Why pixels could not be encoded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PngError {
    #[error("png encoding failed: {0}")]
    Encode(#[from] png::EncodingError),
    #[error(
        "image buffer has {got} values, expected {expected} ({width} x {height} x {channels})"
    )]
    BadBuffer {
        got: usize,
        expected: usize,
        width: u32,
        height: u32,
        channels: usize,
    },
    #[error(
        "image size {width} x {height} is not supported by png (1 ..= {} per side)",
        u32::MAX
    )]
    BadSize { width: u32, height: u32 },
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

#[inline]
fn clamp01(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// A float image: `data[(y * width + x) * channels + c]`, `channels` in 1..=4
/// (gray, gray+alpha, RGB, RGBA).
#[derive(Debug, Clone, Copy)]
pub struct FloatImage<'a> {
    pub width: u32,
    pub height: u32,
    pub channels: usize,
    pub data: &'a [f32],
}

impl<'a> FloatImage<'a> {
    /// A rendered frame's RGBA.
    pub fn rgba(image: &'a Image) -> FloatImage<'a> {
        FloatImage {
            width: image.width,
            height: image.height,
            channels: 4,
            data: &image.rgba,
        }
    }

    /// Error unless `data` holds `width x height x channels` values and both sides are non-zero.
    pub fn check(&self) -> Result<(), PngError> {
        let expected = self.width as usize * self.height as usize * self.channels;
        if !(1..=4).contains(&self.channels) || self.data.len() != expected {
            return Err(PngError::BadBuffer {
                got: self.data.len(),
                expected,
                width: self.width,
                height: self.height,
                channels: self.channels,
            });
        }
        if self.width == 0 || self.height == 0 {
            return Err(PngError::BadSize {
                width: self.width,
                height: self.height,
            });
        }
        Ok(())
    }
}

/// Encodes a float image as PNG bytes with an sRGB chunk, [`PngCompression::Fast`].
pub fn encode_png(img: FloatImage<'_>, depth: BitDepth) -> Result<Vec<u8>, PngError> {
    encode_png_with(img, depth, PngCompression::default())
}

/// [`encode_png`] at a chosen compression.
pub fn encode_png_with(
    img: FloatImage<'_>,
    depth: BitDepth,
    compression: PngCompression,
) -> Result<Vec<u8>, PngError> {
    img.check()?;
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, img.width, img.height);
        enc.set_color(match img.channels {
            1 => png::ColorType::Grayscale,
            2 => png::ColorType::GrayscaleAlpha,
            3 => png::ColorType::Rgb,
            _ => png::ColorType::Rgba,
        });
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        enc.set_compression(compression.level());
        let bytes: Vec<u8> = match depth {
            BitDepth::Eight => {
                enc.set_depth(png::BitDepth::Eight);
                img.data.iter().map(|&v| quantize8(v)).collect()
            }
            BitDepth::Sixteen => {
                enc.set_depth(png::BitDepth::Sixteen);
                // PNG stores 16-bit samples big-endian.
                img.data
                    .iter()
                    .flat_map(|&v| quantize16(v).to_be_bytes())
                    .collect()
            }
        };
        let mut writer = enc.write_header()?;
        writer.write_image_data(&bytes)?;
        writer.finish()?;
    }
    Ok(out)
}

/// Writes `image` to `path` as an 8-bit RGBA PNG (what `nerf-asset render --alpha` writes)
/// through the one publish API: atomic (a failure never leaves a partial PNG), with the usual
/// permissions, and an existing file is replaced only under [`Overwrite::Force`].
pub fn save_png(image: &Image, path: impl AsRef<Path>, overwrite: Overwrite) -> Result<(), Error> {
    let path = path.as_ref();
    let bytes = encode_png(FloatImage::rgba(image), BitDepth::Eight)?;
    nerf_asset_publish::publish_bytes(path, &bytes, overwrite)
        .map_err(|e| Error::Format(FormatError::Publish(e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(bytes: &[u8]) -> Vec<u8> {
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        buf
    }

    #[test]
    fn save_png_keeps_an_existing_file_unless_forced() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        std::fs::write(&path, b"precious").unwrap();
        let image = Image {
            width: 2,
            height: 1,
            rgba: vec![0.5; 8],
            depth: None,
            stats: Default::default(),
        };
        let e = save_png(&image, &path, Overwrite::Never).unwrap_err();
        assert!(
            e.to_string().contains("a.png") && e.to_string().contains("exists"),
            "{e}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"precious");
        save_png(&image, &path, Overwrite::Force).unwrap();
        assert_eq!(&std::fs::read(&path).unwrap()[1..4], b"PNG");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temp left"
        );
    }

    #[test]
    fn every_compression_gives_the_same_pixels() {
        // A smooth gradient with some noise: compressible, not trivially.
        let (w, h) = (64u32, 48u32);
        let data: Vec<f32> = (0..w * h * 3)
            .map(|i| ((i % 97) as f32 / 97.0 + (i / 192) as f32 / 48.0) * 0.5)
            .collect();
        let img = FloatImage {
            width: w,
            height: h,
            channels: 3,
            data: &data,
        };
        let fast = encode_png_with(img, BitDepth::Eight, PngCompression::Fast).unwrap();
        let small = encode_png_with(img, BitDepth::Eight, PngCompression::Smallest).unwrap();
        let balanced = encode_png_with(img, BitDepth::Eight, PngCompression::Balanced).unwrap();
        assert_eq!(encode_png(img, BitDepth::Eight).unwrap(), fast);
        let pixels = decode(&fast);
        assert_eq!(pixels.len(), (w * h * 3) as usize);
        assert_eq!(decode(&small), pixels);
        assert_eq!(decode(&balanced), pixels);
        assert!(
            small.len() <= fast.len(),
            "{} > {}",
            small.len(),
            fast.len()
        );
    }
}
