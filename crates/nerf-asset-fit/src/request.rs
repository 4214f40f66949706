//! What a front end asks of a fit, in the words of its flags (`nerf-asset fit mesh|images`,
//! the Python `fit_mesh` / `fit_images`), turned into the trainer's options once, and the
//! report both front ends write: the CLI and the bindings only parse and show progress.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nerf_asset::{Conventions, Engine};
use nerf_asset_format::Asset;
use serde_json::{json, Value};

use crate::distill::{Appearance, Budget, FitControl, FitOptions};
use crate::error::FitError;
use crate::eval;
use crate::images::{fit_images, Background, ImageSet, ImagesControl, ImagesOptions, ImagesReport};
use crate::mesh_fit::{fit_mesh, HeldOut, MeshFit};
use crate::net::Preset;
use crate::poses::Dataset;

/// Seconds trained when neither steps nor seconds are given.
pub const DEFAULT_SECONDS: f64 = 60.0;

/// The budget of `--steps N` / `--seconds S` (at most one; neither: [`DEFAULT_SECONDS`]).
pub fn budget(steps: Option<u64>, seconds: Option<f64>) -> Result<Budget, FitError> {
    match (steps, seconds) {
        (Some(_), Some(_)) => Err(FitError::Options(
            "steps and seconds: give one budget, not both".into(),
        )),
        (Some(0), _) => Err(FitError::Options("steps: must be at least 1".into())),
        (Some(n), None) => Ok(Budget::Steps(n)),
        (None, Some(s)) if !(s.is_finite() && s > 0.0) => Err(FitError::Options(format!(
            "seconds: {s} is not a positive number"
        ))),
        (None, Some(s)) => Ok(Budget::Seconds(s)),
        (None, None) => Ok(Budget::Seconds(DEFAULT_SECONDS)),
    }
}

fn lower(v: impl std::fmt::Debug) -> String {
    format!("{v:?}").to_lowercase()
}

/// NaN is not JSON: absent figures are null.
pub fn finite(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// `fit mesh`'s flags.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshRequest {
    pub preset: Preset,
    pub steps: Option<u64>,
    pub seconds: Option<f64>,
    pub seed: u64,
    pub appearance: Appearance,
    /// Samples per step (None: the preset's).
    pub batch: Option<usize>,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Held-out orbit views scored against the mesh's reference render (0: none).
    pub eval_views: u32,
    pub eval_size: u32,
}

impl Default for MeshRequest {
    fn default() -> MeshRequest {
        MeshRequest {
            preset: Preset::Small,
            steps: None,
            seconds: None,
            seed: 0,
            appearance: Appearance::Unlit,
            batch: None,
            threads: 0,
            eval_views: 20,
            eval_size: 200,
        }
    }
}

impl MeshRequest {
    pub fn options(&self) -> Result<FitOptions, FitError> {
        let mut opt = FitOptions::preset(self.preset);
        opt.budget = budget(self.steps, self.seconds)?;
        opt.seed = self.seed;
        opt.appearance = self.appearance;
        opt.threads = self.threads;
        if let Some(b) = self.batch {
            if b == 0 {
                return Err(FitError::Options("batch: must be at least 1".into()));
            }
            opt.batch = b;
        }
        Ok(opt)
    }

    pub fn held_out(&self) -> Option<HeldOut> {
        (self.eval_views > 0).then_some(HeldOut {
            views: self.eval_views,
            size: self.eval_size,
        })
    }

    /// Reads `mesh`, fits it and scores it on the held-out views.
    pub fn run(&self, mesh: &Path, control: &FitControl) -> Result<MeshFit, FitError> {
        fit_mesh(mesh, &self.options()?, self.held_out(), control)
    }

    /// The report of `fit mesh --report` (and the Python `Asset.fit_report`).
    pub fn report(&self, mesh: &Path, output: Option<&Path>, fit: &MeshFit, total: f64) -> Value {
        let (psnr, ssim, seconds) = fit
            .held_out
            .map_or((f64::NAN, f64::NAN, 0.0), |h| (h.psnr, h.ssim, h.seconds));
        let batch = self.options().map(|o| o.batch).unwrap_or_default();
        json!({
            "mesh": mesh.display().to_string(),
            "output": output.map(|o| o.display().to_string()),
            "preset": lower(self.preset),
            "appearance": lower(self.appearance),
            "seed": self.seed,
            "batch": batch,
            "fit": fit.report,
            "eval": {
                "views": self.eval_views,
                "size": self.eval_size,
                "psnr": finite(psnr),
                "ssim": finite(ssim),
                "seconds": seconds,
            },
            "total_seconds": total,
        })
    }
}

/// `fit images`'s flags.
#[derive(Debug, Clone, PartialEq)]
pub struct ImagesRequest {
    pub test: Option<PathBuf>,
    pub val: Option<PathBuf>,
    /// Score only the first N test / validation views (0: all).
    pub views: usize,
    pub preset: Preset,
    pub steps: Option<u64>,
    pub seconds: Option<f64>,
    pub seed: u64,
    pub background: Background,
    pub threads: usize,
}

impl Default for ImagesRequest {
    fn default() -> ImagesRequest {
        ImagesRequest {
            test: None,
            val: None,
            views: 0,
            preset: Preset::Small,
            steps: None,
            seconds: None,
            seed: 0,
            background: Background::White,
            threads: 0,
        }
    }
}

/// The mean scores of one held-out set through the engine.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SetScore {
    pub psnr: f64,
    pub ssim: f64,
    pub views: usize,
}

/// What [`ImagesRequest::run`] produced.
#[derive(Debug, Clone)]
pub struct ImagesFit {
    pub asset: Asset,
    pub report: ImagesReport,
    pub test: Option<SetScore>,
    pub val: Option<SetScore>,
    pub eval_seconds: f64,
}

impl ImagesRequest {
    pub fn options(&self) -> Result<ImagesOptions, FitError> {
        let mut opt = ImagesOptions::preset(self.preset);
        opt.budget = budget(self.steps, self.seconds)?;
        opt.seed = self.seed;
        opt.threads = self.threads;
        opt.background = self.background;
        Ok(opt)
    }

    fn which(&self, n: usize) -> Option<Vec<usize>> {
        (self.views > 0).then(|| (0..self.views.min(n)).collect())
    }

    /// Reads the datasets (failing on a test camera the engine cannot render before any
    /// training), trains, and scores the asset on the test and validation views through the
    /// engine, as `render --poses` renders them, against the ground truth over the asset's
    /// background.
    pub fn run(&self, transforms: &Path, control: &ImagesControl) -> Result<ImagesFit, FitError> {
        let opt = self.options()?;
        let set = ImageSet::open(transforms)?;
        let test = self.test.as_ref().map(ImageSet::open).transpose()?;
        for t in test.iter() {
            eval::dataset_views(&t.dataset, self.which(t.dataset.frames.len()).as_deref())?;
        }
        let val = self.val.as_ref().map(Dataset::open).transpose()?;
        if let Some(v) = &val {
            v.check_images()?;
            eval::dataset_views(v, self.which(v.frames.len()).as_deref())?;
        }
        let (asset, report) = fit_images(&set, test.as_ref(), &opt, control)?;
        let cancelled = || control.cancel.is_some_and(|c| c.is_cancelled());

        let t = Instant::now();
        let mut scene = Engine::cpu().prepare(&asset, &Conventions::default())?;
        let options = scene.default_options();
        let mut score = |ds: &Dataset| -> Result<SetScore, FitError> {
            if cancelled() {
                return Err(FitError::Cancelled);
            }
            let w = self.which(ds.frames.len());
            let r = eval::evaluate_dataset(&mut scene, ds, w.as_deref(), &options, false)
                .map_err(|e| FitError::Source(format!("{}: evaluation: {e}", ds.path.display())))?;
            Ok(SetScore {
                psnr: r.mean_psnr(),
                ssim: r.mean_ssim(),
                views: r.views.len(),
            })
        };
        let test = test.as_ref().map(|t| score(&t.dataset)).transpose()?;
        let val = val.as_ref().map(&mut score).transpose()?;
        if cancelled() {
            return Err(FitError::Cancelled);
        }
        Ok(ImagesFit {
            asset,
            report,
            test,
            val,
            eval_seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The report of `fit images --report` (and the Python `Asset.fit_report`).
    pub fn report(
        &self,
        transforms: &Path,
        output: Option<&Path>,
        fit: &ImagesFit,
        total: f64,
    ) -> Value {
        let js = |s: Option<SetScore>| match s {
            Some(s) => json!({"psnr": finite(s.psnr), "ssim": finite(s.ssim), "views": s.views}),
            None => Value::Null,
        };
        let samples = self
            .options()
            .map(|o| o.samples_per_step)
            .unwrap_or_default();
        json!({
            "transforms": transforms.display().to_string(),
            "output": output.map(|o| o.display().to_string()),
            "preset": lower(self.preset),
            "background": lower(self.background),
            "seed": self.seed,
            "samples_per_step": samples,
            "fit": fit.report,
            "test": js(fit.test),
            "val": js(fit.val),
            "eval_seconds": fit.eval_seconds,
            "total_seconds": total,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_take_one_of_steps_and_seconds() {
        assert_eq!(budget(Some(5), None).unwrap(), Budget::Steps(5));
        assert_eq!(budget(None, Some(2.5)).unwrap(), Budget::Seconds(2.5));
        assert_eq!(
            budget(None, None).unwrap(),
            Budget::Seconds(DEFAULT_SECONDS)
        );
        for (steps, seconds, word) in [
            (Some(5), Some(1.0), "not both"),
            (Some(0), None, "steps"),
            (None, Some(f64::NAN), "seconds"),
            (None, Some(-1.0), "seconds"),
        ] {
            let e = budget(steps, seconds).unwrap_err().to_string();
            assert!(e.contains(word), "{e}");
        }
    }

    #[test]
    fn a_request_becomes_the_trainer_options() {
        let r = MeshRequest {
            steps: Some(7),
            seed: 3,
            appearance: Appearance::Lit,
            batch: Some(100),
            threads: 2,
            ..MeshRequest::default()
        };
        let o = r.options().unwrap();
        assert_eq!(
            (o.budget, o.seed, o.appearance, o.batch, o.threads),
            (Budget::Steps(7), 3, Appearance::Lit, 100, 2)
        );
        let bad = MeshRequest {
            batch: Some(0),
            ..MeshRequest::default()
        };
        assert!(bad.options().unwrap_err().to_string().contains("batch"));
        let i = ImagesRequest {
            seconds: Some(1.0),
            background: Background::Black,
            ..ImagesRequest::default()
        }
        .options()
        .unwrap();
        assert_eq!(
            (i.budget, i.background),
            (Budget::Seconds(1.0), Background::Black)
        );
    }
}
