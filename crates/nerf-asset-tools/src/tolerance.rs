//! SEMANTICS.md section 14, "Agreement between backends": the tolerances and the one set of
//! checks that applies them. The test suites (the `nerf-asset-tests` package) turn a failed
//! check into a message naming the worst cases ([`close`], [`identical`], [`Pixels::report`],
//! [`Baked::report`]); [`crate::compare`] (the CLI's `nerf-asset compare`, which
//! `cargo xtask compare` runs) turns every check into a table row.
//!
//! Here rather than in `nerf-asset-core`: core holds what a backend needs to run, while these
//! are verdicts on two backends' outputs, with reports, used only by the tools and the tests.
//!
//! Every check takes the reference output first (normally the CPU backend's); relative
//! tolerances scale with its values. A NaN difference counts as infinite: never within
//! tolerance, always the worst.

use std::fmt;

use glam::Vec3;
use nerf_asset_core::{reference, GridMode, Image, Model};

/// How many worst cases a failure message lists.
pub const WORST: usize = 6;

/// `|diff| <= abs + rel |x|`, `x` the reference value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    pub abs: f32,
    pub rel: f32,
}

impl Tolerance {
    /// Whether `other` is within tolerance of `reference` (never when either is NaN).
    pub fn admits(self, reference: f32, other: f32) -> bool {
        (reference - other).abs() <= self.abs + self.rel * reference.abs()
    }
}

impl fmt::Display for Tolerance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:e} + {:e}|x|", self.abs, self.rel)
    }
}

/// Section 14: encoded features.
pub const ENCODE_TOL: Tolerance = Tolerance {
    abs: 1e-5,
    rel: 1e-5,
};
/// Section 14: MLP outputs (spatial, view, density at the grid nodes).
pub const MLP_TOL: Tolerance = Tolerance {
    abs: 1e-4,
    rel: 1e-4,
};
/// Section 14: a pixel agrees when its largest channel difference is at most 2/255 ...
pub const PIXEL_TOL: f32 = 2.0 / 255.0;
/// ... which at least this fraction of the pixels must ...
pub const PIXEL_FRACTION: f64 = 0.999;
/// ... with the mean |diff| over every channel of every pixel at most 0.25/255.
pub const PIXEL_MEAN: f64 = 0.25 / 255.0;
/// Section 14: hash indices computed from float points may differ where a scaled coordinate
/// lies within this of an integer.
pub const HASH_MARGIN: f32 = 1e-4;

/// `|a - b|`, NaN as infinity.
fn diff(a: f32, b: f32) -> f32 {
    let d = (a - b).abs();
    if d.is_nan() {
        f32::INFINITY
    } else {
        d
    }
}

fn lengths_differ(what: &str, a: usize, b: usize) -> String {
    format!("{what}: lengths differ: reference {a} vs {b}")
}

/// Values checked element-wise against a [`Tolerance`].
#[derive(Debug, Clone)]
pub struct Close<'a> {
    pub reference: &'a [f32],
    pub other: &'a [f32],
    pub tolerance: Tolerance,
    /// `|diff|` per value over the common length (NaN as infinity).
    pub diffs: Vec<f32>,
    /// Indices outside the tolerance, worst first.
    pub outside: Vec<usize>,
}

/// Checks `other` against `reference` within `tolerance`.
pub fn check_close<'a>(reference: &'a [f32], other: &'a [f32], tolerance: Tolerance) -> Close<'a> {
    let diffs: Vec<f32> = reference
        .iter()
        .zip(other)
        .map(|(&x, &y)| diff(x, y))
        .collect();
    let mut outside: Vec<usize> = (0..diffs.len())
        .filter(|&i| !tolerance.admits(reference[i], other[i]))
        .collect();
    outside.sort_by(|&p, &q| diffs[q].total_cmp(&diffs[p]).then(p.cmp(&q)));
    Close {
        reference,
        other,
        tolerance,
        diffs,
        outside,
    }
}

impl Close<'_> {
    pub fn passed(&self) -> bool {
        self.reference.len() == self.other.len() && self.outside.is_empty()
    }

    /// One line for a table: empty when passed, else the count and the worst value.
    pub fn note(&self) -> String {
        if self.reference.len() != self.other.len() {
            return lengths_differ("values", self.reference.len(), self.other.len());
        }
        match self.outside.first() {
            None => String::new(),
            Some(&i) => format!(
                "{} of {} values outside; worst [{i}]: reference {} vs {}",
                self.outside.len(),
                self.reference.len(),
                self.reference[i],
                self.other[i]
            ),
        }
    }

    /// `Err` naming the [`WORST`] worst values, each with `describe(item)` of its item
    /// (`stride` values per item, e.g. the features of one point).
    pub fn report(
        &self,
        what: &str,
        stride: usize,
        describe: impl Fn(usize) -> String,
    ) -> Result<(), String> {
        let (a, b) = (self.reference, self.other);
        if a.len() != b.len() {
            return Err(lengths_differ(what, a.len(), b.len()));
        }
        if self.outside.is_empty() {
            return Ok(());
        }
        let mut msg = format!(
            "{what}: {} of {} values outside |diff| <= {} (SEMANTICS.md 14); worst:\n",
            self.outside.len(),
            a.len(),
            self.tolerance
        );
        let stride = stride.max(1);
        for &i in self.outside.iter().take(WORST) {
            let item = i / stride;
            msg += &format!(
                "  item {item} [{}]: reference {} vs {} (diff {:e}); input {}\n",
                i % stride,
                a[i],
                b[i],
                self.diffs[i],
                describe(item)
            );
        }
        Err(msg)
    }
}

/// [`check_close`] then [`Close::report`]: `Err` names the worst values.
pub fn close(
    what: &str,
    reference: &[f32],
    other: &[f32],
    tolerance: Tolerance,
    stride: usize,
    describe: impl Fn(usize) -> String,
) -> Result<(), String> {
    check_close(reference, other, tolerance).report(what, stride, describe)
}

/// Indices where two sequences differ, over their common length.
pub fn differing<T: PartialEq>(a: &[T], b: &[T]) -> Vec<usize> {
    (0..a.len().min(b.len()))
        .filter(|&i| a[i] != b[i])
        .collect()
}

/// Exact equality (hash indices, occupancy decisions, ...); `Err` names the first mismatches.
pub fn identical<T: PartialEq + fmt::Debug>(
    what: &str,
    reference: &[T],
    other: &[T],
    describe: impl Fn(usize) -> String,
) -> Result<(), String> {
    if reference.len() != other.len() {
        return Err(lengths_differ(what, reference.len(), other.len()));
    }
    let bad = differing(reference, other);
    if bad.is_empty() {
        return Ok(());
    }
    let mut msg = format!(
        "{what}: {} of {} differ; first:\n",
        bad.len(),
        reference.len()
    );
    for &i in bad.iter().take(WORST) {
        msg += &format!(
            "  item {i}: reference {:?} vs {:?}; input {}\n",
            reference[i],
            other[i],
            describe(i)
        );
    }
    Err(msg)
}

/// Whether any coordinate of `v` lies within [`HASH_MARGIN`] of an integer.
pub fn near_integer(v: Vec3) -> bool {
    v.to_array()
        .iter()
        .any(|x| (x - x.round()).abs() < HASH_MARGIN)
}

/// Whether section 14 pins the hash indices of float point `p` exactly: at every level of
/// `m` its scaled coordinate stays [`HASH_MARGIN`] away from an integer.
pub fn hash_safe(m: &Model, p: Vec3) -> bool {
    let c = &m.conventions;
    let u = reference::warp(c.warp, p, m.warp_bound, m.bbox_min, m.bbox_max);
    m.res.iter().all(|&r| {
        !near_integer(match c.grid_mode {
            GridMode::UniformHash => u * r as f32,
            GridMode::Tcnn => u * (r as f32 - 1.0) + Vec3::splat(0.5),
        })
    })
}

/// Two rendered images checked pixel by pixel.
#[derive(Debug, Clone)]
pub struct Pixels<'a> {
    pub reference: &'a Image,
    pub other: &'a Image,
    /// The largest channel `|diff|` of each pixel (NaN as infinity).
    pub per_pixel: Vec<f32>,
    /// Pixels within [`PIXEL_TOL`].
    pub within: usize,
    /// Mean `|diff|` over every channel of every pixel.
    pub mean: f64,
    /// The largest per-pixel difference and its pixel index.
    pub worst: (f32, usize),
}

/// Checks `other` against `reference` (section 14's pixel rule).
pub fn check_pixels<'a>(reference: &'a Image, other: &'a Image) -> Pixels<'a> {
    let n = reference.rgba.len().min(other.rgba.len()) / 4;
    let mut per_pixel = Vec::with_capacity(n);
    let mut sum = 0f64;
    let mut worst = (0f32, 0usize);
    for p in 0..n {
        let mut m = 0f32;
        for c in 0..4 {
            let d = diff(reference.rgba[4 * p + c], other.rgba[4 * p + c]);
            sum += d as f64;
            m = m.max(d);
        }
        if m > worst.0 {
            worst = (m, p);
        }
        per_pixel.push(m);
    }
    Pixels {
        reference,
        other,
        within: per_pixel.iter().filter(|&&m| m <= PIXEL_TOL).count(),
        per_pixel,
        mean: sum / (4 * n.max(1)) as f64,
        worst,
    }
}

impl Pixels<'_> {
    pub fn same_size(&self) -> bool {
        let (a, b) = (self.reference, self.other);
        (a.width, a.height) == (b.width, b.height) && a.rgba.len() == b.rgba.len()
    }

    /// The fraction of pixels within [`PIXEL_TOL`] (1 for an empty image).
    pub fn fraction(&self) -> f64 {
        if self.per_pixel.is_empty() {
            1.0
        } else {
            self.within as f64 / self.per_pixel.len() as f64
        }
    }

    pub fn passed(&self) -> bool {
        self.same_size() && self.fraction() >= PIXEL_FRACTION && self.mean <= PIXEL_MEAN
    }

    /// `99.917% within 2/255, mean 0.031/255`.
    pub fn summary(&self) -> String {
        format!(
            "{:.3}% within 2/255, mean {:.3}/255",
            100.0 * self.fraction(),
            self.mean * 255.0
        )
    }

    /// The worst pixel: `(x, y)`, its difference and both RGBA values.
    fn worst_pixel(&self) -> String {
        let (d, at) = self.worst;
        let w = self.reference.width.max(1) as usize;
        format!(
            "worst pixel ({}, {}) diff {d:.4}: reference {:?} vs {:?}",
            at % w,
            at / w,
            &self.reference.rgba[4 * at..4 * at + 4],
            &self.other.rgba[4 * at..4 * at + 4],
        )
    }

    /// One line for a table: [`Pixels::summary`], and the worst pixel when failed.
    pub fn note(&self) -> String {
        if !self.same_size() {
            return "image sizes differ".into();
        }
        if self.passed() {
            self.summary()
        } else {
            format!("{}; {}", self.summary(), self.worst_pixel())
        }
    }

    /// `Err` with the statistics against the rule and the worst pixel.
    pub fn report(&self, case: &str) -> Result<(), String> {
        if !self.same_size() {
            return Err(format!("{case}: image sizes differ"));
        }
        if self.passed() {
            return Ok(());
        }
        Err(format!(
            "{case}: {:.4}% of pixels within 2/255 (need 99.9%), mean |diff| {:.3}/255 (need <= 0.25/255); {}",
            self.fraction() * 100.0,
            self.mean * 255.0,
            self.worst_pixel(),
        ))
    }
}

/// Two baked u8 density grids checked node by node: identical except at most 1 LSB on at
/// most 0.1% of the nodes.
#[derive(Debug, Clone)]
pub struct Baked<'a> {
    pub reference: &'a [u8],
    pub other: &'a [u8],
    /// The nodes that differ at all, largest difference first.
    pub off: Vec<usize>,
    /// How many nodes may differ: 0.1% of them rounded down, but at least one (0.1% of a
    /// grid under 1000 nodes is less than one node).
    pub allowed: usize,
}

/// Checks the baked grid `other` against `reference` (section 14's baked-density rule).
pub fn check_baked<'a>(reference: &'a [u8], other: &'a [u8]) -> Baked<'a> {
    let mut off = differing(reference, other);
    off.sort_by_key(|&i| (std::cmp::Reverse(reference[i].abs_diff(other[i])), i));
    Baked {
        reference,
        other,
        off,
        allowed: (reference.len() / 1000).max(1),
    }
}

impl Baked<'_> {
    /// The difference in LSB of every node (over the common length).
    pub fn lsb(&self) -> Vec<u8> {
        self.reference
            .iter()
            .zip(self.other)
            .map(|(x, y)| x.abs_diff(*y))
            .collect()
    }

    pub fn passed(&self) -> bool {
        self.reference.len() == self.other.len()
            && self.off.len() <= self.allowed
            && self
                .off
                .first()
                .is_none_or(|&i| self.reference[i].abs_diff(self.other[i]) <= 1)
    }

    /// One line for a table.
    pub fn note(&self) -> String {
        format!(
            "{} of {} nodes differ (allowed {}, at most 1 LSB)",
            self.off.len(),
            self.reference.len(),
            self.allowed
        )
    }

    /// `Err` naming the worst nodes, each with `describe(node)`.
    pub fn report(&self, what: &str, describe: impl Fn(usize) -> String) -> Result<(), String> {
        let (a, b) = (self.reference, self.other);
        if a.len() != b.len() {
            return Err(lengths_differ(what, a.len(), b.len()));
        }
        if self.passed() {
            return Ok(());
        }
        let mut msg = format!("{what}: {}; worst:\n", self.note());
        for &i in self.off.iter().take(WORST) {
            msg += &format!(
                "  node {i}: reference {} vs {}; {}\n",
                a[i],
                b[i],
                describe(i)
            );
        }
        Err(msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_reports_the_worst_values_first_and_nan_as_worst() {
        let a = [1.0, 2.0, 3.0, 4.0];
        let b = [1.0, 2.5, f32::NAN, 4.00001];
        let c = check_close(&a, &b, MLP_TOL);
        assert!(!c.passed());
        assert_eq!(c.outside, [2, 1]);
        let msg = c
            .report("spatial", 2, |i| format!("point {i}"))
            .unwrap_err();
        assert!(
            msg.starts_with(
                "spatial: 2 of 4 values outside |diff| <= 1e-4 + 1e-4|x| (SEMANTICS.md 14); worst:\n  item 1 [0]: reference 3 vs NaN"
            ),
            "{msg}"
        );
        assert!(msg.contains("item 0 [1]: reference 2 vs 2.5 (diff 5e-1); input point 0"));
        assert!(c.note().starts_with("2 of 4 values outside; worst [2]"));
        assert!(close("x", &a, &a, ENCODE_TOL, 1, |_| String::new()).is_ok());
        assert!(close("x", &a, &a[..3], ENCODE_TOL, 1, |_| String::new())
            .unwrap_err()
            .contains("lengths differ: reference 4 vs 3"));
        // The relative part scales with the reference value.
        assert!(ENCODE_TOL.admits(1000.0, 1000.005));
        assert!(!ENCODE_TOL.admits(0.0, 0.005));
    }

    #[test]
    fn identical_names_the_first_mismatches() {
        assert!(identical(
            "occupancy",
            &[true, false],
            &[true, false],
            |_| String::new()
        )
        .is_ok());
        let msg = identical("hash", &[1, 2, 3], &[1, 5, 4], |i| format!("p{i}")).unwrap_err();
        assert_eq!(
            msg,
            "hash: 2 of 3 differ; first:\n  item 1: reference 2 vs 5; input p1\n  item 2: reference 3 vs 4; input p2\n"
        );
    }

    fn image(w: u32, h: u32, v: f32) -> Image {
        Image {
            width: w,
            height: h,
            rgba: vec![v; (w * h * 4) as usize],
            depth: None,
            stats: Default::default(),
        }
    }

    #[test]
    fn pixels_follow_the_fraction_and_mean_rules() {
        let a = image(40, 50, 0.5);
        let mut b = a.clone();
        // One pixel of 2000 off by a lot: 99.95% within, and the mean stays small.
        b.rgba[4 * 41] = 1.0;
        assert!(check_pixels(&a, &b).passed());
        // Three of 2000: 99.85% within is too few.
        b.rgba[4 * 42 + 1] = 0.0;
        b.rgba[4 * 43 + 2] = 0.9;
        let p = check_pixels(&a, &b);
        assert_eq!((p.within, p.worst), (1997, (0.5, 41)));
        assert!(p.fraction() < PIXEL_FRACTION && p.mean <= PIXEL_MEAN && !p.passed());
        let msg = p.report("case").unwrap_err();
        assert!(
            msg.starts_with("case: 99.8500% of pixels within 2/255 (need 99.9%)")
                && msg.contains("worst pixel (1, 1) diff 0.5000: reference [0.5, 0.5, 0.5, 0.5] vs [1.0, 0.5, 0.5, 0.5]"),
            "{msg}"
        );
        // Every pixel off by 1/255: all within 2/255, but the mean is 1/255.
        let c = image(40, 50, 0.5 + 1.0 / 255.0);
        assert!(!check_pixels(&a, &c).passed());
        let d = image(40, 50, 0.5 + 0.2 / 255.0);
        let p = check_pixels(&a, &d);
        assert!(p.passed() && p.report("case").is_ok());
        assert_eq!(p.note(), "100.000% within 2/255, mean 0.200/255");
        let e = image(50, 40, 0.5);
        assert_eq!(
            check_pixels(&a, &e).report("case").unwrap_err(),
            "case: image sizes differ"
        );
    }

    #[test]
    fn baked_grids_allow_one_lsb_on_a_thousandth_of_the_nodes() {
        let a = vec![10u8; 3000];
        let mut b = a.clone();
        b[5] = 11;
        b[7] = 9;
        b[9] = 11;
        assert!(check_baked(&a, &b).passed());
        b[11] = 11;
        let c = check_baked(&a, &b);
        assert!(!c.passed());
        assert!(c
            .report("baked density", |i| format!("at {i}"))
            .unwrap_err()
            .starts_with("baked density: 4 of 3000 nodes differ (allowed 3, at most 1 LSB)"));
        let mut d = a.clone();
        d[100] = 12;
        let c = check_baked(&a, &d);
        assert!(!c.passed() && c.off == [100] && c.lsb()[100] == 2);
        // A tiny grid may still differ on one node.
        assert!(check_baked(&[1, 2, 3], &[1, 3, 3]).passed());
    }
}
