//! Hand-written gradients against central finite differences: every MLP layer, the
//! activations and colour path, and the hash grid's scatter-add into the table.
#![allow(clippy::needless_range_loop)] // FD perturbs parameter j of a clone: the index is the point.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use nerf_asset_fit::kernels::{
    AdamConfig, Batch, CpuKernels, DensityTarget, LossWeights, TrainKernels,
};
use nerf_asset_fit::net::{NetShape, Network};

/// A tiny network: 2 levels of 64 rows x 2 features, 4 -> hidden -> 8 spatial, 16 -> 8 -> 4
/// vdep (hidden 8 takes the kernels' fixed-width path, 36 the any-width one).
fn tiny(frozen: bool) -> Network {
    tiny_with(frozen, 8)
}

fn tiny_with(frozen: bool, hidden: usize) -> Network {
    tiny_shaped(frozen, hidden, 2, 64, 5)
}

fn tiny_shaped(
    frozen: bool,
    hidden: usize,
    features: usize,
    table_size: usize,
    fine_res: u32,
) -> Network {
    let shape = NetShape {
        levels: 2,
        table_size,
        features,
        res: vec![3, fine_res],
        spatial_widths: vec![hidden, 8],
        vdep_widths: vec![8, 4],
        viewdir_pos_freq: 2,
    };
    let mut net = Network::new(shape, 1.0, frozen, 7).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // Values of order one, so every path carries gradient.
    net.table
        .iter_mut()
        .for_each(|v| *v = rng.gen_range(-1.0..1.0));
    for l in net
        .spatial
        .iter_mut()
        .chain(net.vdep.iter_mut().filter(|_| !frozen))
    {
        l.b.iter_mut().for_each(|b| *b = rng.gen_range(-0.3..0.3));
    }
    // Keep diffuse + spec below 1, away from the min() of the additive colour mode.
    let s_last = net.spatial.last_mut().unwrap();
    for c in 1..4 {
        s_last.b[c] = -1.2;
    }
    if !frozen {
        let v_last = net.vdep.last_mut().unwrap();
        for c in 0..3 {
            v_last.b[c] = -1.5;
        }
    }
    net
}

fn batch(n: usize) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut b = Batch::default();
    for i in 0..n {
        b.points.push(Vec3::new(
            rng.gen_range(-0.9..0.9),
            rng.gen_range(-0.9..0.9),
            rng.gen_range(-0.9..0.9),
        ));
        let d = Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 0.5);
        b.dirs.push(d.normalize());
        b.density.push(match i % 3 {
            0 => DensityTarget::Exact(rng.gen_range(-1.0..1.0)),
            // Far out of reach, so the one-sided terms are active.
            1 => DensityTarget::AtLeast(5.0),
            _ => DensityTarget::AtMost(-5.0),
        });
        b.colour.push([0.2, 0.5, 0.8]);
        b.colour_weight.push(if i % 4 == 3 { 0.0 } else { 1.0 });
    }
    b
}

const W: LossWeights = LossWeights {
    density: 0.3,
    colour: 1.0,
};

fn loss(net: &Network, b: &Batch) -> f64 {
    CpuKernels::new(net).forward_backward(net, b, &W).loss
}

/// Central difference of the loss in one parameter, set through `at`.
fn fd(net: &Network, b: &Batch, at: &dyn Fn(&mut Network) -> &mut f32) -> f64 {
    fd_eps(net, b, at, 1e-3)
}

fn fd_eps(net: &Network, b: &Batch, at: &dyn Fn(&mut Network) -> &mut f32, eps: f32) -> f64 {
    let mut n = net.clone();
    let x = *at(&mut n);
    *at(&mut n) = x + eps;
    let up = loss(&n, b);
    *at(&mut n) = x - eps;
    let down = loss(&n, b);
    (up - down) / (2.0 * eps as f64)
}

/// f32 forward passes with eps = 1e-3: about 1e-4 of noise on a difference quotient.
fn close(analytic: f32, numeric: f64) -> bool {
    (analytic as f64 - numeric).abs() <= 3e-4 + 2e-2 * numeric.abs()
}

/// A ReLU or a one-sided loss term within eps of its kink spoils a difference quotient;
/// then smaller steps (noisier: 1e-3 absolute) decide.
fn agrees(analytic: f32, numeric: f64, smaller: &dyn Fn(f32) -> f64) -> bool {
    close(analytic, numeric)
        || [3e-4, 1e-4, 3e-5].into_iter().any(|eps| {
            let v = smaller(eps);
            (analytic as f64 - v).abs() <= 1e-3 + 2e-2 * v.abs()
        })
}

fn layer_mut(n: &mut Network, li: usize, n_spatial: usize) -> &mut nerf_asset_fit::net::Dense {
    if li < n_spatial {
        &mut n.spatial[li]
    } else {
        &mut n.vdep[li - n_spatial]
    }
}

fn check_network(frozen: bool, hidden: usize) {
    let net = tiny_with(frozen, hidden);
    let b = batch(24);
    let mut k = CpuKernels::new(&net);
    k.forward_backward(&net, &b, &W);
    let g = k.mlp_grad().to_vec();
    let mut off = 0;
    let n_spatial = net.spatial.len();
    for li in 0..net.spatial.len() + net.vdep.len() {
        let (nw, nb) = {
            let mut c = net.clone();
            let l = layer_mut(&mut c, li, n_spatial);
            (l.w.len(), l.b.len())
        };
        let mut nonzero = 0;
        for j in 0..nw + nb {
            let num = fd(&net, &b, &|n: &mut Network| {
                let l = layer_mut(n, li, n_spatial);
                if j < nw {
                    &mut l.w[j]
                } else {
                    &mut l.b[j - nw]
                }
            });
            let ana = g[off + j];
            assert!(
                agrees(ana, num, &|eps| fd_eps(
                    &net,
                    &b,
                    &|n: &mut Network| {
                        let l = layer_mut(n, li, n_spatial);
                        if j < nw {
                            &mut l.w[j]
                        } else {
                            &mut l.b[j - nw]
                        }
                    },
                    eps
                )),
                "layer {li} param {j}: analytic {ana} vs numeric {num}"
            );
            nonzero += (ana != 0.0) as usize;
        }
        if !(frozen && li >= n_spatial) {
            assert!(
                nonzero > (nw + nb) / 4,
                "layer {li}: only {nonzero} nonzero"
            );
        }
        off += nw + nb;
    }
    // The encoding: every table value, touched or not.
    let tg = k.table_grad(&net).to_vec();
    let mut touched = 0;
    for j in 0..net.table.len() {
        let num = fd(&net, &b, &|n: &mut Network| &mut n.table[j]);
        assert!(
            agrees(tg[j], num, &|eps| fd_eps(
                &net,
                &b,
                &|n: &mut Network| &mut n.table[j],
                eps
            )),
            "table value {j}: analytic {} vs numeric {num}",
            tg[j]
        );
        touched += (tg[j] != 0.0) as usize;
    }
    assert!(touched > 40, "only {touched} table values have gradient");
}

#[test]
fn gradients_match_finite_differences_lit() {
    check_network(false, 8);
    check_network(false, 36);
}

#[test]
fn gradients_match_finite_differences_unlit_frozen_vdep() {
    check_network(true, 8);
}

#[test]
fn lazy_adam_moves_only_touched_rows_and_frozen_vdep_stays() {
    let mut net = tiny(true);
    let before = net.clone();
    let b = batch(3);
    let mut k = CpuKernels::new(&net);
    k.forward_backward(&net, &b, &W);
    let tg = k.table_grad(&net).to_vec();
    k.adam_step(&mut net, &Default::default(), 1e-2);
    let f = net.shape.features;
    for r in 0..net.table.len() / f {
        let touched = tg[r * f..(r + 1) * f].iter().any(|&g| g != 0.0);
        let moved = net.table[r * f..(r + 1) * f] != before.table[r * f..(r + 1) * f];
        if !touched {
            assert!(!moved, "row {r} moved without gradient");
        }
    }
    assert_ne!(net.table, before.table);
    assert_eq!(net.vdep, before.vdep, "the frozen vdep MLP must not move");
    assert_ne!(net.spatial, before.spatial);
    assert!(
        k.table_grad(&net).iter().all(|&g| g == 0.0),
        "gradients cleared"
    );
}

/// The lazy Adam's rows (four features at a time are updated as one vector) are the textbook
/// update of every element, to the bit, over several steps; the hashed 4096-row level has
/// hundreds of touched rows, several of the update's prefetch batches.
#[test]
fn lazy_adam_rows_are_the_textbook_update() {
    for (features, table_size, fine_res) in [(2, 64, 5), (4, 64, 5), (8, 64, 5), (4, 4096, 33)] {
        let mut net = tiny_shaped(false, 8, features, table_size, fine_res);
        let cfg = AdamConfig::default();
        let n = net.table.len();
        let (mut m, mut v) = (vec![0f32; n], vec![0f32; n]);
        let mut expect = net.table.clone();
        let mut k = CpuKernels::new(&net);
        for t in 1..=3 {
            let b = batch(100 + t);
            k.forward_backward(&net, &b, &W);
            let g = k.table_grad(&net).to_vec();
            let (bc1, bc2) = (
                1.0 - cfg.beta1.powi(t as i32),
                1.0 - cfg.beta2.powi(t as i32),
            );
            for r in 0..n / features {
                let row = r * features..(r + 1) * features;
                if g[row.clone()].iter().all(|&x| x == 0.0) {
                    continue; // lazy: an untouched row keeps its moments
                }
                for i in row {
                    m[i] = cfg.beta1 * m[i] + (1.0 - cfg.beta1) * g[i];
                    v[i] = cfg.beta2 * v[i] + (1.0 - cfg.beta2) * g[i] * g[i];
                    expect[i] -= 1e-2 * (m[i] / bc1) / ((v[i] / bc2).sqrt() + cfg.eps);
                }
            }
            k.adam_step(&mut net, &cfg, 1e-2);
            assert!(
                net.table == expect,
                "features {features}, table {table_size}, step {t}: the table differs from the \
                 textbook Adam"
            );
        }
    }
}

#[test]
fn a_step_is_the_same_bits_on_one_or_two_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut net = tiny(false);
            let b = batch(1000);
            let mut k = CpuKernels::new(&net);
            let mut losses = Vec::new();
            for _ in 0..3 {
                losses.push(k.forward_backward(&net, &b, &W).loss);
                k.adam_step(&mut net, &Default::default(), 1e-2);
            }
            (net, losses)
        })
    };
    let (a, la) = run(1);
    let (b, lb) = run(2);
    assert_eq!(la, lb);
    assert!(a == b, "parameters differ between 1 and 2 threads");
    assert!(la[2] < la[0], "three steps lower the loss: {la:?}");
}

/// `adam_step` scatters each level just before it updates it; reading the gradient first
/// (`table_grad` scatters it all) and two backward passes before one update must give the
/// same bits.
#[test]
fn the_update_scatters_as_the_gradient_reads() {
    let run = |read_first: bool, passes: usize| {
        let mut net = tiny(false);
        let mut k = CpuKernels::new(&net);
        for t in 0..3 {
            for p in 0..passes {
                k.forward_backward(&net, &batch(200 + 10 * t + p), &W);
            }
            if read_first {
                assert!(k.table_grad(&net).iter().any(|&g| g != 0.0));
            }
            k.adam_step(&mut net, &Default::default(), 1e-2);
        }
        net
    };
    for passes in [1, 2] {
        let (fused, read) = (run(false, passes), run(true, passes));
        assert!(
            fused == read,
            "{passes} passes a step: the fused update differs"
        );
    }
    // Two passes before one update add their gradients.
    let net = tiny(false);
    let grad = |batches: &[Batch]| {
        let mut k = CpuKernels::new(&net);
        for b in batches {
            k.forward_backward(&net, b, &W);
        }
        k.table_grad(&net)
    };
    let (b1, b2) = (batch(200), batch(201));
    let (g1, g2) = (
        grad(std::slice::from_ref(&b1)),
        grad(std::slice::from_ref(&b2)),
    );
    let both = grad(&[b1, b2]);
    // Not bit-equal: the two-pass sum adds the second pass's terms one by one onto the
    // first's total; a lost or misapplied pass is off by about a whole pass's gradient.
    for (j, ((a, b), ab)) in g1.iter().zip(&g2).zip(&both).enumerate() {
        assert!(
            (a + b - ab).abs() <= 1e-3 * (a.abs() + b.abs()) + 1e-12,
            "value {j}: {a} + {b} != {ab}"
        );
    }
    assert!(g1.iter().zip(&g2).any(|(a, b)| *a != 0.0 && *b != 0.0));
}
