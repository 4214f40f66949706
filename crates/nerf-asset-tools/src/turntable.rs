//! Turntables: frames orbiting an asset's azimuth range, written as an animated GIF, an MP4
//! (through an installed ffmpeg) or numbered PNGs. The CLI's `render --turntable` and
//! Python's `Asset.turntable` make them the same way: [`Turntable`] says what is written
//! where, [`azimuths`] which frames, [`frame_request`] how each frame is asked of the engine,
//! and [`write`] does all of it on a scene.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use nerf_asset::{Control, FrameRequest, Image, PngCompression, Scene};

use crate::images::{self, BitDepth, FloatImage};
use crate::ToolsError;

/// What a turntable is written as, by its output's name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.gif`: one animated GIF, looping.
    Gif,
    /// `.mp4`: H.264 through an installed ffmpeg.
    Mp4,
    /// A numbered pattern like `frames_%04d.png`: one PNG per frame.
    Frames,
}

impl Format {
    /// The format `out` names, or `None` when it is none of `.gif`, `.mp4` or a numbered
    /// `.png` pattern.
    pub fn of(out: &Path) -> Option<Format> {
        let ext = out.extension()?.to_str()?.to_ascii_lowercase();
        let pattern = out.to_string_lossy().contains('%');
        match (ext.as_str(), pattern) {
            ("gif", false) => Some(Format::Gif),
            ("mp4", false) => Some(Format::Mp4),
            ("png", true) => Some(Format::Frames),
            _ => None,
        }
    }
}

/// The message when [`Format::of`] refuses a name.
pub const FORMATS: &str =
    "a turntable is written as .gif, .mp4 or a numbered pattern like frames_%04d.png";

/// Turntable azimuths over the asset's range: a full circle without repeating the first
/// frame when the range spans 360 degrees, else both ends included.
pub fn azimuths(range: [f32; 2], n: u32) -> Vec<f32> {
    let [lo, hi] = range;
    let span = hi - lo;
    (0..n)
        .map(|i| {
            if span >= 360.0 || n == 1 {
                lo + span.min(360.0) * i as f32 / n as f32
            } else {
                lo + span * i as f32 / (n - 1) as f32
            }
        })
        .collect()
}

/// `request` at azimuth `azim`: the turntable sweeps the range itself, so its azimuths are
/// never clamped.
pub fn frame_request(request: &FrameRequest, azim: f32) -> FrameRequest {
    let mut r = request.clone();
    r.camera.azim = Some(azim);
    r.camera.unclamped = true;
    r
}

/// Frame `i`'s path from a printf-style pattern (`frames_%04d.png`, `f%d.png`), or `None`
/// when the pattern has no `%d` / `%0Nd`.
pub fn frame_path(pattern: &Path, i: usize) -> Option<PathBuf> {
    let s = pattern.to_str()?;
    let start = s.find('%')?;
    let rest = &s[start + 1..];
    let end = rest.find('d')?;
    let width: usize = if end == 0 {
        0
    } else {
        rest[..end].parse().ok()?
    };
    Some(PathBuf::from(format!(
        "{}{:0width$}{}",
        &s[..start],
        i,
        &rest[end + 1..],
        width = width
    )))
}

/// The GIF frame delay for `fps` frames per second, in hundredths of a second (at least 1).
pub fn gif_delay(fps: u32) -> u16 {
    (100 / fps.max(1)).max(1) as u16
}

/// One turntable frame as PNG: RGB (or RGBA with `alpha`) at `depth`.
pub fn encode_frame(
    image: &Image,
    alpha: bool,
    depth: BitDepth,
    level: PngCompression,
) -> Result<Vec<u8>, ToolsError> {
    let rgb;
    let (channels, data) = if alpha {
        (4, &image.rgba[..])
    } else {
        rgb = images::rgba_to_rgb(&image.rgba);
        (3, &rgb[..])
    };
    Ok(nerf_asset::encode_png_with(
        FloatImage {
            width: image.width,
            height: image.height,
            channels,
            data,
        },
        depth,
        level,
    )
    .map_err(nerf_asset::Error::from)?)
}

/// Whether ffmpeg runs; the error says how to get it or what to write instead.
pub fn ensure_ffmpeg() -> Result<(), String> {
    match Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
    {
        Ok(s) if s.success() => Ok(()),
        _ => Err("writing .mp4 needs ffmpeg on PATH, which was not found (install it, e.g. apt-get install ffmpeg, or write .gif / frames_%04d.png)".into()),
    }
}

/// Frames piped as raw RGB into ffmpeg, which writes `path` (a temporary file the caller
/// publishes once [`Mp4Writer::finish`] succeeded). Dropped before `finish` (an error,
/// Ctrl-C), it stops ffmpeg.
pub struct Mp4Writer {
    child: Child,
    path: PathBuf,
    finished: bool,
}

impl Drop for Mp4Writer {
    fn drop(&mut self) {
        if !self.finished {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

impl Mp4Writer {
    pub fn start(path: &Path, width: u32, height: u32, fps: u32) -> Result<Mp4Writer, String> {
        let child = Command::new("ffmpeg")
            .args([
                "-hide_banner",
                "-loglevel",
                "error",
                "-y",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
            ])
            .args([
                "-s",
                &format!("{width}x{height}"),
                "-r",
                &fps.to_string(),
                "-i",
                "-",
            ])
            // yuv420p needs even sizes: pad by one pixel when odd.
            .args([
                "-vf",
                "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                "-pix_fmt",
                "yuv420p",
                "-c:v",
                "libx264",
                "-f",
                "mp4",
            ])
            .arg(path)
            .stdin(Stdio::piped())
            .spawn()
            .map_err(|e| format!("could not start ffmpeg: {e}"))?;
        Ok(Mp4Writer {
            child,
            path: path.to_path_buf(),
            finished: false,
        })
    }

    pub fn push(&mut self, rgba: &[f32]) -> Result<(), String> {
        let rgb: Vec<u8> = rgba
            .chunks_exact(4)
            .flat_map(|p| {
                [
                    images::quantize8(p[0]),
                    images::quantize8(p[1]),
                    images::quantize8(p[2]),
                ]
            })
            .collect();
        let stdin = self.child.stdin.as_mut().ok_or("ffmpeg stdin closed")?;
        stdin
            .write_all(&rgb)
            .map_err(|e| format!("ffmpeg stopped accepting frames: {e}"))
    }

    /// Waits for ffmpeg to write the file.
    pub fn finish(mut self) -> Result<(), String> {
        drop(self.child.stdin.take());
        let status = self
            .child
            .wait()
            .map_err(|e| format!("waiting for ffmpeg: {e}"))?;
        self.finished = true;
        if !status.success() {
            return Err(format!("{}: ffmpeg failed ({status})", self.path.display()));
        }
        Ok(())
    }
}

/// A turntable to write: `frames` frames at `fps` into `out` (its [`Format`] by name).
#[derive(Debug, Clone)]
pub struct Turntable {
    pub out: PathBuf,
    pub format: Format,
    pub frames: u32,
    pub fps: u32,
    /// Replace existing outputs (otherwise an existing one is an error and stays).
    pub force: bool,
}

impl Turntable {
    /// Checks the name and counts (at least one frame, at least 1 fps).
    pub fn new(out: &Path, frames: u32, fps: u32, force: bool) -> Result<Turntable, ToolsError> {
        let bad = |expected| ToolsError::UnsupportedFormat {
            path: out.display().to_string(),
            expected,
        };
        let format = Format::of(out).ok_or_else(|| bad(".gif, .mp4 or frames_%04d.png"))?;
        if frames == 0 || fps == 0 {
            return Err(ToolsError::Input {
                path: out.display().to_string(),
                location: if frames == 0 { "frames" } else { "fps" }.into(),
                message: "must be at least 1".into(),
            });
        }
        Ok(Turntable {
            out: out.to_path_buf(),
            format,
            frames,
            fps,
            force,
        })
    }

    /// Every file this turntable writes (numbered frames: one per frame).
    pub fn outputs(&self) -> Vec<PathBuf> {
        match self.format {
            Format::Frames => (0..self.frames as usize)
                .filter_map(|i| frame_path(&self.out, i))
                .collect(),
            _ => vec![self.out.clone()],
        }
    }
}

/// Renders `turntable` on `scene` (each frame `request` at one of [`azimuths`] of `asset`'s
/// range, resolved against `asset`'s settings; `control` for every frame) and
/// writes it. Everything is published at the end or not at all: a cancelled or failed
/// turntable leaves no file, and without `force` an existing output is an error before
/// any rendering. Returns the frames' images' total render statistics.
pub fn write(
    scene: &mut Scene,
    asset: &nerf_asset::Asset,
    request: &FrameRequest,
    turntable: &Turntable,
    control: &Control,
) -> Result<nerf_asset::RenderStats, ToolsError> {
    let outputs = turntable.outputs();
    if !turntable.force {
        if let Some(o) = outputs.iter().find(|o| o.exists()) {
            return Err(ToolsError::io(
                o,
                std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "exists (pass force to replace it)",
                ),
            ));
        }
    }
    let fail = |m: String| ToolsError::io(&turntable.out, std::io::Error::other(m));
    let dir = match turntable.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let temp = |target: &Path| {
        tempfile::Builder::new()
            .prefix(".nerf-asset-")
            .suffix(".tmp")
            .tempfile_in(&dir)
            .map_err(|e| ToolsError::io(target, e))
    };
    let mut stats = nerf_asset::RenderStats::default();
    let mut gif = Vec::new();
    let mut staged = Vec::new();
    let mut mp4 = None;
    let mp4_tmp = match turntable.format {
        Format::Mp4 => {
            ensure_ffmpeg().map_err(fail)?;
            Some(temp(&turntable.out)?)
        }
        _ => None,
    };
    let range = asset.camera_azim_minmax();
    for (i, azim) in azimuths(range, turntable.frames).into_iter().enumerate() {
        let frame = frame_request(request, azim).resolve(asset)?;
        let image = scene.render(&frame.camera, &frame.options, control)?;
        stats.add(&image.stats);
        match turntable.format {
            Format::Gif => gif.push(image.rgba),
            Format::Frames => {
                let png = encode_frame(&image, false, BitDepth::Eight, PngCompression::Fast)?;
                let path = &outputs[i];
                let mut tmp = temp(path)?;
                tmp.write_all(&png).map_err(|e| ToolsError::io(path, e))?;
                staged.push((path.clone(), tmp));
            }
            Format::Mp4 => {
                let enc = match &mut mp4 {
                    Some(e) => e,
                    None => mp4.insert(
                        Mp4Writer::start(
                            mp4_tmp.as_ref().map(|t| t.path()).unwrap_or(&turntable.out),
                            image.width,
                            image.height,
                            turntable.fps,
                        )
                        .map_err(fail)?,
                    ),
                };
                enc.push(&image.rgba).map_err(fail)?;
            }
        }
    }
    match turntable.format {
        Format::Gif => {
            let (w, h) = (request.camera.width, request.camera.height);
            let bytes = images::encode_gif(w, h, &gif, gif_delay(turntable.fps))
                .map_err(|e| fail(e.to_string()))?;
            let mut tmp = temp(&turntable.out)?;
            tmp.write_all(&bytes)
                .map_err(|e| ToolsError::io(&turntable.out, e))?;
            staged.push((turntable.out.clone(), tmp));
        }
        Format::Mp4 => {
            if let Some(enc) = mp4 {
                enc.finish().map_err(fail)?;
            }
            if let Some(tmp) = mp4_tmp {
                // ffmpeg wrote the file by name; reopen it so it is published like the rest.
                staged.push((turntable.out.clone(), tmp));
            }
        }
        Format::Frames => {}
    }
    for (path, tmp) in staged {
        publish(tmp, &path, turntable.force)?;
    }
    Ok(stats)
}

/// fsyncs `tmp`, gives it the usual permissions and moves it onto `path` (no-clobber
/// unless `force`).
fn publish(tmp: tempfile::NamedTempFile, path: &Path, force: bool) -> Result<(), ToolsError> {
    let io = |e| ToolsError::io(path, e);
    tmp.as_file().sync_all().map_err(io)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(io)?;
    }
    if force {
        tmp.persist(path).map_err(|e| io(e.error))?;
    } else {
        tmp.persist_noclobber(path).map_err(|e| io(e.error))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turntable_covers_the_range() {
        assert_eq!(azimuths([0.0, 360.0], 4), vec![0.0, 90.0, 180.0, 270.0]);
        assert_eq!(azimuths([10.0, 50.0], 3), vec![10.0, 30.0, 50.0]);
        assert_eq!(azimuths([10.0, 50.0], 1), vec![10.0]);
    }

    #[test]
    fn formats_and_frame_paths_by_name() {
        assert_eq!(Format::of(Path::new("a.GIF")), Some(Format::Gif));
        assert_eq!(Format::of(Path::new("a.mp4")), Some(Format::Mp4));
        assert_eq!(Format::of(Path::new("f_%03d.png")), Some(Format::Frames));
        assert_eq!(Format::of(Path::new("a.png")), None);
        assert_eq!(Format::of(Path::new("a")), None);
        assert_eq!(
            frame_path(Path::new("out/frames_%04d.png"), 7).unwrap(),
            PathBuf::from("out/frames_0007.png")
        );
        assert_eq!(
            frame_path(Path::new("f%d.png"), 12).unwrap(),
            PathBuf::from("f12.png")
        );
        assert!(frame_path(Path::new("plain.png"), 1).is_none());
        assert_eq!(gif_delay(24), 4);
        assert_eq!(gif_delay(1000), 1);
    }
}
