//! Statistical process control of a machine's identified parameters, night after
//! night: an in-control reference (phase I) from the first sessions, and four charts
//! of each later session (phase II) that share one false-alarm budget.
//!
//! - **Reference.** The mean and the session-to-session covariance of the baseline
//!   sessions, after screening out baseline sessions that are themselves outliers.
//!   With fewer sessions than parameters the sample covariance is singular, so it is
//!   shrunk toward the model covariance (each session's `std_total` with the fits'
//!   correlations), with the Schaefer-Strimmer estimate of the intensity.
//! - **Shift charts.** Hotelling T^2 of the deviation from the reference mean, and a
//!   Shewhart chart per parameter (|z| against one limit for all, which is the
//!   Bonferroni share of its budget).
//! - **Trend charts.** A multivariate EWMA (MEWMA) and an EWMA per parameter, for small
//!   persistent shifts and slow drift.
//! - **Per parameter, regression-adjusted** (Hawkins 1991): a parameter's z is its
//!   deviation from the value the other parameters predict of it, in its conditional
//!   std, `(S^-1 d)_k / sqrt((S^-1)_kk)`. For a change of one parameter alone this is
//!   the most powerful statistic; compound5's parameters correlate so strongly that a
//!   step of one marginal std is 2 to 100 conditional stds for 14 of its 18.
//! - **Limits.** No distribution fits a T^2 against a shrunk covariance estimated from
//!   ten sessions, nor an EWMA's maximum over parameters, so every limit is calibrated
//!   by simulation: baselines drawn from the reference itself, the same estimation
//!   repeated on each (the reference's own estimation error), and in-control nights
//!   judged against it. Each chart's limit is the quantile at its share of the budget
//!   of one false alarm in `arl0` nights; the shares add up to at most that.
//!
//! The library keeps no state between runs: the charts of a session are computed from
//! the history since the reference, so that a crashed run leaves nothing to repair.

use nalgebra::{DMatrix, DVector};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Shares of the false-alarm budget: T^2, per-parameter Shewhart, MEWMA, per-parameter EWMA.
/// The per-parameter shift chart gets the most: a single parameter stepping by 5 of
/// its std is what it catches on the first night, where T^2 over all parameters
/// catches it about half the time.
pub const SHARES: [f64; 4] = [0.2, 0.5, 0.1, 0.2];

/// Smoothing of the EWMA and MEWMA charts: tuned for a shift of about one std, found
/// within about ten nights.
pub const LAMBDA: f64 = 0.2;

/// Simulated in-control nights the limits are calibrated on (replicates x nights).
const CAL_REPLICATES: usize = 400;
const CAL_NIGHTS: usize = 500;

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    pub t2: f64,
    /// Largest |z| of one parameter.
    pub z: f64,
    pub mewma: f64,
    /// Largest |standardised EWMA| of one parameter.
    pub ewma: f64,
}

/// The in-control reference of a machine's parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reference {
    pub names: Vec<String>,
    /// Baseline sessions used, and those screened out.
    pub sessions: Vec<String>,
    pub screened: Vec<String>,
    pub mean: Vec<f64>,
    /// Session-to-session covariance, shrunk toward the model covariance.
    pub covariance: Vec<Vec<f64>>,
    /// Shrinkage intensity (0: the sample covariance, 1: the model covariance).
    pub shrinkage: f64,
    pub arl0: f64,
    pub lambda: f64,
    pub limits: Limits,
    pub seed: u64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SpcError {
    #[error("the reference needs at least 3 baseline sessions, {0} given: set [drift] baseline to 3 or more")]
    TooFewSessions(usize),
    #[error("the baseline sessions identify different parameters ({0}): keep the machine file and --fix the same")]
    Parameters(String),
    #[error("the model covariance of the baseline is not positive definite: a parameter has no std")]
    Model,
    #[error("[drift] arl0 = {0} must be at least 10 nights")]
    Arl0(f64),
}

impl crate::error::Classified for SpcError {
    fn kind(&self) -> crate::error::Kind {
        match self {
            SpcError::TooFewSessions(_) | SpcError::Parameters(_) | SpcError::Model | SpcError::Arl0(_) => {
                crate::error::Kind::Data
            }
        }
    }
}

fn mat(v: &[Vec<f64>]) -> DMatrix<f64> {
    let p = v.len();
    DMatrix::from_fn(p, p, |i, j| v[i][j])
}

/// A matrix as rows (what a reference stores and takes).
pub fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

/// Mean, shrunk covariance and intensity of `x` (sessions x parameters) toward
/// `target`: `lambda = sum var(s_ij) / sum (s_ij - t_ij)^2` (Schaefer & Strimmer 2005),
/// in [0, 1].
fn shrunk(x: &[DVector<f64>], target: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>, f64) {
    let n = x.len();
    let p = target.nrows();
    let nf = n as f64;
    let mean = x.iter().fold(DVector::zeros(p), |a, v| a + v) / nf;
    // in the target's scale (each parameter over its model std): the parameters span
    // decades of std, and the intensity must not be the largest ones' alone
    let scale: Vec<f64> = (0..p).map(|i| target[(i, i)].sqrt()).collect();
    let target = DMatrix::from_fn(p, p, |i, j| target[(i, j)] / (scale[i] * scale[j]));
    let d: Vec<DVector<f64>> = x.iter().map(|v| DVector::from_fn(p, |i, _| (v[i] - mean[i]) / scale[i])).collect();
    let mut s = DMatrix::zeros(p, p);
    for v in &d {
        s += v * v.transpose();
    }
    s /= nf - 1.0;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..p {
        for j in 0..p {
            let w: Vec<f64> = d.iter().map(|v| v[i] * v[j]).collect();
            let wm = w.iter().sum::<f64>() / nf;
            num += nf / (nf - 1.0).powi(3) * w.iter().map(|x| (x - wm).powi(2)).sum::<f64>();
            den += (s[(i, j)] - target[(i, j)]).powi(2);
        }
    }
    // at least p / (n + p): the estimate of the intensity is itself noisy with few
    // sessions, and one that falls low leaves a sample covariance of rank n - 1 < p,
    // against which T^2 explodes (the calibration then has to set its limit at 120
    // instead of 45 for 16 parameters and 10 sessions)
    let floor = p as f64 / (nf + p as f64);
    let lambda = if den > 0.0 { (num / den).clamp(floor, 1.0) } else { 1.0 };
    let c = target * lambda + s * (1.0 - lambda);
    (mean, DMatrix::from_fn(p, p, |i, j| c[(i, j)] * scale[i] * scale[j]), lambda)
}

/// Screening of the baseline: the session farthest from the others (its T^2 against the
/// estimate without it) is set aside while it exceeds the chi-square limit at 1 % over
/// the baseline (Bonferroni), keeping at least three quarters of the sessions.
fn screen(x: &[DVector<f64>], target: &DMatrix<f64>) -> Vec<bool> {
    let n = x.len();
    let p = target.nrows() as f64;
    let mut used = vec![true; n];
    let limit = crate::stats::chi2_isf(0.01 / n as f64, p);
    while used.iter().filter(|u| **u).count() > (3 * n).div_ceil(4).max(3) {
        let idx: Vec<usize> = (0..n).filter(|&i| used[i]).collect();
        let worst = idx
            .iter()
            .filter_map(|&i| {
                let rest: Vec<DVector<f64>> = idx.iter().filter(|&&k| k != i).map(|&k| x[k].clone()).collect();
                let (m, s, _) = shrunk(&rest, target);
                let c = s.cholesky()?;
                let d = &x[i] - m;
                let t2 = d.dot(&c.solve(&d)) / (1.0 + 1.0 / rest.len() as f64);
                Some((i, t2))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match worst {
            Some((i, t2)) if t2 > limit => used[i] = false,
            _ => break,
        }
    }
    used
}

/// The reference estimated from baseline sessions `(name, values)` and the model
/// covariance `model` (the sessions' mean `std_total` with the fits' correlations).
/// Its limits are calibrated for one false alarm in `arl0` nights, with `seed`.
pub fn reference(
    names: &[String],
    sessions: &[(String, Vec<f64>)],
    model: &[Vec<f64>],
    arl0: f64,
    seed: u64,
) -> Result<Reference, SpcError> {
    if !(arl0 >= 10.0) {
        return Err(SpcError::Arl0(arl0));
    }
    if sessions.len() < 3 {
        return Err(SpcError::TooFewSessions(sessions.len()));
    }
    if let Some((s, v)) = sessions.iter().find(|(_, v)| v.len() != names.len()) {
        return Err(SpcError::Parameters(format!("{s} has {} values for {} parameters", v.len(), names.len())));
    }
    let target = mat(model);
    target.clone().cholesky().ok_or(SpcError::Model)?;
    let x: Vec<DVector<f64>> = sessions.iter().map(|(_, v)| DVector::from_column_slice(v)).collect();
    let used = screen(&x, &target);
    let kept: Vec<DVector<f64>> = x.iter().zip(&used).filter(|(_, u)| **u).map(|(v, _)| v.clone()).collect();
    let (mean, cov, shrinkage) = shrunk(&kept, &target);
    let limits = calibrate(&cov, &target, kept.len(), arl0, LAMBDA, seed).ok_or(SpcError::Model)?;
    Ok(Reference {
        names: names.to_vec(),
        sessions: sessions.iter().zip(&used).filter(|(_, u)| **u).map(|((s, _), _)| s.clone()).collect(),
        screened: sessions.iter().zip(&used).filter(|(_, u)| !**u).map(|((s, _), _)| s.clone()).collect(),
        mean: mean.iter().copied().collect(),
        covariance: rows(&cov),
        shrinkage,
        arl0,
        lambda: LAMBDA,
        limits,
        seed,
    })
}

/// One session judged against the reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    pub t2: f64,
    pub mewma: f64,
    /// Per parameter: the regression-adjusted z (its deviation from what the other
    /// parameters predict of it, in its conditional std), its standardised EWMA, and
    /// the MYT conditional contribution to T^2 (how much T^2 falls when the parameter
    /// is left out).
    pub z: Vec<f64>,
    pub ewma: Vec<f64>,
    pub contribution: Vec<f64>,
    /// Per parameter: the value the others predict (reference mean plus regression on
    /// the others' deviations), and the std of this session's value about it; the
    /// shift chart's limits are `expected +- limits.z * spread`.
    pub expected: Vec<f64>,
    pub spread: Vec<f64>,
    pub alarm: Alarm,
    /// The parameters named behind an alarm, most telling first.
    pub named: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alarm {
    None,
    Shift,
    Trend,
}

impl Alarm {
    pub fn as_str(self) -> &'static str {
        match self {
            Alarm::None => "none",
            Alarm::Shift => "shift",
            Alarm::Trend => "trend",
        }
    }
}

/// The charts' state along a sequence of sessions.
struct Charts {
    chol: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    inv_diag: Vec<f64>,
    /// Each parameter's conditional std of a session's value, `inflate / sqrt((S^-1)_kk)`.
    spread: Vec<f64>,
    mean: DVector<f64>,
    /// sqrt(1 + 1/n): a new session's deviation from an estimated mean.
    inflate: f64,
    /// Variance of the reference mean's error in units of one session's deviation.
    mean_var: f64,
    lambda: f64,
    e: DVector<f64>,
    z_ewma: DVector<f64>,
    t: i32,
}

impl Charts {
    fn new(mean: DVector<f64>, cov: &DMatrix<f64>, n: usize, lambda: f64) -> Option<Charts> {
        let chol = cov.clone().cholesky()?;
        let inv = chol.inverse();
        let p = cov.nrows();
        let inflate = (1.0 + 1.0 / n as f64).sqrt();
        Some(Charts {
            inv_diag: (0..p).map(|i| inv[(i, i)]).collect(),
            spread: (0..p).map(|i| inflate / inv[(i, i)].sqrt()).collect(),
            chol,
            mean,
            inflate,
            mean_var: 1.0 / (n as f64 + 1.0),
            lambda,
            e: DVector::zeros(p),
            z_ewma: DVector::zeros(p),
            t: 0,
        })
    }

    /// (T^2, max |z|, MEWMA, max |EWMA|) of the next session, and its per-parameter
    /// values.
    fn step(&mut self, x: &DVector<f64>) -> ([f64; 4], PerParameter) {
        let d = (x - &self.mean) / self.inflate;
        let w = self.chol.solve(&d);
        let t2 = d.dot(&w);
        // regression-adjusted: parameter i's deviation from what the others predict
        // of it, in its conditional std, (S^-1 d)_i / sqrt((S^-1)_ii); for a shift of
        // one parameter alone the most powerful statistic, by a factor of
        // sqrt(S_ii (S^-1)_ii) over the marginal z (4.5 at |rho| = 0.975)
        let z: Vec<f64> = w.iter().zip(&self.inv_diag).map(|(v, i)| v / i.sqrt()).collect();
        let contribution: Vec<f64> = w.iter().zip(&self.inv_diag).map(|(v, i)| v * v / i).collect();
        self.t += 1;
        let l = self.lambda;
        // the EWMA's variance, with the reference mean's own error (1 / (n + 1) in
        // these units), which does not average out: without it the first nights'
        // values, small-variance but fully biased, would set the limits
        let var = l / (2.0 - l) * (1.0 - (1.0 - l).powi(2 * self.t)) + self.mean_var;
        self.e = &self.e * (1.0 - l) + &d * l;
        let zd = DVector::from_vec(z.clone());
        self.z_ewma = &self.z_ewma * (1.0 - l) + zd * l;
        let mewma = self.e.dot(&self.chol.solve(&self.e)) / var;
        let ewma: Vec<f64> = self.z_ewma.iter().map(|v| v / var.sqrt()).collect();
        let max = |v: &[f64]| v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let expected: Vec<f64> = (0..x.len()).map(|i| x[i] - self.inflate * w[i] / self.inv_diag[i]).collect();
        let stats = [t2, max(&z), mewma, max(&ewma)];
        (stats, PerParameter { z, ewma, contribution, expected, spread: self.spread.clone() })
    }
}

/// What `Charts::step` finds per parameter (see `Judgement`).
struct PerParameter {
    z: Vec<f64>,
    ewma: Vec<f64>,
    contribution: Vec<f64>,
    expected: Vec<f64>,
    spread: Vec<f64>,
}

/// Judge `sessions` (in order, the first after the reference) against `r`.
pub fn judge(r: &Reference, sessions: &[Vec<f64>]) -> Option<Vec<Judgement>> {
    let mut charts = Charts::new(DVector::from_column_slice(&r.mean), &mat(&r.covariance), r.sessions.len(), r.lambda)?;
    let l = &r.limits;
    Some(
        sessions
            .iter()
            .map(|x| {
                let (s, v) = charts.step(&DVector::from_column_slice(x));
                let shift = s[0] > l.t2 || s[1] > l.z;
                let trend = s[2] > l.mewma || s[3] > l.ewma;
                let alarm = if shift {
                    Alarm::Shift
                } else if trend {
                    Alarm::Trend
                } else {
                    Alarm::None
                };
                let named = name(&r.names, alarm, l, &v.z, &v.ewma, &v.contribution);
                let PerParameter { z, ewma, contribution, expected, spread } = v;
                Judgement { t2: s[0], mewma: s[2], z, ewma, contribution, expected, spread, alarm, named }
            })
            .collect(),
    )
}

/// The parameters behind an alarm: those over their own chart's limit, most extreme
/// first; when none is (T^2 or MEWMA alone), the largest contribution.
fn name(names: &[String], alarm: Alarm, l: &Limits, z: &[f64], ewma: &[f64], contribution: &[f64]) -> Vec<String> {
    let (v, limit) = match alarm {
        Alarm::None => return Vec::new(),
        Alarm::Shift => (z, l.z),
        Alarm::Trend => (ewma, l.ewma),
    };
    let mut over: Vec<usize> = (0..v.len()).filter(|&i| v[i].abs() > limit).collect();
    over.sort_by(|&a, &b| v[b].abs().total_cmp(&v[a].abs()));
    if over.is_empty() {
        let source = if alarm == Alarm::Shift { contribution } else { v };
        if let Some(i) = (0..source.len()).max_by(|&a, &b| source[a].abs().total_cmp(&source[b].abs())) {
            over.push(i);
        }
    }
    over.into_iter().map(|i| names[i].clone()).collect()
}

/// A draw from N(0, L L').
pub fn draw(l: &DMatrix<f64>, rng: &mut rand_chacha::ChaCha8Rng) -> DVector<f64> {
    let u = DVector::from_fn(l.nrows(), |_, _| StandardNormal.sample(rng));
    l * u
}

/// Limits for one false alarm in `arl0` nights, by simulation: baselines of `n`
/// sessions drawn from N(0, cov), the reference estimated from each as the real one
/// was (screening, shrinkage toward `target`), and `CAL_NIGHTS` in-control nights
/// judged against it. Replicate r draws from stream (seed, r): the result does not
/// depend on the thread count.
pub fn calibrate(
    cov: &DMatrix<f64>,
    target: &DMatrix<f64>,
    n: usize,
    arl0: f64,
    lambda: f64,
    seed: u64,
) -> Option<Limits> {
    let l = cov.clone().cholesky()?.l();
    let per: Vec<Vec<[f64; 4]>> = (0..CAL_REPLICATES)
        .into_par_iter()
        .map(|r| {
            let mut rng = crate::rng::stream(seed, crate::rng::streams::REPLICATES + r as u64);
            let base: Vec<DVector<f64>> = (0..n).map(|_| draw(&l, &mut rng)).collect();
            let used = screen(&base, target);
            let kept: Vec<DVector<f64>> = base.iter().zip(&used).filter(|(_, u)| **u).map(|(v, _)| v.clone()).collect();
            let (mean, s, _) = shrunk(&kept, target);
            let Some(mut charts) = Charts::new(mean, &s, kept.len(), lambda) else { return Vec::new() };
            (0..CAL_NIGHTS).map(|_| charts.step(&draw(&l, &mut rng)).0).collect()
        })
        .collect();
    let all: Vec<[f64; 4]> = per.into_iter().flatten().collect();
    if all.is_empty() {
        return None;
    }
    let quantile = |k: usize| {
        let mut v: Vec<f64> = all.iter().map(|s| s[k]).collect();
        v.sort_by(f64::total_cmp);
        let share = SHARES[k] / arl0;
        let i = ((1.0 - share) * v.len() as f64).floor() as usize;
        v[i.min(v.len() - 1)]
    };
    Some(Limits { t2: quantile(0), z: quantile(1), mewma: quantile(2), ewma: quantile(3) })
}

pub mod simulation;

#[cfg(test)]
mod tests;
