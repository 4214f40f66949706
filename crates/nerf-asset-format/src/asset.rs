//! The typed `ADOBE_nerf_asset` extension object: every field of FORMAT-SPEC.txt.
//!
//! Optional keys are `Option`s so that a writer can reproduce exactly the key set it read;
//! the accessors (`camera_dist()`, ...) apply the spec's defaults.

use half::f16;
use serde_json::{Map, Value};

/// The extension's name, as it appears in `extensionsUsed` / `extensionsRequired`.
pub const EXTENSION_NAME: &str = "ADOBE_nerf_asset";

/// One MLP layer as stored: the packed weight array (see [`crate::mlp`]) and the bias.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Weights in stored (packed 4x4 block) order, length `n_in * n_out`.
    pub weight: Vec<f32>,
    /// The `*_weight_shape` array exactly as the file wrote it (`[768]` or `[32, 24]`).
    pub weight_shape: Vec<u64>,
    /// Bias, length `n_out`.
    pub bias: Vec<f32>,
    /// The `*_bias_shape` array exactly as the file wrote it.
    pub bias_shape: Vec<u64>,
}

impl Layer {
    /// A layer whose `*_shape` arrays are the flat lengths (`[n_in * n_out]`, `[n_out]`),
    /// as the reference exporter writes them.
    pub fn new(weight: Vec<f32>, bias: Vec<f32>) -> Self {
        Layer {
            weight_shape: vec![weight.len() as u64],
            bias_shape: vec![bias.len() as u64],
            weight,
            bias,
        }
    }
    /// Number of outputs: the bias length (SEMANTICS.md section 3).
    pub fn n_out(&self) -> usize {
        self.bias.len()
    }
    /// Number of inputs: weight length / n_out (0 when the bias is empty).
    pub fn n_in(&self) -> usize {
        self.weight.len().checked_div(self.bias.len()).unwrap_or(0)
    }
}

/// The multiresolution hash grid: `L x T x F` f16 values, level-major, then entry, then feature.
#[derive(Debug, Clone, PartialEq)]
pub struct HashGrid {
    /// `[L, T, F]` as stored in `hash_grid_shape`.
    pub shape: [usize; 3],
    /// `hash_grid_res`, one resolution per level.
    pub res: Vec<u32>,
    /// `table[(l * T + t) * F + f]`.
    pub table: Vec<f16>,
}

impl HashGrid {
    pub fn levels(&self) -> usize {
        self.shape[0]
    }
    pub fn table_size(&self) -> usize {
        self.shape[1]
    }
    pub fn features(&self) -> usize {
        self.shape[2]
    }
}

/// A u8 grid (density or distance) with its scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// `[Nx, Ny, Nz]`; element order is a [convention] (`grid_order`), C order by default.
    pub shape: [usize; 3],
    pub data: Vec<u8>,
    /// `density_max` / `distance_max`.
    pub max: f32,
}

/// The optional coarse mesh: f16 vertices (N x 3) and i32 faces (M x 3), asset frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub verts: Vec<f16>,
    pub faces: Vec<i32>,
}

impl Mesh {
    pub fn is_empty(&self) -> bool {
        self.verts.is_empty() && self.faces.is_empty()
    }
    pub fn vertex_count(&self) -> usize {
        self.verts.len() / 3
    }
    pub fn face_count(&self) -> usize {
        self.faces.len() / 3
    }
}

/// Every optional key of the spec. `None` = the key was absent; accessors on [`Asset`] apply defaults.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Optional {
    pub model_type: Option<String>,
    pub version: Option<String>,
    pub bbox_min_xzy: Option<[f32; 3]>,
    pub bbox_max_xzy: Option<[f32; 3]>,
    pub camera_dist_minmax: Option<[f32; 2]>,
    pub camera_dist: Option<f32>,
    pub camera_elev_minmax: Option<[f32; 2]>,
    pub camera_elev: Option<f32>,
    pub camera_azim_minmax: Option<[f32; 2]>,
    pub camera_azim: Option<f32>,
    pub camera_lookat_xyz: Option<[f32; 3]>,
    pub background_color: Option<[f32; 3]>,
    pub exposure: Option<f32>,
    pub gamma: Option<f32>,
    pub color_temperature: Option<f32>,
    pub split_diffuse_vdep: Option<bool>,
    pub warp_bound: Option<f32>,
    pub spatial_mlp_layer_num: Option<u32>,
    pub vdep_mlp_layer_num: Option<u32>,
    pub viewdir_pos_freq: Option<u32>,
}

/// One decoded `ADOBE_nerf_asset` extension object.
#[derive(Debug, Clone, PartialEq)]
pub struct Asset {
    pub hash_grid: HashGrid,
    /// `spatial_mlp_l0 ..`, in layer order.
    pub spatial_mlp: Vec<Layer>,
    /// `vdep_mlp_l0 ..`, in layer order.
    pub vdep_mlp: Vec<Layer>,
    pub density: Grid,
    pub distance: Grid,
    pub sigma_threshold: f32,
    pub optional: Optional,
    /// `mesh_verts`/`mesh_faces`; `None` when the keys are absent, `Some` (possibly empty)
    /// when present, so that a round trip keeps them. [`Asset::mesh_if_any`] filters empties.
    pub mesh: Option<Mesh>,
    /// Keys this crate does not know, kept verbatim and written back unchanged (in file order).
    pub unknown: Map<String, Value>,
}

/// Spec defaults for the optional keys.
pub mod defaults {
    pub const MODEL_TYPE: &str = "ngp";
    pub const VERSION: &str = "0.4";
    pub const BBOX_MIN: [f32; 3] = [-1.0, -1.0, -1.0];
    pub const BBOX_MAX: [f32; 3] = [1.0, 1.0, 1.0];
    pub const CAMERA_DIST_MINMAX: [f32; 2] = [1.0, 4.0];
    pub const CAMERA_DIST: f32 = 2.0;
    pub const CAMERA_ELEV_MINMAX: [f32; 2] = [0.0, 75.0];
    pub const CAMERA_ELEV: f32 = 45.0;
    pub const CAMERA_AZIM_MINMAX: [f32; 2] = [0.0, 360.0];
    pub const CAMERA_AZIM: f32 = 315.0;
    pub const CAMERA_LOOKAT: [f32; 3] = [0.0, 0.0, 0.0];
    pub const BACKGROUND_COLOR: [f32; 3] = [1.0, 1.0, 1.0];
    pub const EXPOSURE: f32 = 0.0;
    pub const GAMMA: f32 = 2.2;
    pub const COLOR_TEMPERATURE: f32 = 6500.0;
    pub const SPLIT_DIFFUSE_VDEP: bool = true;
    pub const WARP_BOUND: f32 = 1.0;
    pub const SPATIAL_MLP_LAYER_NUM: u32 = 2;
    pub const VDEP_MLP_LAYER_NUM: u32 = 3;
    pub const VIEWDIR_POS_FREQ: u32 = 4;
    /// `sqrt(25 / 3)`, the spec's default sigma_threshold.
    pub fn sigma_threshold() -> f32 {
        (25.0f32 / 3.0).sqrt()
    }
    /// The reference exporter's shapes.
    pub const HASH_GRID_SHAPE: [usize; 3] = [8, 524288, 4];
    pub const HASH_GRID_RES: [u32; 8] = [80, 117, 172, 254, 373, 549, 807, 1186];
    pub const DISTANCE_GRID_SHAPE: [usize; 3] = [128, 128, 128];
    pub const DENSITY_SHAPE: [usize; 3] = [512, 512, 512];
}

macro_rules! accessor {
    ($name:ident, $ty:ty, $default:expr) => {
        #[doc = concat!("`", stringify!($name), "`, or the spec default when absent.")]
        pub fn $name(&self) -> $ty {
            self.optional.$name.clone().unwrap_or($default)
        }
    };
}

impl Asset {
    /// A copy with the hash table's values and the two grids' values left out (their
    /// shapes and scales kept): the settings and MLPs, for code that needs them after the
    /// large arrays moved elsewhere (e.g. into a prepared model).
    pub fn without_payloads(&self) -> Asset {
        let grid = |g: &Grid| Grid {
            shape: g.shape,
            data: Vec::new(),
            max: g.max,
        };
        Asset {
            hash_grid: HashGrid {
                shape: self.hash_grid.shape,
                res: self.hash_grid.res.clone(),
                table: Vec::new(),
            },
            spatial_mlp: self.spatial_mlp.clone(),
            vdep_mlp: self.vdep_mlp.clone(),
            density: grid(&self.density),
            distance: grid(&self.distance),
            sigma_threshold: self.sigma_threshold,
            optional: self.optional.clone(),
            mesh: self.mesh.clone(),
            unknown: self.unknown.clone(),
        }
    }

    /// The mesh when there is one with at least one face (SEMANTICS.md section 12: empty or
    /// absent means no mesh).
    pub fn mesh_if_any(&self) -> Option<&Mesh> {
        self.mesh.as_ref().filter(|m| m.face_count() > 0)
    }

    accessor!(model_type, String, defaults::MODEL_TYPE.to_string());
    accessor!(version, String, defaults::VERSION.to_string());
    accessor!(bbox_min_xzy, [f32; 3], defaults::BBOX_MIN);
    accessor!(bbox_max_xzy, [f32; 3], defaults::BBOX_MAX);
    accessor!(camera_dist_minmax, [f32; 2], defaults::CAMERA_DIST_MINMAX);
    accessor!(camera_dist, f32, defaults::CAMERA_DIST);
    accessor!(camera_elev_minmax, [f32; 2], defaults::CAMERA_ELEV_MINMAX);
    accessor!(camera_elev, f32, defaults::CAMERA_ELEV);
    accessor!(camera_azim_minmax, [f32; 2], defaults::CAMERA_AZIM_MINMAX);
    accessor!(camera_azim, f32, defaults::CAMERA_AZIM);
    accessor!(camera_lookat_xyz, [f32; 3], defaults::CAMERA_LOOKAT);
    accessor!(background_color, [f32; 3], defaults::BACKGROUND_COLOR);
    accessor!(exposure, f32, defaults::EXPOSURE);
    accessor!(gamma, f32, defaults::GAMMA);
    accessor!(color_temperature, f32, defaults::COLOR_TEMPERATURE);
    accessor!(split_diffuse_vdep, bool, defaults::SPLIT_DIFFUSE_VDEP);
    accessor!(warp_bound, f32, defaults::WARP_BOUND);
    accessor!(spatial_mlp_layer_num, u32, defaults::SPATIAL_MLP_LAYER_NUM);
    accessor!(vdep_mlp_layer_num, u32, defaults::VDEP_MLP_LAYER_NUM);
    accessor!(viewdir_pos_freq, u32, defaults::VIEWDIR_POS_FREQ);
}
