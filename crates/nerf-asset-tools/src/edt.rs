//! Exact Euclidean distance transform (Felzenszwalb-Huttenlocher), separable and parallel.
//!
//! Generalized from "distance at the same grid" to "distance at the nodes of another
//! axis-aligned lattice": each 1-D pass takes the lower envelope of the parabolas
//! `(y - x_k)^2 + f_k` rooted at the *source* coordinates `x_k` and evaluates it at the
//! *query* coordinates, so the result is the exact squared distance from every query node to
//! the nearest set source node (anisotropic spacings included). The baker uses it from the
//! occupied density nodes to the distance-grid nodes.

use rayon::prelude::*;

/// Lower envelope of `(y - xs[k])^2 + fs[k]` at every ascending `ys`; infinite `fs` are ignored.
/// `xs` must be ascending. Writes `f64::INFINITY` everywhere when no `fs` is finite.
fn envelope(
    xs: &[f64],
    fs: &[f64],
    ys: &[f64],
    out: &mut [f64],
    v: &mut Vec<usize>,
    z: &mut Vec<f64>,
) {
    v.clear();
    z.clear();
    for (q, &fq) in fs.iter().enumerate() {
        if !fq.is_finite() {
            continue;
        }
        if v.is_empty() {
            v.push(q);
            z.push(f64::NEG_INFINITY);
            continue;
        }
        loop {
            let p = *v.last().unwrap_or(&q);
            let s = ((fq + xs[q] * xs[q]) - (fs[p] + xs[p] * xs[p])) / (2.0 * (xs[q] - xs[p]));
            if s <= *z.last().unwrap_or(&f64::NEG_INFINITY) && v.len() > 1 {
                v.pop();
                z.pop();
            } else {
                v.push(q);
                z.push(s);
                break;
            }
        }
    }
    if v.is_empty() {
        out.iter_mut().for_each(|o| *o = f64::INFINITY);
        return;
    }
    let mut k = 0;
    for (o, &y) in out.iter_mut().zip(ys) {
        while k + 1 < v.len() && z[k + 1] < y {
            k += 1;
        }
        let d = y - xs[v[k]];
        *o = d * d + fs[v[k]];
    }
}

/// Squared Euclidean distance from every query node to the nearest set source node.
///
/// `set` is the source lattice in C order (`[i][j][k]`, shape `src[a].len()`), `src[a]` the
/// ascending source coordinates per axis, `dst[a]` the ascending query coordinates. Returns
/// the squared distances in C order over the query shape (infinite when nothing is set).
pub fn squared_distance(set: &[bool], src: [&[f64]; 3], dst: [&[f64]; 3]) -> Vec<f64> {
    let [sx, sy, sz] = [src[0].len(), src[1].len(), src[2].len()];
    let [qx, qy, qz] = [dst[0].len(), dst[1].len(), dst[2].len()];
    assert_eq!(set.len(), sx * sy * sz, "source lattice size");
    // Pass 1, along z: f1[i][j][c] over the query z coordinates.
    let mut f1 = vec![0.0f64; sx * sy * qz];
    f1.par_chunks_mut(qz).enumerate().for_each_init(
        || (vec![0.0; sz], Vec::new(), Vec::new()),
        |(fs, v, z), (ij, out)| {
            for (k, f) in fs.iter_mut().enumerate() {
                *f = if set[ij * sz + k] { 0.0 } else { f64::INFINITY };
            }
            envelope(src[2], fs, dst[2], out, v, z);
        },
    );
    // Pass 2, along y: f2[i][b][c].
    let mut f2 = vec![0.0f64; sx * qy * qz];
    f2.par_chunks_mut(qy * qz).enumerate().for_each_init(
        || (vec![0.0; sy], vec![0.0; qy], Vec::new(), Vec::new()),
        |(fs, line, v, z), (i, out)| {
            for c in 0..qz {
                for (j, f) in fs.iter_mut().enumerate() {
                    *f = f1[(i * sy + j) * qz + c];
                }
                envelope(src[1], fs, dst[1], line, v, z);
                for (b, &d) in line.iter().enumerate() {
                    out[b * qz + c] = d;
                }
            }
        },
    );
    drop(f1);
    // Pass 3, along x: result[a][b][c].
    let mut f3 = vec![0.0f64; qy * qz * qx];
    f3.par_chunks_mut(qx).enumerate().for_each_init(
        || (vec![0.0; sx], Vec::new(), Vec::new()),
        |(fs, v, z), (bc, out)| {
            for (i, f) in fs.iter_mut().enumerate() {
                *f = f2[i * qy * qz + bc];
            }
            envelope(src[0], fs, dst[0], out, v, z);
        },
    );
    // f3 is [b][c][a]; return C order [a][b][c].
    let mut res = vec![0.0f64; qx * qy * qz];
    res.par_chunks_mut(qy * qz)
        .enumerate()
        .for_each(|(a, out)| {
            for (bc, o) in out.iter_mut().enumerate() {
                *o = f3[bc * qx + a];
            }
        });
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn coords(n: usize, lo: f64, step: f64) -> Vec<f64> {
        (0..n).map(|i| lo + i as f64 * step).collect()
    }

    #[test]
    fn matches_brute_force_on_anisotropic_lattices() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (sx, sy, sz) = (9, 7, 11);
        let src = [
            coords(sx, -1.0, 0.25),
            coords(sy, -0.5, 0.1),
            coords(sz, 0.0, 0.3),
        ];
        let dst = [
            coords(4, -1.2, 0.7),
            coords(5, -0.6, 0.2),
            coords(3, 0.1, 1.1),
        ];
        for density in [0.0, 0.02, 0.3, 1.0] {
            let set: Vec<bool> = (0..sx * sy * sz)
                .map(|_| rng.gen::<f64>() < density)
                .collect();
            let got = squared_distance(
                &set,
                [&src[0], &src[1], &src[2]],
                [&dst[0], &dst[1], &dst[2]],
            );
            for a in 0..4 {
                for b in 0..5 {
                    for c in 0..3 {
                        let mut best = f64::INFINITY;
                        for i in 0..sx {
                            for j in 0..sy {
                                for k in 0..sz {
                                    if set[(i * sy + j) * sz + k] {
                                        let d = (dst[0][a] - src[0][i]).powi(2)
                                            + (dst[1][b] - src[1][j]).powi(2)
                                            + (dst[2][c] - src[2][k]).powi(2);
                                        best = best.min(d);
                                    }
                                }
                            }
                        }
                        let g = got[(a * 5 + b) * 3 + c];
                        assert!(
                            g == best || (g - best).abs() < 1e-9,
                            "density {density} node ({a},{b},{c}): edt {g} brute {best}"
                        );
                    }
                }
            }
        }
    }
}
