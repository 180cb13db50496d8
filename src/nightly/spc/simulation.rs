//! What-if runs of the drift charts on simulated nights: a reference from baseline
//! draws of a known covariance, nights judged against it, with a shift or a ramp
//! added. What the charts' false-alarm rates and detection delays are measured with
//! (tests/drift_charts.rs, benches/drift.rs, docs/validation.md "Drift"), and what a
//! user can run to see how a machine's own covariance would be charted.

use super::{Judgement, Reference, draw, judge, reference, rows};
use nalgebra::{DMatrix, DVector};

/// A covariance of 16 parameters like compound5's, as the simulations use it: stds over
/// three decades, a factor model with two pairs correlated to |rho| near 0.98.
pub fn example_covariance(seed: u64) -> DMatrix<f64> {
    use rand::Rng;
    let p = 16;
    let mut rng = crate::rng::stream(seed, 99);
    let mut f = DMatrix::<f64>::zeros(p, 3);
    for i in 0..p {
        for k in 0..3 {
            f[(i, k)] = rng.random_range(-1.0..1.0);
        }
    }
    // pairs (0, 1) and (5, 9) nearly collinear
    for k in 0..3 {
        f[(1, k)] = f[(0, k)];
        f[(9, k)] = -f[(5, k)];
    }
    let mut r = &f * f.transpose();
    for i in 0..p {
        r[(i, i)] += if i == 1 || i == 9 { 0.05 } else { 0.6 };
    }
    let d: Vec<f64> = (0..p).map(|i| 10f64.powf(-3.0 + 3.0 * i as f64 / p as f64) / r[(i, i)].sqrt()).collect();
    DMatrix::from_fn(p, p, |i, j| r[(i, j)] * d[i] * d[j])
}

/// A reference from `n` baseline draws of N(0, sigma) (the
/// model covariance the truth), and the Cholesky factor to draw nights with.
pub fn simulated_reference(sigma: &DMatrix<f64>, n: usize, seed: u64) -> Option<(Reference, DMatrix<f64>)> {
    let l = sigma.clone().cholesky()?.l();
    let mut rng = crate::rng::stream(seed, 1);
    let base: Vec<(String, Vec<f64>)> =
        (0..n).map(|i| (format!("b{i}"), draw(&l, &mut rng).iter().copied().collect())).collect();
    let names: Vec<String> = (0..sigma.nrows()).map(|i| format!("p{i}")).collect();
    Some((reference(&names, &base, &rows(sigma), 365.0, seed).ok()?, l))
}

/// `count` nights of N(0, L L') plus `shift(t)` (t from 0),
/// judged against `r`.
pub fn simulated_nights(
    r: &Reference,
    l: &DMatrix<f64>,
    count: usize,
    seed: u64,
    shift: impl Fn(usize) -> DVector<f64>,
) -> Vec<Judgement> {
    let mut rng = crate::rng::stream(seed, 2);
    let xs: Vec<Vec<f64>> = (0..count).map(|t| (draw(l, &mut rng) + shift(t)).iter().copied().collect()).collect();
    judge(r, &xs).unwrap_or_default()
}
