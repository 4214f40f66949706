//! `--script FILE.json`: a list of events run against the real window, then exit.
//!
//! ```json
//! [{"drag": [40, 0]}, {"scroll": 2}, {"key": "r"}, {"set": {"exposure": 1.0}},
//!  {"wait": "converged"}, {"capture": "out.png"}, {"capture_window": "window.png"}]
//! ```
//! Paths are relative to the script's folder.

use std::path::{Path, PathBuf};

use nerf_asset::{CameraRequest, CoreError, FrameRequest};
use serde::Deserialize;

use crate::ViewError;

/// One scripted event.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Event {
    /// A left-drag by (dx, dy) pixels (orbit).
    Drag([f32; 2]),
    /// A middle-drag by (dx, dy) pixels (pan).
    Pan([f32; 2]),
    /// Wheel steps, positive closer.
    Scroll(f32),
    /// A key: `r`, `s`, `f`, `q` or `escape`.
    Key(String),
    /// Panel values by name (see [`Settings`]).
    Set(Settings),
    /// Wait until `converged` (the view refined to the chosen spp) or `reload` (the file
    /// changed on disk and was reloaded, or failed to).
    Wait(Wait),
    /// Write the 3D view (converged first) as a PNG, as `render` writes it.
    Capture(PathBuf),
    /// Write the window as presented (converged first, the panel included) as a PNG: what
    /// the user sees, read back from the surface.
    CaptureWindow(PathBuf),
    /// Open a file as if it were dropped on the window.
    Drop(PathBuf),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wait {
    Converged,
    Reload,
}

/// The panel's values a script can set; absent ones stay as they are.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    pub exposure: Option<f32>,
    pub gamma: Option<f32>,
    pub color_temperature: Option<f32>,
    pub background: Option<[f32; 3]>,
    pub fov: Option<f32>,
    pub skips: Option<bool>,
    pub spp: Option<u32>,
    /// `cpu` or `wgpu`.
    pub backend: Option<String>,
    /// glTF node index of the extension node to show.
    pub node: Option<usize>,
    pub dist: Option<f32>,
    pub elev: Option<f32>,
    pub azim: Option<f32>,
    pub lookat: Option<[f32; 3]>,
    pub wireframe: Option<bool>,
}

/// A parsed script, paths resolved against its folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    pub events: Vec<Event>,
}

impl Script {
    pub fn read(path: &Path) -> Result<Script, ViewError> {
        let text = std::fs::read_to_string(path).map_err(|e| ViewError::Script {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let dir = path.parent().unwrap_or(Path::new(""));
        Script::parse(&text, dir).map_err(|message| ViewError::Script {
            path: path.to_path_buf(),
            message,
        })
    }

    /// Parses `text`; relative paths are taken from `dir`.
    pub fn parse(text: &str, dir: &Path) -> Result<Script, String> {
        let mut events: Vec<Event> = serde_json::from_str(text).map_err(|e| e.to_string())?;
        for (i, e) in events.iter_mut().enumerate() {
            match e {
                Event::Capture(p) | Event::CaptureWindow(p) | Event::Drop(p) => *p = dir.join(&*p),
                Event::Key(k) if crate::keys::Key::parse(k).is_none() => {
                    return Err(format!("[{i}].key: {k:?} is not one of r, s, f, q, escape"));
                }
                Event::Set(s) => s.check().map_err(|m| format!("[{i}].set.{m}"))?,
                _ => {}
            }
        }
        Ok(Script { events })
    }
}

impl Settings {
    /// The ranges `render`'s flags accept: the engine's own frame check
    /// ([`FrameRequest::check`]), so a script refuses exactly what `render` refuses.
    fn check(&self) -> Result<(), String> {
        let request = FrameRequest {
            camera: CameraRequest {
                dist: self.dist,
                elev: self.elev,
                azim: self.azim,
                lookat: self.lookat,
                fov_deg: self.fov,
                // The window's size is not the script's to set.
                width: 1,
                height: 1,
                unclamped: false,
            },
            background: self.background,
            exposure: self.exposure,
            gamma: self.gamma,
            color_temperature: self.color_temperature,
            spp: self.spp,
            no_skip: false,
            depth: false,
        };
        request.check().map_err(|e| match e {
            nerf_asset::Error::Core(CoreError::Option { option, message }) => {
                format!("{option}: {message}")
            }
            other => other.to_string(),
        })?;
        if let Some(b) = &self.backend {
            if b != "cpu" && b != "wgpu" {
                return Err(format!("backend: {b:?} is not cpu or wgpu"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_event_and_resolves_paths() {
        let text = r#"[{"drag": [3, -4]}, {"pan": [1, 2]}, {"scroll": -1.5}, {"key": "r"},
            {"set": {"exposure": 1.0, "spp": 4, "backend": "wgpu"}}, {"wait": "converged"},
            {"wait": "reload"}, {"capture": "a.png"}, {"drop": "/abs/b.gltf"},
            {"capture_window": "w.png"}]"#;
        let s = Script::parse(text, Path::new("/tmp/x")).unwrap();
        assert_eq!(s.events.len(), 10);
        assert_eq!(s.events[9], Event::CaptureWindow("/tmp/x/w.png".into()));
        assert_eq!(s.events[0], Event::Drag([3.0, -4.0]));
        assert_eq!(s.events[7], Event::Capture("/tmp/x/a.png".into()));
        assert_eq!(s.events[8], Event::Drop("/abs/b.gltf".into()));
        match &s.events[4] {
            Event::Set(set) => assert_eq!((set.exposure, set.spp), (Some(1.0), Some(4))),
            e => panic!("{e:?}"),
        }
    }

    #[test]
    fn bad_events_name_the_index_and_field() {
        let dir = Path::new(".");
        let e = Script::parse(r#"[{"key": "r"}, {"key": "x"}]"#, dir).unwrap_err();
        assert!(e.starts_with("[1].key"), "{e}");
        let e = Script::parse(r#"[{"set": {"spp": 3}}]"#, dir).unwrap_err();
        assert!(e.starts_with("[0].set.spp"), "{e}");
        let e = Script::parse(r#"[{"set": {"fov": 180}}]"#, dir).unwrap_err();
        assert!(e.starts_with("[0].set.fov: must be in (0, 180)"), "{e}");
        let e = Script::parse(r#"[{"set": {"background": [0, 2, 0]}}]"#, dir).unwrap_err();
        assert!(e.starts_with("[0].set.background"), "{e}");
        let e = Script::parse(r#"[{"set": {"lookat": [0, 1e39, 0]}}]"#, dir).unwrap_err();
        assert!(e.starts_with("[0].set.lookat"), "{e}");
        let e = Script::parse(r#"[{"set": {"backend": "auto"}}]"#, dir).unwrap_err();
        assert!(e.starts_with("[0].set.backend"), "{e}");
        let e = Script::parse(r#"[{"set": {"exposre": 1}}]"#, dir).unwrap_err();
        assert!(e.contains("exposre"), "{e}");
        let e = Script::parse(r#"[{"wait": "forever"}]"#, dir).unwrap_err();
        assert!(e.contains("forever"), "{e}");
    }
}
