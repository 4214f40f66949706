//! Base-colour textures: decoded once to linear RGBA, sampled with the glTF sampler's wrap and
//! magnification filter. Mipmaps are not built: the oracle samples surface points, not pixel
//! footprints, so minification filtering has nothing to act on.

use glam::{Vec2, Vec4};

/// glTF `wrapS` / `wrapT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Clamp,
    Mirror,
}

/// glTF `magFilter`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    Nearest,
    Linear,
}

/// A texture in linear RGBA (sRGB colour channels decoded; alpha kept as stored).
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec4>,
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    pub filter: Filter,
}

/// IEC 61966-2-1 decode of one channel.
#[inline]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// IEC 61966-2-1 encode of one channel (input clamped to [0, 1]).
#[inline]
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

impl Texture {
    /// Decodes encoded image bytes (PNG or JPEG). `name` is for messages.
    pub fn decode(
        name: &str,
        bytes: &[u8],
        wrap_s: Wrap,
        wrap_t: Wrap,
        filter: Filter,
    ) -> Result<Texture, String> {
        let img = image::load_from_memory(bytes).map_err(|e| format!("cannot decode: {e}"))?;
        let rgba = img.to_rgba32f();
        let (width, height) = rgba.dimensions();
        if width == 0 || height == 0 {
            return Err("the image is empty".into());
        }
        let texels = rgba
            .pixels()
            .map(|p| {
                Vec4::new(
                    srgb_to_linear(p[0]),
                    srgb_to_linear(p[1]),
                    srgb_to_linear(p[2]),
                    p[3],
                )
            })
            .collect();
        Ok(Texture {
            name: name.to_string(),
            width,
            height,
            texels,
            wrap_s,
            wrap_t,
            filter,
        })
    }

    /// Samples at glTF texture coordinates (`(0, 0)` the top-left corner of the image; texel
    /// centres at `(i + 0.5) / width`).
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        match self.filter {
            Filter::Nearest => self.texel(x.round() as i64, y.round() as i64),
            Filter::Linear => {
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = (x - x0, y - y0);
                let (i, j) = (x0 as i64, y0 as i64);
                let top = self.texel(i, j).lerp(self.texel(i + 1, j), fx);
                let bottom = self.texel(i, j + 1).lerp(self.texel(i + 1, j + 1), fx);
                top.lerp(bottom, fy)
            }
        }
    }

    fn texel(&self, i: i64, j: i64) -> Vec4 {
        let x = wrap(i, self.width as i64, self.wrap_s);
        let y = wrap(j, self.height as i64, self.wrap_t);
        self.texels[(y * self.width as i64 + x) as usize]
    }
}

fn wrap(i: i64, n: i64, mode: Wrap) -> i64 {
    match mode {
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Mirror => {
            let m = i.rem_euclid(2 * n);
            if m < n {
                m
            } else {
                2 * n - 1 - m
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex(wrap: Wrap, filter: Filter) -> Texture {
        Texture {
            name: "t".into(),
            width: 2,
            height: 1,
            texels: vec![Vec4::ZERO, Vec4::ONE],
            wrap_s: wrap,
            wrap_t: wrap,
            filter,
        }
    }

    #[test]
    fn wrap_modes_and_filters() {
        let t = tex(Wrap::Repeat, Filter::Nearest);
        assert_eq!(t.sample(Vec2::new(0.25, 0.5)), Vec4::ZERO);
        assert_eq!(t.sample(Vec2::new(0.75, 0.5)), Vec4::ONE);
        assert_eq!(t.sample(Vec2::new(1.25, 0.5)), Vec4::ZERO);
        let t = tex(Wrap::Clamp, Filter::Nearest);
        assert_eq!(t.sample(Vec2::new(1.25, 0.5)), Vec4::ONE);
        let t = tex(Wrap::Mirror, Filter::Nearest);
        assert_eq!(t.sample(Vec2::new(1.25, 0.5)), Vec4::ONE);
        assert_eq!(t.sample(Vec2::new(1.75, 0.5)), Vec4::ZERO);
        // Linear: halfway between the two texel centres.
        let t = tex(Wrap::Clamp, Filter::Linear);
        assert!((t.sample(Vec2::new(0.5, 0.5)).x - 0.5).abs() < 1e-6);
        // Repeat blends the last texel with the first across the seam.
        let t = tex(Wrap::Repeat, Filter::Linear);
        assert!((t.sample(Vec2::new(1.0, 0.5)).x - 0.5).abs() < 1e-6);
    }

    #[test]
    fn srgb_round_trips() {
        for i in 0..=255 {
            let c = i as f32 / 255.0;
            assert!((linear_to_srgb(srgb_to_linear(c)) - c).abs() < 1e-5);
        }
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
    }
}
