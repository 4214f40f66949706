//! Evaluation: an asset rendered through the engine against a reference at the same cameras
//! (the source mesh through [`crate::reference`], or a dataset's ground-truth images), scored
//! with PSNR and SSIM ([`crate::metrics`]). The trainer's "held-out PSNR", its report and
//! `nerf-asset eval` all call this; the CLI only parses and prints.

use nerf_asset::Scene;
use nerf_asset_core::{Camera, Control, Image, OrbitParams, RenderOptions};

use crate::mesh_oracle::MeshOracle;
use crate::metrics::{self, MetricError};
use crate::poses::{Dataset, PosesError};
use crate::reference::{render_reference, ReferenceError, ReferenceOptions};

/// A named camera to evaluate at.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalView {
    pub name: String,
    pub camera: Camera,
}

/// One view's scores.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewScore {
    pub name: String,
    pub psnr: f64,
    pub ssim: f64,
}

/// The scores of every view, and the image pairs when they were kept.
#[derive(Debug, Clone, Default)]
pub struct EvalReport {
    pub views: Vec<ViewScore>,
    /// `(asset render, reference)` per view, when asked for.
    pub images: Vec<(Image, Image)>,
}

impl EvalReport {
    /// Mean of the per-view PSNRs (as NeRF papers report), infinite views capped at 100 dB.
    pub fn mean_psnr(&self) -> f64 {
        mean(self.views.iter().map(|v| v.psnr.min(100.0)))
    }

    pub fn mean_ssim(&self) -> f64 {
        mean(self.views.iter().map(|v| v.ssim))
    }
}

fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = it.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}

/// Why an evaluation stopped.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Engine(#[from] nerf_asset::Error),
    #[error("reference render: {0}")]
    Reference(#[from] ReferenceError),
    #[error("{view}: {source}")]
    Metric {
        view: String,
        #[source]
        source: MetricError,
    },
    #[error(transparent)]
    Poses(#[from] PosesError),
}

/// `n` held-out orbit views around the asset's default orbit: azimuths evenly spaced but
/// offset by 360 / (2 n) + 7 degrees (off any round training azimuth), elevations sweeping
/// -15 .. 55 degrees in a shuffled order, the default distance, target and field of view.
pub fn orbit_views(default: &OrbitParams, n: u32, width: u32, height: u32) -> Vec<EvalView> {
    (0..n)
        .map(|i| {
            let azim = (360.0 * (i as f32 + 0.5) / n as f32 + 7.0) % 360.0;
            let k = (i * 7) % n.max(1);
            let elev = if n > 1 {
                -15.0 + 70.0 * k as f32 / (n - 1) as f32
            } else {
                default.elev
            };
            let p = OrbitParams {
                azim,
                elev,
                ..*default
            };
            EvalView {
                name: format!("view_{i:03}"),
                camera: Camera::orbit(&p, width, height),
            }
        })
        .collect()
}

/// Scores the scene's renders against `reference(view)` at every view.
pub fn evaluate(
    scene: &mut Scene,
    views: &[EvalView],
    options: &RenderOptions,
    keep_images: bool,
    mut reference: impl FnMut(&EvalView) -> Result<Image, EvalError>,
) -> Result<EvalReport, EvalError> {
    let mut report = EvalReport::default();
    for v in views {
        let ours = scene.render(&v.camera, options, &Control::NONE)?;
        let theirs = reference(v)?;
        let metric = |source| EvalError::Metric {
            view: v.name.clone(),
            source,
        };
        let psnr = metrics::psnr(&ours, &theirs).map_err(metric)?;
        let ssim = metrics::ssim(&ours, &theirs).map_err(metric)?;
        report.views.push(ViewScore {
            name: v.name.clone(),
            psnr,
            ssim,
        });
        if keep_images {
            report.images.push((ours, theirs));
        }
    }
    Ok(report)
}

/// Scores the scene against the mesh's reference render (same spp and background).
pub fn evaluate_mesh(
    scene: &mut Scene,
    oracle: &MeshOracle,
    views: &[EvalView],
    options: &RenderOptions,
    keep_images: bool,
) -> Result<EvalReport, EvalError> {
    let ro = ReferenceOptions {
        spp: options.spp,
        background: options.background,
    };
    evaluate(scene, views, options, keep_images, |v| {
        Ok(render_reference(oracle, &v.camera, &ro)?)
    })
}

/// The views of a dataset's frames (all, or those `which` names), named after their files.
pub fn dataset_views(ds: &Dataset, which: Option<&[usize]>) -> Result<Vec<EvalView>, PosesError> {
    ds.select(which)?
        .into_iter()
        .map(|f| {
            Ok(EvalView {
                name: frame_name(&f.file_path),
                camera: f.camera(&ds.path)?,
            })
        })
        .collect()
}

/// Scores the scene against a dataset's ground-truth images, composited over the render's
/// background.
pub fn evaluate_dataset(
    scene: &mut Scene,
    ds: &Dataset,
    which: Option<&[usize]>,
    options: &RenderOptions,
    keep_images: bool,
) -> Result<EvalReport, EvalError> {
    let frames = ds.select(which)?;
    let views = dataset_views(ds, which)?;
    let mut k = 0usize;
    evaluate(scene, &views, options, keep_images, |_| {
        let f = frames[k];
        k += 1;
        Ok(ds.ground_truth(f, options.background)?)
    })
}

/// The output name of a frame: its `file_path`'s file name without extension
/// (`./test/r_7` and `test/r_7.png` are both `r_7`).
pub fn frame_name(file_path: &str) -> String {
    let p = std::path::Path::new(file_path);
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "frame".into())
}

/// The asset's render, the reference and 4x their absolute difference, side by side.
pub fn side_by_side(ours: &Image, theirs: &Image) -> Image {
    let (w, h) = (ours.width as usize, ours.height as usize);
    let mut rgba = vec![0.0f32; w * 3 * h * 4];
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) * 4;
            for c in 0..4 {
                let a = ours.rgba[i + c];
                let b = theirs.rgba.get(i + c).copied().unwrap_or(0.0);
                let row = y * w * 3;
                rgba[(row + x) * 4 + c] = a;
                rgba[(row + w + x) * 4 + c] = b;
                rgba[(row + 2 * w + x) * 4 + c] = if c == 3 {
                    1.0
                } else {
                    (4.0 * (a - b).abs()).min(1.0)
                };
            }
        }
    }
    Image {
        width: (w * 3) as u32,
        height: h as u32,
        rgba,
        depth: None,
        stats: Default::default(),
    }
}
