//! Identification that finds gross errors, names them and rejects them: fit, take the
//! pose with the largest externally studentized statistic, and if it exceeds the
//! threshold (a family-wise error `alpha` over the poses, Bonferroni) reject it and
//! refit from the current solution; repeat. More rejections than `max_fraction` of the
//! poses stop with an error: then the model or the sigmas do not describe the session.
//!
//! A pose is gross when it stands out from the others, not only from the model's
//! distribution of the statistic: its sqrt must also lie beyond Tukey's far fence of
//! the session's own statistics, `Q3 + 3 IQR`. Where the model fits, the fence lies
//! below the threshold and changes nothing; where the model's own misfit is spread
//! over every pose (backlash, compliance, encoder errors the model lacks), the
//! statistics spread with it and the worst of them are not taken for gross errors:
//! rejecting them would make the held-out error worse. The statistics are studentized,
//! so none of this depends on the scale of the sigmas.
//!
//! A refit starts from the last solution, so that a rejection costs a couple of
//! iterations, not a fit from nominal.

use super::diagnostics::{self, PoseStats};
use super::{FitOptions, FitOutcome, IdentifyError, Observation, Problem};
use crate::machine::{Machine, Sigma};

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RejectOptions {
    /// Reject gross errors at all.
    pub enabled: bool,
    /// Family-wise error of the test over the poses.
    pub alpha: f64,
    /// More rejections than this share of the poses is a data error.
    pub max_fraction: f64,
}

impl Default for RejectOptions {
    fn default() -> Self {
        RejectOptions { enabled: true, alpha: 0.001, max_fraction: 0.1 }
    }
}

/// A pose beyond this multiple of the threshold in the robust fit is set aside before
/// the search one at a time.
const FAR: f64 = 2.0;

/// One rejected pose.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Rejection {
    /// Index into the observations given.
    pub index: usize,
    /// sqrt of the externally studentized pose statistic when it was rejected.
    pub studentized: f64,
    /// sqrt of the threshold it exceeded.
    pub threshold: f64,
}

#[derive(Debug, Clone)]
pub struct RobustFit {
    /// The final fit, on the kept poses.
    pub fit: FitOutcome,
    /// The fit of all poses, before any rejection.
    pub first: FitOutcome,
    /// Indices of the kept observations, in order.
    pub kept: Vec<usize>,
    pub rejected: Vec<Rejection>,
    /// Statistics of every observation given: in the final fit, or (rejected) as a
    /// prediction of it.
    pub stats: Vec<PoseStats>,
    /// sqrt of the final threshold of the pose statistic.
    pub threshold: f64,
    /// The residual covariance the poses were judged with.
    pub covariance: diagnostics::ResidualCovariance,
    /// Poses of the final fit beyond the threshold but within the spread of the others
    /// (the fence): the model's misfit, kept.
    pub within_spread: usize,
}

/// Tukey's far fence `Q3 + 3 IQR` of the sqrt of the statistics `q` (finite ones).
pub fn far_fence(q: &[f64]) -> f64 {
    let mut v: Vec<f64> = q.iter().filter(|x| x.is_finite()).map(|x| x.max(0.0).sqrt()).collect();
    if v.len() < 4 {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| crate::stats::quantile_sorted(&v, p);
    let (q1, q3) = (at(0.25), at(0.75));
    q3 + 3.0 * (q3 - q1)
}

/// The search for gross errors takes at most this many rounds per pose (and one).
pub const SEARCH_ROUNDS_PER_POSE: usize = 3;

/// Identify with rejection of gross errors (or, with `reject.enabled == false`, just
/// identify and diagnose). The identifiability of the free parameters is the caller's
/// to check (`identifiability::analyse`): the refits here skip it.
///
/// The poses the search rejects must also predict the others worse: a gross error
/// pulls the fit away from what the other poses show, while a pose that stands out
/// because the model errs most where it was measured (a compliance or a scale error
/// at the edge of the workspace) carries what its neighbours share. Where a fit with
/// the rejected poses predicts the kept ones better (cross-validated,
/// [`rejection_predicts_better`]), they are the model's misfit: all of them are kept,
/// counted in `within_spread`. So too where they are more than `max_fraction`: the
/// refusal is for gross errors, not for a model that errs at the edges.
pub fn identify(
    machine: &Machine,
    obs: &[Observation],
    free: &[usize],
    sigma: Sigma,
    start: &[f64],
    opts: &FitOptions,
    reject: &RejectOptions,
) -> Result<RobustFit, IdentifyError> {
    let refit = Refit { machine, obs, free, sigma, opts };
    let keep_all = RejectOptions { enabled: false, ..*reject };
    let keeping = || -> Result<RobustFit, IdentifyError> {
        let mut all = search(&refit, start, &keep_all, &mut Vec::new())?;
        let thr = all.threshold.powi(2);
        all.within_spread = all.stats.iter().filter(|s| s.external > thr).count();
        Ok(all)
    };
    // the poses the search would reject, also where they are more than it may
    let mut proposed = Vec::new();
    match search(&refit, start, reject, &mut proposed) {
        Ok(found) => {
            let rejected: Vec<usize> = found.rejected.iter().map(|r| r.index).collect();
            if rejected.is_empty() || rejection_predicts_better(&refit, &rejected, &found) {
                return Ok(found);
            }
            keeping()
        }
        // too many to reject: a refusal only if they are gross errors, not a misfit
        // every fit of the others shares
        Err(refusal @ IdentifyError::TooManyRejected { .. }) => {
            let all = keeping()?;
            if rejection_predicts_better(&refit, &proposed, &all) { Err(refusal) } else { Ok(all) }
        }
        Err(e) => Err(e),
    }
}

/// Folds of the check that a rejection predicts better.
const REJECTION_FOLDS: usize = 5;

/// Whether the poses are predicted at least as well without the rejected ones: every
/// pose, rejected or kept, in one of 5 folds (by its index), each fold predicted by a
/// fit of the other folds' poses once without the rejected ones and once with them.
/// Paired (the same folds, the same poses predicted), so the noise of the poses
/// mostly cancels and what is left is what the rejected poses do to the fit. A pose's
/// score is its weighted squared residual, at most the rejection threshold (times
/// the fit's scale): a pose both fits put beyond it counts the same for both, so a
/// gross error is not judged by how far a fit misses it. The rejected poses are
/// predicted too: those that stand out because the model errs where they were
/// measured are predicted better by a fit of the others like them.
fn rejection_predicts_better(refit: &Refit, rejected: &[usize], found: &RobustFit) -> bool {
    let rejected: Vec<bool> = (0..refit.obs.len()).map(|i| rejected.contains(&i)).collect();
    let cap = found.threshold.powi(2) * diagnostics::scale(&found.fit);
    let (mut without, mut with) = (0.0, 0.0);
    for f in 0..REJECTION_FOLDS {
        let test: Vec<usize> = (0..refit.obs.len()).filter(|i| i % REJECTION_FOLDS == f).collect();
        let train_with: Vec<usize> = (0..refit.obs.len()).filter(|i| i % REJECTION_FOLDS != f).collect();
        let train: Vec<usize> = train_with.iter().copied().filter(|&i| !rejected[i]).collect();
        if test.is_empty() {
            continue;
        }
        let held: Vec<Observation> = test.iter().map(|&i| refit.obs[i].clone()).collect();
        let Ok(predict) = Problem::for_prediction(refit.machine, &held, refit.free.to_vec(), refit.sigma) else {
            return true;
        };
        for (poses, total) in [(&train, &mut without), (&train_with, &mut with)] {
            // a fold too small to fit says nothing either way
            let Ok(fit) = refit.solve(poses, &found.fit.params) else {
                return true;
            };
            let rw = predict.linearise(&fit.params).rw;
            *total += rw.as_slice().chunks(6).map(|b| b.iter().map(|v| v * v).sum::<f64>().min(cap)).sum::<f64>();
        }
    }
    without <= with || !with.is_finite()
}

/// [`identify`]'s search for gross errors in the poses of `given`, from `start`.
/// Where it stops with `TooManyRejected`, `proposed` holds the poses it would reject.
// Long: the rounds of the search share the poses kept and rejected, the fit and the bound; its pieces (set_aside_far, Refit) are out already.
fn search(
    given: &Refit,
    start: &[f64],
    reject: &RejectOptions,
    proposed: &mut Vec<usize>,
) -> Result<RobustFit, IdentifyError> {
    let Refit { machine, obs, free, sigma, opts } = *given;
    let problem = Problem::new(machine, obs, free.to_vec(), sigma)?;
    // the caller has checked that the poses determine the parameters
    let first = super::solve(&problem, start, opts);
    // A refit starts next to its solution: the poses change by a few, and with them
    // the parameters by about a standard deviation. The start's damping (lambda0 of
    // the diagonal) is meant for a start far away; here it would slow the directions
    // the correlated parameters leave weakly determined (|rho| to 0.975: eigenvalues
    // of 1e-3 of the scaled normal matrix) to a few tenths per iteration. Starting
    // nearly undamped, a refit takes the Gauss-Newton steps (measured: 2-3 instead of
    // 7 iterations); a step that does not lower chi2 still raises the damping.
    let warm = FitOptions { lambda0: Some(1e-9), ..opts.clone() };
    let opts = &warm;
    let mut fit = first.clone();
    let mut kept: Vec<usize> = (0..obs.len()).collect();
    let mut rejected = Vec::new();
    let most = (reject.max_fraction * obs.len() as f64).floor() as usize;
    let refit = Refit { machine, obs, free, sigma, opts };
    // (the diagnosis of the first fit, kept for the search below when it is clean)
    let mut diagnosed = None;
    let suspicious = reject.enabled
        && (first.reduced_chi2 > 2.0 || {
            let (stats, cov) = diagnostics::diagnose_with(&problem, &first, false);
            let thr = diagnostics::threshold(reject.alpha, obs.len(), cov.dof, cov.k);
            let far = stats.iter().any(|s| s.external > thr);
            diagnosed = Some((stats, cov));
            far
        });
    if suspicious {
        let far = set_aside_far(&problem, &first, &refit, reject, most, &mut kept, &mut rejected);
        if let Err(IdentifyError::TooManyRejected { .. }) = far {
            proposed.extend(rejected.iter().map(|r| r.index));
        }
        if let Some(f) = far? {
            fit = f;
        }
    }
    // Every round rejects a pose, brings one back or ends, and a pose comes back at
    // most once: at most n + n rejections and n comebacks, so the search ends within
    // 3 n + 1 rounds (a pose near the threshold could otherwise go out and come back
    // for ever, as one of 1e29 mm or a wrong orientation convention did).
    let mut came_back = vec![false; obs.len()];
    for _round in 0..SEARCH_ROUNDS_PER_POSE * obs.len() + 1 {
        let sub: Vec<Observation> = kept.iter().map(|&i| obs[i].clone()).collect();
        let p = Problem::new(machine, &sub, free.to_vec(), sigma)?;
        // judged with the ordinary covariance of the poses kept: the robust one found
        // the gross errors that masked each other, and the rest are taken one at a
        // time; it is unbiased where the robust one reads a few % too many poses as
        // far (measured, identify::tests)
        let (stats, cov) = match diagnosed.take() {
            Some(d) if !suspicious => d,
            _ => diagnostics::diagnose_with(&p, &fit, false),
        };
        let thr = diagnostics::threshold(reject.alpha, kept.len(), cov.dof, cov.k);
        // a pose whose statistic is not finite (its residual overflows) is the worst
        let q = |s: &diagnostics::PoseStats| if s.external.is_nan() { f64::INFINITY } else { s.external };
        let fence = far_fence(&stats.iter().map(|s| s.external).collect::<Vec<_>>());
        let gross = |s: &diagnostics::PoseStats| q(s) > thr && q(s).sqrt() > fence;
        let worst = stats.iter().enumerate().max_by(|a, b| q(a.1).total_cmp(&q(b.1)));
        match worst {
            Some((w, s)) if reject.enabled && gross(s) => {
                if rejected.len() + 1 > most {
                    proposed.extend(rejected.iter().map(|r| r.index).chain([kept[w]]));
                    return Err(IdentifyError::TooManyRejected {
                        would: rejected.len() + 1,
                        poses: obs.len(),
                        most,
                        share: reject.max_fraction,
                    });
                }
                rejected.push(Rejection { index: kept[w], studentized: q(s).sqrt(), threshold: thr.sqrt() });
                kept.remove(w);
                fit = refit.solve(&kept, &fit.params)?;
            }
            _ => {
                // a pose set aside that the final fit predicts within its threshold
                // comes back (the robust fit can misjudge one near the limit)
                let out: Vec<Observation> = rejected.iter().map(|r| obs[r.index].clone()).collect();
                let predicted = diagnostics::predict(&p, &fit, &cov, &out);
                let back_thr = diagnostics::threshold(reject.alpha, obs.len(), cov.dof, cov.k);
                let back =
                    predicted.iter().zip(&rejected).position(|(s, r)| s.external <= back_thr && !came_back[r.index]);
                if let Some(b) = back {
                    let r = rejected.remove(b);
                    came_back[r.index] = true;
                    kept.push(r.index);
                    kept.sort();
                    fit = refit.solve(&kept, &fit.params)?;
                    continue;
                }
                let mut all = vec![None; obs.len()];
                for (k, &i) in kept.iter().enumerate() {
                    all[i] = Some(stats[k]);
                }
                let within_spread = stats.iter().filter(|s| q(s) > thr && !gross(s)).count();
                for (r, s) in rejected.iter().zip(predicted) {
                    all[r.index] = Some(s);
                }
                let stats = all.into_iter().map(|s| s.unwrap_or(diagnostics::UNKNOWN)).collect();
                return Ok(RobustFit {
                    fit,
                    first,
                    kept,
                    rejected,
                    stats,
                    threshold: thr.sqrt(),
                    covariance: cov,
                    within_spread,
                });
            }
        }
    }
    // not reached: see the bound above
    Err(IdentifyError::SearchBound { rounds: SEARCH_ROUNDS_PER_POSE * obs.len() + 1 })
}

/// The poses and the model the search refits on the poses it keeps.
#[derive(Clone, Copy)]
struct Refit<'a> {
    machine: &'a Machine,
    obs: &'a [Observation],
    free: &'a [usize],
    sigma: Sigma,
    opts: &'a FitOptions,
}

impl Refit<'_> {
    /// The fit of the poses `kept` (indices into `obs`) from `start`.
    fn solve(&self, kept: &[usize], start: &[f64]) -> Result<FitOutcome, IdentifyError> {
        let sub: Vec<Observation> = kept.iter().map(|&i| self.obs[i].clone()).collect();
        let p = Problem::new(self.machine, &sub, self.free.to_vec(), self.sigma)?;
        Ok(super::solve(&p, start, self.opts))
    }
}

/// Several gross errors pull a least-squares fit towards them until none stands out
/// (masking). Where the fit shows that it may be so (a reduced chi2 above 2, or a
/// pose beyond the threshold), a robust fit first (Cauchy weights per pose) finds
/// them all; those far from it are set aside at once (moved from `kept` to
/// `rejected`), and the search goes on from the fit of the rest, returned. A clean
/// session with the right sigmas skips this.
fn set_aside_far(
    problem: &Problem,
    first: &FitOutcome,
    refit: &Refit,
    reject: &RejectOptions,
    most: usize,
    kept: &mut Vec<usize>,
    rejected: &mut Vec<Rejection>,
) -> Result<Option<FitOutcome>, IdentifyError> {
    let n = refit.obs.len();
    let (robust, stats, cov) = cauchy(problem, first);
    let thr = diagnostics::threshold(reject.alpha, n, cov.dof, cov.k);
    // set aside at once only what is clearly far (twice the threshold): those are the
    // errors that mask the rest. A pose near the threshold is left to the search one
    // at a time with the ordinary covariance, which judges it without the robust
    // estimate's few % of misreadings (and without a refit to bring it back when the
    // final fit predicts it well)
    let fence = far_fence(&stats.iter().map(|s| s.external).collect::<Vec<_>>());
    let mut far: Vec<(usize, f64)> = stats
        .iter()
        .enumerate()
        .filter(|(_, s)| s.external > FAR * thr && s.external.sqrt() > fence)
        .map(|(i, s)| (i, s.external))
        .collect();
    far.sort_by(|a, b| b.1.total_cmp(&a.1));
    for &(i, q) in &far {
        rejected.push(Rejection { index: i, studentized: q.sqrt(), threshold: thr.sqrt() });
    }
    if far.len() > most {
        // (the caller reads what would have been rejected)
        return Err(IdentifyError::TooManyRejected { would: far.len(), poses: n, most, share: reject.max_fraction });
    }
    if far.is_empty() {
        return Ok(None);
    }
    kept.retain(|i| !far.iter().any(|f| f.0 == *i));
    Ok(Some(refit.solve(kept, &robust)?))
}

/// A fit with Cauchy weights per pose, as far as the search for gross errors needs it:
/// a pose whose statistic is q gets the weight 1 / (1 + q / (c^2 k s^2)), with s^2 a
/// robust scale (the median pose statistic over the chi-square median) and c = 2.385,
/// Cauchy's constant for 95 % efficiency at the normal. Iteratively reweighted, from
/// the least-squares fit `start`, in Gauss-Newton steps: each round one linearisation
/// serves both the pose statistics and the reweighted step (the parameters move by a
/// small fraction of their range here, where the model is as good as linear). Returns
/// the statistics of the poses at the robust solution, with the robust residual
/// covariance.
fn cauchy(problem: &Problem, start: &FitOutcome) -> (Vec<f64>, Vec<PoseStats>, diagnostics::ResidualCovariance) {
    let k = diagnostics::components(problem) as f64;
    let c2k = 2.385f64.powi(2) * k;
    let median_chi2 = crate::stats::chi2_isf(0.5, k);
    let (mut params, mut covariance) = (start.params.clone(), start.covariance.clone());
    let mut s2 = diagnostics::scale(start);
    let dof = (start.n_residuals as f64 - start.free.len() as f64).max(1.0);
    for _ in 0..3 {
        let lin = problem.linearise(&params);
        let (stats, _) = diagnostics::diagnose_at(problem, &lin, &covariance, s2, true);
        let q: Vec<f64> = stats.iter().map(|s| if s.internal.is_finite() { s.internal } else { 0.0 }).collect();
        let mut sorted = q.clone();
        sorted.sort_by(f64::total_cmp);
        let scale2 = (sorted[sorted.len() / 2] / median_chi2).max(f64::MIN_POSITIVE);
        // the weighted normal equations from the same linearisation: pose i's rows
        // scaled by sqrt(w_i)
        let mut lw = lin;
        let per = lw.rw.len() / q.len().max(1);
        for (i, q) in q.iter().enumerate() {
            let r = (1.0 / (1.0 + q / (c2k * scale2))).sqrt();
            lw.rw.rows_mut(per * i, per).scale_mut(r);
            lw.jt.columns_mut(per * i, per).scale_mut(r);
        }
        let (h, g, _) = lw.normal_equations();
        let Some(chol) = h.cholesky() else { break };
        let step = chol.solve(&g);
        let inverse = chol.inverse();
        let still = (0..step.len()).all(|c| step[c].abs() < 0.05 * inverse[(c, c)].max(0.0).sqrt());
        for (c, &i) in problem.free.iter().enumerate() {
            params[i] += step[c];
        }
        // the weighted chi2 after the step, as the linearisation predicts it
        s2 = (&lw.rw - lw.jt.transpose() * &step).norm_squared() / dof;
        covariance = inverse;
        if still {
            break;
        }
    }
    let lin = problem.linearise(&params);
    let (stats, cov) = diagnostics::diagnose_at(problem, &lin, &covariance, s2, true);
    (params, stats, cov)
}

/// A robust loss for the identification, instead of the rejection: every pose stays,
/// those far from the model weigh less.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Least squares (gross errors are found and rejected instead).
    #[default]
    None,
    /// Huber's: quadratic within 1.345 (per component, in sigmas), linear beyond.
    Huber,
    /// Cauchy's: a weight 1 / (1 + (u / 2.385)^2).
    Cauchy,
}

impl Loss {
    pub const ALL: [Loss; 3] = [Loss::None, Loss::Huber, Loss::Cauchy];

    /// The loss in the report's words (and fit.json's).
    pub fn as_str(self) -> &'static str {
        match self {
            Loss::None => "least squares",
            Loss::Huber => "huber",
            Loss::Cauchy => "cauchy",
        }
    }

    /// The weight of a pose whose residual is `u` sigmas per component (rms).
    pub fn weight(self, u: f64) -> f64 {
        match self {
            Loss::None => 1.0,
            Loss::Huber => {
                if u <= 1.345 {
                    1.0
                } else {
                    1.345 / u
                }
            }
            Loss::Cauchy => 1.0 / (1.0 + (u / 2.385).powi(2)),
        }
    }
}

/// Identify with a robust loss by iteratively reweighted least squares: each pose
/// weighs by the loss of its residual, in units of the sigmas (`u` = the rms of its
/// weighted components), refitted from the last solution until the weights settle.
/// The covariance is the sandwich `A^-1 B A^-1` with `A = sum w J'J` and
/// `B = sum w^2 J' r r' J` (the poses' own scatter), which holds where the weights make
/// the ordinary one wrong. Returns the fit and the final weights.
pub fn fit_with_loss(
    machine: &Machine,
    obs: &[Observation],
    free: &[usize],
    sigma: Sigma,
    start: &[f64],
    opts: &FitOptions,
    loss: Loss,
) -> Result<(FitOutcome, Vec<f64>), IdentifyError> {
    let problem = Problem::new(machine, obs, free.to_vec(), sigma)?;
    let mut fit = super::solve(&problem, start, opts);
    let mut w = vec![1.0; obs.len()];
    if loss == Loss::None {
        return Ok((fit, w));
    }
    for _ in 0..30 {
        let lin = problem.linearise(&fit.params);
        let next: Vec<f64> =
            (0..obs.len()).map(|i| loss.weight((lin.rw.rows(6 * i, 6).norm_squared() / 6.0).sqrt())).collect();
        let settled = next.iter().zip(&w).all(|(a, b)| (a - b).abs() < 1e-6);
        w = next;
        let weighted = problem.clone().with_pose_weights(w.clone());
        fit = super::solve(&weighted, &fit.params, opts);
        if settled {
            break;
        }
    }
    // the sandwich covariance, from the unweighted problem's rows
    let lin = problem.linearise(&fit.params);
    let m = problem.n_free();
    if let Some(c) = super::sandwich(&problem, &lin, &w, false) {
        let std: Vec<f64> = (0..m).map(|k| c[(k, k)].max(0.0).sqrt()).collect();
        fit.correlation = nalgebra::DMatrix::from_fn(m, m, |i, j| c[(i, j)] / (std[i] * std[j]));
        fit.covariance = c;
        fit.std = std;
    }
    // chi2 of the unweighted residuals, as the report reads it
    fit.chi2 = lin.rw.norm_squared();
    fit.reduced_chi2 = fit.chi2 / (problem.n_residuals() as f64 - m as f64 + 1.0).max(1.0);
    Ok((fit, w))
}
