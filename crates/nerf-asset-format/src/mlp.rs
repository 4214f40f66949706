//! MLP weight (un)packing between the stored 4x4-block order and logical row-major `W[in][out]`.
//!
//! SEMANTICS.md section 3. Under `Readme` the stored array is a row-major
//! `(n_in/4, n_out/4, 4, 4)` tensor; under `ImporterTransposed` it is the same formula applied
//! to the transpose (`d1 = n_out`, `d2 = n_in`), which is how the reference importer unpacks.

use serde::{Deserialize, Serialize};

/// SEMANTICS.md section 3 `weight_layout` [convention].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightLayout {
    #[default]
    Readme,
    ImporterTransposed,
}

impl WeightLayout {
    pub const ALL: [WeightLayout; 2] = [WeightLayout::Readme, WeightLayout::ImporterTransposed];
}

/// Index into the stored array of logical `W[i][o]`. `n_in` and `n_out` must be multiples of 4.
#[inline]
pub fn stored_index(layout: WeightLayout, n_in: usize, n_out: usize, i: usize, o: usize) -> usize {
    // The readme formula over a (d1, d2) matrix whose element (r, c) is stored at
    // ((r/4 * (d2/4) + c/4) * 4 + r%4) * 4 + c%4.
    let (r, c, d2) = match layout {
        WeightLayout::Readme => (i, o, n_out),
        WeightLayout::ImporterTransposed => (o, i, n_in),
    };
    ((r / 4 * (d2 / 4) + c / 4) * 4 + r % 4) * 4 + c % 4
}

/// Stored (packed) weights to logical row-major `W[i * n_out + o]`.
///
/// Panics if `stored.len() != n_in * n_out` or a size is not a multiple of 4; callers pass
/// validated layers (validation reports those cases as errors first).
pub fn unpack(layout: WeightLayout, stored: &[f32], n_in: usize, n_out: usize) -> Vec<f32> {
    assert_eq!(
        stored.len(),
        n_in * n_out,
        "weight length must be n_in * n_out"
    );
    assert!(
        n_in.is_multiple_of(4) && n_out.is_multiple_of(4),
        "layer sizes must be multiples of 4"
    );
    let mut logical = vec![0.0; n_in * n_out];
    for i in 0..n_in {
        for o in 0..n_out {
            logical[i * n_out + o] = stored[stored_index(layout, n_in, n_out, i, o)];
        }
    }
    logical
}

/// Logical row-major `W[i * n_out + o]` to stored (packed) order: the inverse of [`unpack`].
pub fn pack(layout: WeightLayout, logical: &[f32], n_in: usize, n_out: usize) -> Vec<f32> {
    assert_eq!(
        logical.len(),
        n_in * n_out,
        "weight length must be n_in * n_out"
    );
    assert!(
        n_in.is_multiple_of(4) && n_out.is_multiple_of(4),
        "layer sizes must be multiples of 4"
    );
    let mut stored = vec![0.0; n_in * n_out];
    for i in 0..n_in {
        for o in 0..n_out {
            stored[stored_index(layout, n_in, n_out, i, o)] = logical[i * n_out + o];
        }
    }
    stored
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spec's numpy snippet, transcribed literally: reshape (d1/4, d2/4, 4, 4),
    /// transpose (0, 2, 1, 3), reshape (d1, d2).
    fn numpy_reshape(stored: &[f32], d1: usize, d2: usize) -> Vec<f32> {
        let mut out = vec![0.0; d1 * d2];
        for a in 0..d1 / 4 {
            for b in 0..d2 / 4 {
                for c in 0..4 {
                    for d in 0..4 {
                        let src = ((a * (d2 / 4) + b) * 4 + c) * 4 + d;
                        // transposed axes (a, c, b, d) -> row a*4+c, column b*4+d
                        out[(a * 4 + c) * d2 + b * 4 + d] = stored[src];
                    }
                }
            }
        }
        out
    }

    #[test]
    fn readme_layout_matches_the_spec_snippet() {
        let (n_in, n_out) = (8, 12);
        let stored: Vec<f32> = (0..n_in * n_out).map(|v| v as f32).collect();
        assert_eq!(
            unpack(WeightLayout::Readme, &stored, n_in, n_out),
            numpy_reshape(&stored, n_in, n_out)
        );
    }

    #[test]
    fn importer_layout_is_the_snippet_on_the_transpose() {
        let (n_in, n_out) = (8, 12);
        let stored: Vec<f32> = (0..n_in * n_out).map(|v| v as f32).collect();
        let t = numpy_reshape(&stored, n_out, n_in); // W^T[o][i]
        let w = unpack(WeightLayout::ImporterTransposed, &stored, n_in, n_out);
        for i in 0..n_in {
            for o in 0..n_out {
                assert_eq!(w[i * n_out + o], t[o * n_in + i]);
            }
        }
    }

    #[test]
    fn pack_inverts_unpack() {
        let stored: Vec<f32> = (0..32 * 24).map(|v| v as f32 * 0.5).collect();
        for layout in WeightLayout::ALL {
            let w = unpack(layout, &stored, 32, 24);
            assert_eq!(pack(layout, &w, 32, 24), stored);
        }
    }
}
