//! Image output shared by the CLI, the xtask and the image tests: PNG (8/16-bit, sRGB chunk,
//! SEMANTICS.md section 11 quantization), animated GIF for turntables, difference heatmaps and
//! the `<case>-actual/expected/difference.png` triple written when an image comparison fails.
//!
//! Pixels come in as f32 in [0, 1] (values outside are clamped first), row-major from the top
//! left, `channels` values per pixel. Files are written atomically (temporary file + rename) so
//! an interrupted run never leaves a truncated image under the requested name.

use std::path::{Path, PathBuf};

use nerf_asset_publish::Overwrite;

/// Errors from encoding or writing images.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Publish(#[from] nerf_asset_publish::PublishError),
    #[error("png encoding failed: {0}")]
    Png(#[from] png::EncodingError),
    #[error(transparent)]
    Encode(#[from] nerf_asset::PngError),
    #[error("gif encoding failed: {0}")]
    Gif(#[from] gif::EncodingError),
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
    #[error("image size {width} x {height} is not supported by {what} (1 ..= {max} per side)")]
    BadSize {
        width: u32,
        height: u32,
        what: &'static str,
        max: u32,
    },
    #[error("images to compare differ in size: {a:?} vs {b:?}")]
    SizeMismatch { a: (u32, u32), b: (u32, u32) },
}

pub use nerf_asset::{quantize16, quantize8, BitDepth, FloatImage};

/// Encodes a float image as PNG bytes with an sRGB chunk ([`nerf_asset::encode_png`], the
/// engine's one encoder).
pub fn encode_png(img: FloatImage<'_>, depth: BitDepth) -> Result<Vec<u8>, ImageError> {
    Ok(nerf_asset::encode_png(img, depth)?)
}

#[inline]
fn clamp01(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// Encodes 8-bit RGB bytes (already quantized) as PNG with an sRGB chunk.
pub fn encode_png_rgb8(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, ImageError> {
    let expected = width as usize * height as usize * 3;
    if rgb.len() != expected || width == 0 || height == 0 {
        return Err(ImageError::BadBuffer {
            got: rgb.len(),
            expected,
            width,
            height,
            channels: 3,
        });
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = enc.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
    }
    Ok(out)
}

/// Writes `bytes` to `path` through the one publish API (atomic, usual permissions); an
/// existing file is replaced only under [`Overwrite::Force`].
pub fn write_atomic(path: &Path, bytes: &[u8], overwrite: Overwrite) -> Result<(), ImageError> {
    Ok(nerf_asset_publish::publish_bytes(path, bytes, overwrite)?)
}

/// Encodes and writes a PNG atomically (see [`write_atomic`]).
pub fn write_png(
    path: &Path,
    img: FloatImage<'_>,
    depth: BitDepth,
    overwrite: Overwrite,
) -> Result<(), ImageError> {
    write_atomic(path, &encode_png(img, depth)?, overwrite)
}

/// Drops the alpha channel of an RGBA buffer.
pub fn rgba_to_rgb(rgba: &[f32]) -> Vec<f32> {
    rgba.chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Maps a depth map to gray in [0, 1]: `d / max_depth`, pixels with depth 0 (nothing hit) stay 0.
/// `max_depth` <= 0 uses the largest finite depth in the map.
pub fn depth_to_gray(depth: &[f32], max_depth: f32) -> Vec<f32> {
    let max = if max_depth > 0.0 {
        max_depth
    } else {
        depth
            .iter()
            .copied()
            .filter(|d| d.is_finite())
            .fold(0.0f32, f32::max)
    };
    depth
        .iter()
        .map(|&d| {
            if max > 0.0 && d.is_finite() {
                d / max
            } else {
                0.0
            }
        })
        .collect()
}

/// Writes an animated GIF from RGBA float frames (each `width * height * 4`), looping forever,
/// `delay_cs` hundredths of a second per frame. Each frame gets its own palette (NeuQuant).
pub fn encode_gif(
    width: u32,
    height: u32,
    frames: &[Vec<f32>],
    delay_cs: u16,
) -> Result<Vec<u8>, ImageError> {
    if width == 0 || height == 0 || width > u16::MAX as u32 || height > u16::MAX as u32 {
        return Err(ImageError::BadSize {
            width,
            height,
            what: "gif",
            max: u16::MAX as u32,
        });
    }
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, width as u16, height as u16, &[])?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        for f in frames {
            FloatImage {
                width,
                height,
                channels: 4,
                data: f,
            }
            .check()?;
            // Composite over nothing: GIF has 1-bit transparency, so write the opaque colour.
            let rgb: Vec<u8> = f
                .chunks_exact(4)
                .flat_map(|p| [quantize8(p[0]), quantize8(p[1]), quantize8(p[2])])
                .collect();
            let mut frame = gif::Frame::from_rgb_speed(width as u16, height as u16, &rgb, 10);
            frame.delay = delay_cs;
            enc.write_frame(&frame)?;
        }
    }
    Ok(out)
}

/// Per-pixel max absolute channel difference of two images with the same channel count.
pub fn abs_difference(a: FloatImage<'_>, b: FloatImage<'_>) -> Result<Vec<f32>, ImageError> {
    a.check()?;
    b.check()?;
    if (a.width, a.height, a.channels) != (b.width, b.height, b.channels) {
        return Err(ImageError::SizeMismatch {
            a: (a.width, a.height),
            b: (b.width, b.height),
        });
    }
    Ok(a.data
        .chunks_exact(a.channels)
        .zip(b.data.chunks_exact(b.channels))
        .map(|(p, q)| {
            p.iter()
                .zip(q)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max)
        })
        .collect())
}

/// A heatmap (black -> red -> yellow -> white) of per-pixel differences, `full_scale` mapping
/// to white. Returns 8-bit RGB.
pub fn heatmap_rgb8(diff: &[f32], full_scale: f32) -> Vec<u8> {
    let scale = if full_scale > 0.0 { full_scale } else { 1.0 };
    diff.iter()
        .flat_map(|&d| {
            let t = clamp01(d / scale) * 3.0;
            let r = clamp01(t);
            let g = clamp01(t - 1.0);
            let b = clamp01(t - 2.0);
            [quantize8(r), quantize8(g), quantize8(b)]
        })
        .collect()
}

/// Paths written by [`write_comparison`].
#[derive(Debug, Clone)]
pub struct ComparisonFiles {
    pub actual: PathBuf,
    pub expected: PathBuf,
    pub difference: PathBuf,
}

/// Writes `<case>-actual.png`, `<case>-expected.png` and `<case>-difference.png` under `dir`
/// (created if needed). The difference is a heatmap with `full_scale` as white
/// (e.g. 8/255 so that every visible error stands out).
pub fn write_comparison(
    dir: &Path,
    case: &str,
    actual: FloatImage<'_>,
    expected: FloatImage<'_>,
    full_scale: f32,
) -> Result<ComparisonFiles, ImageError> {
    std::fs::create_dir_all(dir).map_err(|source| ImageError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let files = ComparisonFiles {
        actual: dir.join(format!("{case}-actual.png")),
        expected: dir.join(format!("{case}-expected.png")),
        difference: dir.join(format!("{case}-difference.png")),
    };
    let diff = abs_difference(actual, expected)?;
    // A comparison's files are the latest run's evidence: each run replaces the last.
    let force = Overwrite::Force;
    write_png(&files.actual, actual, BitDepth::Eight, force)?;
    write_png(&files.expected, expected, BitDepth::Eight, force)?;
    write_atomic(
        &files.difference,
        &encode_png_rgb8(
            actual.width,
            actual.height,
            &heatmap_rgb8(&diff, full_scale),
        )?,
        force,
    )?;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantization_follows_semantics_11() {
        assert_eq!(quantize8(0.0), 0);
        assert_eq!(quantize8(1.0), 255);
        assert_eq!(quantize8(0.5), 128); // round(127.5) = 128
        assert_eq!(quantize8(1.5), 255);
        assert_eq!(quantize8(-0.1), 0);
        assert_eq!(quantize8(f32::NAN), 0);
        assert_eq!(quantize16(0.5), 32768);
        assert_eq!(quantize16(1.0), 65535);
        assert_eq!(quantize8(100.0 / 255.0), 100);
    }

    fn decode(bytes: &[u8]) -> (png::OutputInfo, Vec<u8>, bool) {
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = dec.read_info().unwrap();
        let srgb = reader.info().srgb.is_some();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info, buf, srgb)
    }

    #[test]
    fn png_8_and_16_bit_round_trip_with_srgb_chunk() {
        let data = [0.0, 0.25, 0.5, 1.0, 0.1, 0.2, 0.3, 0.4];
        let img = FloatImage {
            width: 2,
            height: 1,
            channels: 4,
            data: &data,
        };
        let (info, buf, srgb) = decode(&encode_png(img, BitDepth::Eight).unwrap());
        assert!(srgb);
        assert_eq!((info.width, info.height), (2, 1));
        assert_eq!(info.color_type, png::ColorType::Rgba);
        let want: Vec<u8> = data.iter().map(|&v| quantize8(v)).collect();
        assert_eq!(buf, want);

        let (info, buf, srgb) = decode(&encode_png(img, BitDepth::Sixteen).unwrap());
        assert!(srgb);
        assert_eq!(info.bit_depth, png::BitDepth::Sixteen);
        let got: Vec<u16> = buf
            .chunks_exact(2)
            .map(|b| u16::from_be_bytes([b[0], b[1]]))
            .collect();
        let want: Vec<u16> = data.iter().map(|&v| quantize16(v)).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn bad_buffers_are_errors() {
        let img = FloatImage {
            width: 2,
            height: 2,
            channels: 3,
            data: &[0.0; 5],
        };
        assert!(matches!(
            encode_png(img, BitDepth::Eight),
            Err(ImageError::Encode(nerf_asset::PngError::BadBuffer {
                got: 5,
                ..
            }))
        ));
        assert!(encode_gif(70000, 1, &[], 4).is_err());
    }

    #[test]
    fn gif_has_every_frame() {
        let frames: Vec<Vec<f32>> = (0..3)
            .map(|i| {
                (0..16)
                    .flat_map(|_| [i as f32 / 2.0, 0.0, 1.0, 1.0])
                    .collect()
            })
            .collect();
        let bytes = encode_gif(4, 4, &frames, 5).unwrap();
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut dec = opts.read_info(std::io::Cursor::new(bytes)).unwrap();
        let mut n = 0;
        while let Some(f) = dec.read_next_frame().unwrap() {
            assert_eq!(f.delay, 5);
            // The red channel follows the frame index within GIF quantization.
            let r = f.buffer[0] as f32 / 255.0;
            assert!((r - n as f32 / 2.0).abs() < 0.02, "frame {n}: red {r}");
            n += 1;
        }
        assert_eq!(n, 3);
    }

    #[test]
    fn comparison_writes_three_files_and_heatmap_marks_differences() {
        let dir = tempfile::tempdir().unwrap();
        let a = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let b = [0.0, 0.0, 0.0, 1.0, 0.0, 1.0];
        let fa = FloatImage {
            width: 2,
            height: 1,
            channels: 3,
            data: &a,
        };
        let fb = FloatImage { data: &b, ..fa };
        let files = write_comparison(dir.path(), "case", fa, fb, 1.0).unwrap();
        for p in [&files.actual, &files.expected, &files.difference] {
            assert!(p.exists(), "{} missing", p.display());
        }
        let (_, heat, _) = decode(&std::fs::read(&files.difference).unwrap());
        assert_eq!(&heat[0..3], &[0, 0, 0]);
        assert_eq!(&heat[3..6], &[255, 255, 255]);
    }

    #[test]
    fn an_existing_image_survives_unless_forced() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("keep.png");
        std::fs::write(&p, b"precious").unwrap();
        let data = [0.25f32; 3];
        let img = FloatImage {
            width: 1,
            height: 1,
            channels: 3,
            data: &data,
        };
        let e = write_png(&p, img, BitDepth::Eight, Overwrite::Never).unwrap_err();
        assert!(e.to_string().contains("keep.png"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"precious");
        write_png(&p, img, BitDepth::Eight, Overwrite::Force).unwrap();
        assert_eq!(&std::fs::read(&p).unwrap()[1..4], b"PNG");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn depth_maps_normalize_to_the_farthest_hit() {
        assert_eq!(depth_to_gray(&[0.0, 1.0, 2.0], 0.0), vec![0.0, 0.5, 1.0]);
        assert_eq!(depth_to_gray(&[1.0], 4.0), vec![0.25]);
    }
}
