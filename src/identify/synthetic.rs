//! Observations made up from known parameters, directly in the model frame: for
//! tests and benchmarks of the identification without the measurement chain, and
//! for the simulator's poses.

use super::Observation;
use crate::kinematics;
use crate::machine::{Machine, Sigma};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Axis values rounded as a CNC log prints them (4 decimals), so that the truth is
/// computed from exactly the values written.
pub fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// `n` joint vectors drawn uniformly inside `strokes`.
pub fn random_joints(strokes: &[(f64, f64)], n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| strokes.iter().map(|&(lo, hi)| round4(if hi > lo { rng.random_range(lo..=hi) } else { lo })).collect())
        .collect()
}

fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    let z: f64 = StandardNormal.sample(rng);
    z * sigma
}

/// Observations computed directly in the model frame from known parameters, with
/// optional Gaussian noise of `sigma` on each pose component (the tool axis is
/// perturbed component-wise, as the weights assume). For tests and benchmarks of the
/// identification without the measurement chain.
pub fn model_frame_observations(
    machine: &Machine,
    truth: &[f64],
    qs: &[Vec<f64>],
    sigma: Option<&Sigma>,
    rng: &mut ChaCha8Rng,
) -> Vec<Observation> {
    let chain = kinematics::Chain::new(machine, truth);
    qs.iter()
        .map(|q| {
            let mut y = chain.pose(q);
            if let Some(s) = sigma {
                for r in 0..6 {
                    y[r] += gauss(rng, s[r]);
                }
            }
            Observation { q: q.clone(), y, std: None, rot: None, axes: None, cov: None }
        })
        .collect()
}
