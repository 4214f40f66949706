//! The viewer's keys, shared by the window and scripts.

/// A key the viewer acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// R: back to the asset's camera.
    Reset,
    /// S: write a screenshot PNG of the 3D view.
    Screenshot,
    /// F: the frame-time overlay.
    Overlay,
    /// Esc or Q: quit.
    Quit,
}

impl Key {
    /// A key by its name in a script (`r`, `s`, `f`, `q`, `escape`) or its character.
    pub fn parse(name: &str) -> Option<Key> {
        match name.to_ascii_lowercase().as_str() {
            "r" => Some(Key::Reset),
            "s" => Some(Key::Screenshot),
            "f" => Some(Key::Overlay),
            "q" | "escape" | "esc" => Some(Key::Quit),
            _ => None,
        }
    }
}
