//! K-fold cross-validation and the bootstrap of the identification, in parallel.
//! Fold assignment and each replicate's resample come from seeded streams, and the
//! results are collected in index order: the same for any number of threads.

use super::Settings;
use super::thresholds::{BOOT_RATIO_RANGE, CHI2_RANGE, OVERFIT_RATIO};
use super::verify::{self, Table4};
pub use crate::dataset::fit_json::CvAggregate;
pub use crate::dataset::fit_tables::{FoldResult, Replicate};
use crate::identify::{self, FitOptions, FitOutcome, Observation, Problem};
use crate::machine::Machine;
use crate::progress::Progress;
use crate::rng::{self, streams};
use rand::Rng;
use rand::seq::SliceRandom;
use rayon::prelude::*;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ParamBootstrap {
    pub name: String,
    pub mean: f64,
    pub std: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    /// The linearised (covariance) standard deviation of the full fit.
    pub covariance_std: f64,
    /// std / covariance_std.
    pub ratio: f64,
    /// The ratio is outside [`BOOT_RATIO_RANGE`].
    pub flagged: bool,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BootstrapSummary {
    pub replicates: usize,
    pub converged: usize,
    /// Replicates left out of the statistics, with their reason.
    pub failed: Vec<(usize, String)>,
    pub params: Vec<ParamBootstrap>,
}

/// Fold of each identify pose: a seeded shuffle dealt round-robin into `k` folds.
pub fn fold_assignment(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng::stream(seed, streams::FOLDS));
    let mut fold = vec![0; n];
    for (rank, &i) in order.iter().enumerate() {
        fold[i] = rank % k.max(1);
    }
    fold
}

fn weighted_chi2(r: &[[f64; 6]], sigma: &[f64; 6]) -> f64 {
    r.iter().flat_map(|e| e.iter().zip(sigma).map(|(v, s)| (v / s).powi(2))).sum()
}

pub fn cross_validate(
    machine: &Machine,
    ident: &[Observation],
    settings: &Settings,
    progress: &dyn Progress,
) -> Vec<FoldResult> {
    let k = settings.folds;
    if k < 2 {
        return Vec::new();
    }
    let fold = fold_assignment(ident.len(), k, settings.seed);
    let nominal = settings.start.clone().unwrap_or_else(|| machine.nominal());
    (0..k)
        .into_par_iter()
        .map(|f| {
            let train: Vec<Observation> =
                ident.iter().zip(&fold).filter(|(_, g)| **g != f).map(|(o, _)| o.clone()).collect();
            let test: Vec<Observation> =
                ident.iter().zip(&fold).filter(|(_, g)| **g == f).map(|(o, _)| o.clone()).collect();
            let mut out = FoldResult {
                fold: f,
                n_train: train.len(),
                n_test: test.len(),
                termination: String::new(),
                converged: false,
                iterations: 0,
                reduced_chi2: f64::NAN,
                test_chi2_per_residual: f64::NAN,
                test_position_mean: f64::NAN,
                test_position_max: f64::NAN,
                test_orientation_mean: f64::NAN,
                test_orientation_max: f64::NAN,
            };
            let fit = Problem::new(machine, &train, settings.free.clone(), settings.sigma)
                .and_then(|p| identify::identify(&p, &nominal, &settings.lm));
            match fit {
                Err(e) => out.termination = format!("error: {e}"),
                Ok(fit) => {
                    let r = identify::residuals(machine, &fit.params, &test);
                    out.test_chi2_per_residual = weighted_chi2(&r, &settings.sigma) / (6 * r.len().max(1)) as f64;
                    let s = verify::stats(&super::axes_unmeasured(&test, r));
                    out.termination = fit.termination.as_str().into();
                    out.converged = fit.converged();
                    out.iterations = fit.iterations;
                    out.reduced_chi2 = fit.reduced_chi2;
                    out.test_position_mean = s.position_mean;
                    out.test_position_max = s.position_max;
                    out.test_orientation_mean = s.orientation_mean;
                    out.test_orientation_max = s.orientation_max;
                }
            }
            progress.step();
            out
        })
        .collect()
}

pub fn aggregate(folds: &[FoldResult], in_sample: &Table4) -> Option<CvAggregate> {
    if folds.is_empty() {
        return None;
    }
    let ok: Vec<&FoldResult> = folds.iter().filter(|f| f.test_position_mean.is_finite()).collect();
    let pos: Vec<f64> = ok.iter().map(|f| f.test_position_mean).collect();
    let ori: Vec<f64> = ok.iter().map(|f| f.test_orientation_mean).collect();
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let (pm, om) = (mean(&pos), mean(&ori));
    let position_ratio = pm / in_sample.after.position_mean;
    let orientation_ratio = om / in_sample.after.orientation_mean;
    Some(CvAggregate {
        folds: folds.len(),
        converged: folds.iter().filter(|f| f.converged).count(),
        position_mean: pm,
        position_spread: verify::std(&pos),
        orientation_mean: om,
        orientation_spread: verify::std(&ori),
        in_sample_position_mean: in_sample.after.position_mean,
        in_sample_orientation_mean: in_sample.after.orientation_mean,
        position_ratio,
        orientation_ratio,
        overfitting: position_ratio > OVERFIT_RATIO || orientation_ratio > OVERFIT_RATIO,
    })
}

pub fn bootstrap(
    machine: &Machine,
    ident: &[Observation],
    full: &FitOutcome,
    settings: &Settings,
    progress: &dyn Progress,
) -> Vec<Replicate> {
    let n = ident.len();
    // A replicate starts at the full fit's solution, where its rows are the full fit's
    // rows (linearised once here, gathered per replicate), and with the full fit's
    // last lambda: the start is at the minimum of a problem next to its own, where
    // Gauss-Newton steps are good from the first (Nielsen's rule would otherwise take
    // two or three iterations to shrink a fresh lambda's damping of the weak
    // directions). The replicate converges to the same tolerances.
    let lm = FitOptions { lambda0: Some(warm_lambda(full, &settings.lm)), ..settings.lm.clone() };
    let at_full = Problem::new(machine, ident, full.free.clone(), settings.sigma)
        .ok()
        .filter(|_| settings.loss == crate::identify::robust::Loss::None)
        .map(|p| p.linearise(&full.params));
    (0..settings.bootstrap)
        .into_par_iter()
        .map(|r| {
            let mut rng = rng::stream(settings.seed, streams::REPLICATES + r as u64);
            let pick: Vec<usize> = (0..n).map(|_| rng.random_range(0..n)).collect();
            let sample: Vec<Observation> = pick.iter().map(|&i| ident[i].clone()).collect();
            // From the full fit's solution, which is already checked identifiable:
            // the resample is the same design with repeats, so the check is skipped.
            let out = match Problem::new(machine, &sample, full.free.clone(), settings.sigma) {
                Err(e) => Replicate {
                    replicate: r,
                    termination: format!("error: {e}"),
                    converged: false,
                    iterations: 0,
                    reduced_chi2: f64::NAN,
                    values: vec![f64::NAN; full.free.len()],
                },
                Ok(p) => {
                    let fit = if let Some(lin) = &at_full {
                        identify::solve_from(&p, &full.params, lin.gather(&pick), &lm)
                    } else if settings.loss == crate::identify::robust::Loss::None {
                        identify::solve(&p, &full.params, &lm)
                    } else {
                        match identify::robust::fit_with_loss(
                            machine,
                            &sample,
                            &full.free,
                            settings.sigma,
                            &full.params,
                            &lm,
                            settings.loss,
                        ) {
                            Ok((f, _)) => f,
                            Err(_) => identify::solve(&p, &full.params, &lm),
                        }
                    };
                    Replicate {
                        replicate: r,
                        termination: fit.termination.as_str().into(),
                        converged: fit.converged(),
                        iterations: fit.iterations,
                        reduced_chi2: fit.reduced_chi2,
                        values: fit.identified,
                    }
                }
            };
            progress.step();
            out
        })
        .collect()
}

/// The lambda a replicate starts with: the full fit's last, never above the rule's
/// own start (or the user's).
pub(super) fn warm_lambda(full: &FitOutcome, lm: &FitOptions) -> f64 {
    let fresh = lm.lambda_start();
    if full.lambda.is_finite() { full.lambda.clamp(1e-15, fresh) } else { fresh }
}

/// Percentile by linear interpolation between order statistics (numpy's default).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    crate::stats::quantile_sorted(sorted, p)
}

/// `scale`: the factor of the covariance std the bootstrap is judged against
/// ([`FitReport::std_scale`](super::FitReport): sqrt(chi2) where that is far from 1
/// in least squares; 1 for a robust loss, whose sandwich has the scatter already).
pub fn summarise(replicates: &[Replicate], full: &FitOutcome, scale: f64) -> Option<BootstrapSummary> {
    if replicates.is_empty() {
        return None;
    }
    let good: Vec<&Replicate> = replicates.iter().filter(|r| r.usable()).collect();
    let failed = replicates.iter().filter(|r| !r.usable()).map(|r| (r.replicate, r.termination.clone())).collect();
    // Against the covariance scaled by the reduced chi2 when that is far from 1 (real
    // data whose model error dwarfs the tracker's noise): the bootstrap measures the
    // scatter the poses show, which the unscaled covariance misses by sqrt(chi2).
    let params = full
        .names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let mut v: Vec<f64> = good.iter().map(|r| r.values[c]).collect();
            v.sort_by(f64::total_cmp);
            let mean = if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
            let std = verify::std(&v);
            let ratio = std / (full.std[c] * scale);
            ParamBootstrap {
                name: name.clone(),
                mean,
                std,
                ci_low: percentile(&v, 0.025),
                ci_high: percentile(&v, 0.975),
                covariance_std: full.std[c] * scale,
                ratio,
                flagged: !(ratio >= BOOT_RATIO_RANGE.0 && ratio <= BOOT_RATIO_RANGE.1),
            }
        })
        .collect();
    Some(BootstrapSummary { replicates: replicates.len(), converged: good.len(), failed, params })
}

/// sqrt(reduced chi2) where it is outside [`CHI2_RANGE`], else 1: the factor of the
/// covariance std that the report gives beside it ("scaled by the reduced chi2").
pub fn scaled_std_factor(fit: &FitOutcome) -> f64 {
    let c = fit.reduced_chi2;
    if (CHI2_RANGE.0..=CHI2_RANGE.1).contains(&c) || !c.is_finite() { 1.0 } else { c.sqrt() }
}
