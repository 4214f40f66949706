//! What another host of nerf.wgsl needs to drive it exactly as this crate does: the WGSL
//! source, the byte layout of the two uniform structs, the enum codes of the conventions and
//! the renderer's constants. `cargo xtask web` writes them into `web/gen/` for the browser
//! page (a JavaScript WebGPU host: Rust cannot target wasm on this project's machines), so
//! the page never restates a layout by hand.

use std::mem::{offset_of, size_of};

use nerf_asset_core::{
    ColorMode, Conventions, DirEncoding, FeatureActivation, GridAlign, GridMode, GridOrder, Warp,
};

use crate::layout::{self, JobParams, ModelParams};

/// The WGSL modules, `(file name, source)`, with the Rust-side constants
/// ([`layout::wgsl_constants`]) substituted. `{{MAXW}}` is to be replaced by a width bucket.
pub fn shader_sources() -> Vec<(&'static str, String)> {
    vec![(
        "nerf.wgsl",
        crate::pipelines::SOURCE.replace("{{CONSTANTS}}", &layout::wgsl_constants()),
    )]
}

/// The scalar type of one uniform field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    U32,
    F32,
    Vec4U32,
    Vec4F32,
}

impl FieldType {
    pub fn name(self) -> &'static str {
        match self {
            FieldType::U32 => "u32",
            FieldType::F32 => "f32",
            FieldType::Vec4U32 => "vec4<u32>",
            FieldType::Vec4F32 => "vec4<f32>",
        }
    }

    pub fn size(self) -> usize {
        match self {
            FieldType::U32 | FieldType::F32 => 4,
            FieldType::Vec4U32 | FieldType::Vec4F32 => 16,
        }
    }
}

/// One field of a uniform struct: name (as in WGSL and layout.rs), byte offset, type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub offset: usize,
    pub ty: FieldType,
}

/// One uniform struct: its WGSL name, size in bytes and fields in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Struct {
    pub wgsl: &'static str,
    pub size: usize,
    pub fields: Vec<Field>,
}

macro_rules! fields {
    ($t:ty; $($name:ident: $ty:ident),* $(,)?) => {
        vec![$(Field { name: stringify!($name), offset: offset_of!($t, $name), ty: FieldType::$ty }),*]
    };
}

/// `struct Params` (per model), from [`ModelParams`].
pub fn model_params() -> Struct {
    Struct {
        wgsl: "Params",
        size: size_of::<ModelParams>(),
        fields: fields!(ModelParams;
            levels: U32, table_size: U32, features: U32, table_pow2: U32, grid_mode: U32,
            warp: U32, feature_act: U32, dir_enc: U32, dir_pi: U32, color_mode: U32,
            grid_order: U32, grid_align: U32, n_spatial: U32, n_vdep: U32, n_feat: U32,
            freqs: U32, split: U32, q_tau: U32, spatial_out: U32, vdep_out: U32,
            dens_shape: Vec4U32, dist_shape: Vec4U32, bbox_min: Vec4F32, bbox_max: Vec4F32,
            scal: Vec4F32, blocks: Vec4U32,
        ),
    }
}

/// `struct Job` (per dispatch), from [`JobParams`].
pub fn job_params() -> Struct {
    Struct {
        wgsl: "Job",
        size: size_of::<JobParams>(),
        fields: fields!(JobParams;
            count: U32, offset: U32, level: U32, flags: U32, width: U32, height: U32,
            spp_side: U32, aux: U32, shape: Vec4U32, eye: Vec4F32, forward: Vec4F32,
            right: Vec4F32, up: Vec4F32, background: Vec4F32, tone: Vec4F32,
        ),
    }
}

/// One convention field's codes: (`Params` field, `Conventions` field, each variant's
/// conventions with the code stored for it).
pub type EnumCodes = (&'static str, &'static str, Vec<(Conventions, u32)>);

/// For each `Params` field that encodes a convention: the conventions with each variant of
/// it (others at their defaults) and the code [`ModelParams`] stores for it. The caller
/// names the variants through the conventions' own serialization.
pub fn enum_codes() -> Vec<EnumCodes> {
    let d = Conventions::default;
    let each = |field: &str, set: &dyn Fn(&mut Conventions, usize) -> bool| {
        let mut out = Vec::new();
        for i in 0.. {
            let mut c = d();
            if !set(&mut c, i) {
                break;
            }
            let code = layout::ConventionWords::new(&c).get(field);
            out.push((c, code.expect("a convention field of Params")));
        }
        out
    };
    vec![
        (
            "grid_mode",
            "grid_mode",
            each("grid_mode", &|c, i| {
                c.grid_mode = match i {
                    0 => GridMode::UniformHash,
                    1 => GridMode::Tcnn,
                    _ => return false,
                };
                true
            }),
        ),
        (
            "warp",
            "warp",
            each("warp", &|c, i| {
                c.warp = match i {
                    0 => Warp::Bound,
                    1 => Warp::Bbox,
                    _ => return false,
                };
                true
            }),
        ),
        (
            "feature_act",
            "feature_activation",
            each("feature_act", &|c, i| {
                c.feature_activation = match i {
                    0 => FeatureActivation::None,
                    1 => FeatureActivation::Sigmoid,
                    _ => return false,
                };
                true
            }),
        ),
        (
            "dir_enc",
            "dir_encoding",
            each("dir_enc", &|c, i| {
                c.dir_encoding = match i {
                    0 => DirEncoding::Sin3cos3,
                    1 => DirEncoding::Interleaved,
                    _ => return false,
                };
                true
            }),
        ),
        (
            "dir_pi",
            "dir_pi",
            each("dir_pi", &|c, i| {
                c.dir_pi = match i {
                    0 => false,
                    1 => true,
                    _ => return false,
                };
                true
            }),
        ),
        (
            "color_mode",
            "color_mode",
            each("color_mode", &|c, i| {
                c.color_mode = match i {
                    0 => ColorMode::Additive,
                    1 => ColorMode::LogitSum,
                    2 => ColorMode::Deferred,
                    _ => return false,
                };
                true
            }),
        ),
        (
            "grid_order",
            "grid_order",
            each("grid_order", &|c, i| {
                c.grid_order = match i {
                    0 => GridOrder::C,
                    1 => GridOrder::F,
                    _ => return false,
                };
                true
            }),
        ),
        (
            "grid_align",
            "grid_align",
            each("grid_align", &|c, i| {
                c.grid_align = match i {
                    0 => GridAlign::Node,
                    1 => GridAlign::Cell,
                    _ => return false,
                };
                true
            }),
        ),
    ]
}

/// The renderer's and the dispatcher's constants, `(name, value)`.
pub fn constants() -> Vec<(&'static str, u64)> {
    use crate::render;
    let buckets = crate::pipelines::WIDTH_BUCKETS;
    let mut out = vec![
        ("WORKGROUP", crate::dispatch::WORKGROUP as u64),
        ("STEPS_PER_SLOT", render::STEPS_PER_SLOT as u64),
        ("CPU_ROUND_BUDGET", render::CPU_ROUND_BUDGET as u64),
        ("GPU_ROUND_BUDGET", render::GPU_ROUND_BUDGET as u64),
        ("MAX_BATCH", render::MAX_BATCH as u64),
        ("STATE_WORDS", render::STATE_WORDS as u64),
        ("MAX_RAYS_PER_TILE", render::MAX_RAYS_PER_TILE as u64),
    ];
    for (i, b) in buckets.iter().enumerate() {
        out.push((
            [
                "WIDTH_BUCKET_0",
                "WIDTH_BUCKET_1",
                "WIDTH_BUCKET_2",
                "WIDTH_BUCKET_3",
            ][i],
            *b as u64,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_tile_each_struct_without_gaps() {
        for s in [model_params(), job_params()] {
            let mut at = 0;
            for f in &s.fields {
                assert_eq!(
                    f.offset, at,
                    "{}.{} is not where the previous field ends",
                    s.wgsl, f.name
                );
                assert_eq!(
                    f.offset % f.ty.size().min(16),
                    0,
                    "{}.{} misaligned",
                    s.wgsl,
                    f.name
                );
                at += f.ty.size();
            }
            assert_eq!(at, s.size, "{} fields do not cover the struct", s.wgsl);
        }
    }

    #[test]
    fn enum_codes_are_distinct_and_start_at_zero() {
        for (field, _, codes) in enum_codes() {
            let mut seen: Vec<u32> = codes.iter().map(|c| c.1).collect();
            seen.sort();
            assert_eq!(seen, (0..codes.len() as u32).collect::<Vec<_>>(), "{field}");
            assert_eq!(
                codes[0].0,
                Conventions::default(),
                "{field}: code 0 is the default"
            );
        }
    }

    #[test]
    fn the_shader_declares_every_field_in_order() {
        let src = crate::pipelines::SOURCE;
        for s in [model_params(), job_params()] {
            let start = src
                .find(&format!("struct {} {{", s.wgsl))
                .expect("struct in nerf.wgsl");
            let body = &src[start..start + src[start..].find('}').unwrap()];
            let names: Vec<&str> = body
                .lines()
                .skip(1)
                .filter_map(|l| l.trim().split(':').next())
                .filter(|n| !n.is_empty() && !n.starts_with("//"))
                .collect();
            let ours: Vec<&str> = s.fields.iter().map(|f| f.name).collect();
            assert_eq!(names, ours, "struct {} in nerf.wgsl vs layout.rs", s.wgsl);
        }
    }
}
