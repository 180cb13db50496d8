//! `meta fit`: identification on the identify poses, verification on the verify
//! poses (the paper's Table 4), k-fold cross-validation and a bootstrap of the
//! identification, the last two in parallel.
//!
//! Determinism: every fold and replicate draws from its own stream (seed, index) and
//! the results are collected in index order, so that they do not depend on the number
//! of threads. A fold or replicate that does not converge is kept with its reason.

pub mod assess;
pub mod budget;
pub mod calibrate;
pub mod conformity;
pub mod frame_policy;
pub mod frame_uncertainty;
pub mod iso;
pub mod monte_carlo;
pub mod output;
pub mod resample;
pub mod reverify;
pub mod select;
pub mod stage;
pub mod tcp_map;
pub mod tcp_uncertainty;
pub mod thresholds;
pub mod uncertainty_output;
pub mod verify;
pub mod warnings;

use crate::error::DataError;
use crate::identify::diagnostics::PoseStats;
use crate::identify::robust::{Loss, RejectOptions, Rejection};
use crate::identify::{self, FitOptions, FitOutcome, Identifiability, IdentifyError, Observation, Problem};
use crate::machine::{Machine, Sigma};
use crate::progress::Progress;
pub use frame_uncertainty::FrameUncertainty;
pub use resample::{BootstrapSummary, CvAggregate, FoldResult, ParamBootstrap, Replicate};
pub use stage::fit_dataset;
pub use verify::Table4;

/// One pose as `poses.parquet` holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseIn {
    pub pose: String,
    pub verify: bool,
    pub obs: Observation,
    /// Where its tip point was read (for rejects).
    pub source: String,
    pub line: usize,
    /// Temperature (deg C), pressure (hPa) and humidity (%) where the session logged
    /// them (tracker logs).
    pub env: Option<[f64; 3]>,
}

impl From<crate::dataset::PoseRow> for PoseIn {
    /// A pose as `poses.parquet` holds it, as the fit takes it.
    fn from(r: crate::dataset::PoseRow) -> PoseIn {
        PoseIn {
            pose: r.pose.to_string(),
            verify: r.set == crate::dataset::Set::Verify,
            source: r.source.to_string(),
            line: r.line,
            env: r.env,
            obs: Observation { y: r.y(), std: r.std, rot: r.rot, axes: None, cov: None, q: r.q },
        }
    }
}

#[derive(Debug, Clone)]
pub struct Settings {
    pub folds: usize,
    pub bootstrap: usize,
    pub seed: u64,
    pub sigma: Sigma,
    /// Parameters to identify (indices into the machine's).
    pub free: Vec<usize>,
    /// The base frame's uncertainty (from the ingest's line fits), when known.
    pub frame_uncertainty: Option<FrameUncertainty>,
    pub lm: FitOptions,
    /// Rejection of gross errors.
    pub reject: RejectOptions,
    /// A robust loss instead of the rejection.
    pub loss: Loss,
    /// Where the identification starts, and the model verification "before" is
    /// judged (default: the machine's nominal; with a base frame identified with the
    /// model, the nominal registered onto the poses).
    pub start: Option<Vec<f64>>,
    /// What was asked: written to fit.json, so that the fit can be run again as it was.
    pub request: Request,
}

/// What a user asks of a fit (flags or a pipeline), before the machine is known.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Request {
    pub folds: usize,
    pub bootstrap: usize,
    pub seed: u64,
    /// Default: the machine file's.
    pub sigma: Option<Sigma>,
    pub fix: Vec<String>,
    pub free: Vec<String>,
    pub reject: RejectOptions,
    pub loss: Loss,
    /// The solver's lambda rule (Nielsen's by default; Gavin's is the paper's).
    pub rule: identify::LambdaRule,
    /// Tolerances the verify poses are judged against (ISO 14253-1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<crate::accuracy::Tolerance>,
    /// Monte Carlo draws checking the budget (JCGM 101); 0: none.
    #[serde(skip_serializing_if = "is_zero")]
    pub monte_carlo: usize,
    /// The draws' seed (default: `seed`), so that Monte Carlo can be drawn again
    /// without changing the folds and the bootstrap.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub monte_carlo_seed: Option<u64>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The most bootstrap replicates a fit runs (about 2 minutes of a demo session on two
/// cores): past it the standard error of a percentile no longer changes, and a typo
/// (`bootstrap = 99999999999`) would run for years.
pub const MAX_BOOTSTRAP: usize = 100_000;
/// The most cross-validation folds (a fold needs poses to hold out).
pub const MAX_FOLDS: usize = 1000;

impl Settings {
    /// The settings of a fit of `machine` as asked. A pipeline's values arrive here
    /// unchecked by clap, so they are checked again.
    pub fn new(machine: &Machine, r: &Request) -> anyhow::Result<Settings> {
        if r.bootstrap > MAX_BOOTSTRAP || r.folds > MAX_FOLDS {
            return Err(crate::error::UsageError(format!(
                "bootstrap {} and folds {}: at most {MAX_BOOTSTRAP} replicates and {MAX_FOLDS} folds",
                r.bootstrap, r.folds
            ))
            .into());
        }
        if r.monte_carlo > monte_carlo::MAX_DRAWS {
            return Err(crate::error::UsageError(format!(
                "monte_carlo {}: at most {} draws",
                r.monte_carlo,
                monte_carlo::MAX_DRAWS
            ))
            .into());
        }
        if r.folds == 1 {
            return Err(DataError(
                "folds = 1 leaves nothing to train on: use 0 (no cross-validation) or 2 or more".into(),
            )
            .into());
        }
        let sigma = r.sigma.unwrap_or(machine.sigma);
        if !(r.reject.alpha > 0.0 && r.reject.alpha < 1.0 && (0.0..1.0).contains(&r.reject.max_fraction)) {
            return Err(DataError(format!(
                "rejection: alpha {} must be in (0, 1) and max_fraction {} in [0, 1)",
                r.reject.alpha, r.reject.max_fraction
            ))
            .into());
        }
        if sigma.iter().any(|s| !(*s > 0.0 && s.is_finite())) {
            return Err(DataError(format!("sigma {sigma:?}: every sigma must be a positive number")).into());
        }
        Ok(Settings {
            folds: r.folds,
            bootstrap: r.bootstrap,
            seed: r.seed,
            sigma,
            free: free_parameters(machine, &r.fix, &r.free)?,
            frame_uncertainty: None,
            lm: FitOptions { rule: r.rule, ..FitOptions::default() },
            // a robust loss is the alternative to the rejection, not an addition
            reject: RejectOptions { enabled: r.reject.enabled && r.loss == Loss::None, ..r.reject },
            loss: r.loss,
            start: None,
            request: r.clone(),
        })
    }
}

/// The parameters to identify: the machine's `identify = true` set, with `free` added
/// and `fix` taken away (by name). A name the machine does not have is a usage error
/// (exit 2), as any flag value that cannot be right.
pub fn free_parameters(
    machine: &Machine,
    fix: &[String],
    free: &[String],
) -> Result<Vec<usize>, crate::error::UsageError> {
    let fix = machine.param_indices(fix).map_err(|e| crate::error::UsageError(format!("--fix: {e}")))?;
    let add = machine.param_indices(free).map_err(|e| crate::error::UsageError(format!("--free: {e}")))?;
    Ok((0..machine.params.len())
        .filter(|i| (machine.params[*i].identify || add.contains(i)) && !fix.contains(i))
        .collect())
}

/// Everything `meta fit` found.
#[derive(Debug, Clone)]
pub struct FitReport {
    pub fit: FitOutcome,
    /// Whether the tool axis was part of the fit (else positions only; an orientation
    /// the poses carry is then verified, not fitted).
    pub axis_fitted: bool,
    /// sqrt(reduced chi2) where that is far from 1 in a least-squares fit, else 1: the
    /// factor of the std that the scatter of the poses shows (`resample::scaled_std_factor`).
    pub std_scale: f64,
    /// Std of each free parameter due to the base frame's uncertainty (None when the
    /// frame's uncertainty is not known).
    pub std_frame: Option<Vec<f64>>,
    /// The frame's covariance of the free parameters (its diagonal: `std_frame`).
    pub frame_covariance: Option<nalgebra::DMatrix<f64>>,
    /// The sandwich covariance with the poses as clusters (`identify::cluster_covariance`;
    /// a robust loss's own covariance is one already). None with too few poses.
    pub cluster_covariance: Option<nalgebra::DMatrix<f64>>,
    pub identifiability: Identifiability,
    pub n_identify: usize,
    pub n_verify: usize,
    /// Table 4 on the verify poses (None when there are none).
    pub verification: Option<Table4>,
    /// The same figures on the identify poses (the in-sample residual).
    pub in_sample: Table4,
    pub residuals_before: Vec<[f64; 6]>,
    pub residuals_after: Vec<[f64; 6]>,
    pub folds: Vec<FoldResult>,
    pub cv: Option<CvAggregate>,
    pub replicates: Vec<Replicate>,
    pub bootstrap: Option<BootstrapSummary>,
    /// Identify poses rejected as gross errors: (index into `poses`, rejection).
    pub rejected: Vec<(usize, Rejection)>,
    /// Identify poses beyond the threshold but within the spread of the others, kept
    /// (`identify::robust::far_fence`).
    pub within_spread: usize,
    /// `identify = "auto"`: the candidate models and the one taken.
    pub selection: Option<select::ModelSelection>,
    /// The statistics of every pose against the final fit (identify poses in it or
    /// rejected, verify poses as predictions).
    pub stats: Vec<PoseStats>,
    /// sqrt of the rejection threshold of the identify poses' statistic.
    pub threshold: f64,
    /// sqrt of the threshold the verify poses are flagged at.
    pub verify_threshold: f64,
    /// Verify poses (indices into `poses`) whose statistic exceeds it.
    pub flagged_verify: Vec<usize>,
    /// Table 4 without the flagged verify poses (None when none is flagged).
    pub verification_unflagged: Option<Table4>,
    /// Table 4 of the fit of all identify poses, before any rejection (None when
    /// nothing was rejected).
    pub verification_before_rejection: Option<Table4>,
    /// The uncertainty budget, the TCP map and the tolerance's decision (set by
    /// [`calibrate::calibrate`]; None from [`run`] alone).
    pub uncertainty: Option<assess::Assessment>,
    /// ISO 9283 and ISO 230-2 figures of the session's test poses (set by
    /// [`calibrate::calibrate`]).
    pub iso: iso::IsoFigures,
}

impl FitReport {
    /// What one session's values scatter by around the truth: the cluster covariance
    /// (the fit's `(J'WJ)^-1` where there is none) with the frame's added. Simulated
    /// nights show why the cluster one: `(J'WJ)^-1` put alpha3's std at 1.4 times its
    /// night-to-night scatter, since the tool axis from P and P' shares P's noise
    /// (tests/frame_nights.rs).
    pub fn session_covariance(&self) -> nalgebra::DMatrix<f64> {
        let c = self.cluster_covariance.as_ref().unwrap_or(&self.fit.covariance);
        match &self.frame_covariance {
            Some(f) => c + f,
            None => c.clone(),
        }
    }

    /// The cluster std and the frame's, combined (NaN without a cluster covariance).
    pub fn cluster_std(&self, c: usize) -> f64 {
        let Some(k) = &self.cluster_covariance else { return f64::NAN };
        let f = self.frame_covariance.as_ref().map_or(0.0, |f| f[(c, c)]);
        (k[(c, c)] + f).max(0.0).sqrt()
    }

    /// The std meta stands behind for parameter `c` (column `std_reported`, the
    /// report's `std`): the covariance std scaled by sqrt(reduced chi2) where that is
    /// far from 1 (the scatter the poses show, which the unscaled `(J'WJ)^-1` misses
    /// by that factor when the model misfits), else the covariance std itself; for a
    /// robust loss its sandwich std.
    pub fn reported_std(&self, c: usize) -> f64 {
        self.fit.std[c] * self.std_scale
    }

    /// What one session's value of parameter `c` scatters by: the diagonal of
    /// [`session_covariance`](Self::session_covariance), the std the drift charts judge by.
    pub fn session_std(&self, c: usize) -> f64 {
        let k = self.cluster_covariance.as_ref().unwrap_or(&self.fit.covariance);
        let f = self.frame_covariance.as_ref().map_or(0.0, |f| f[(c, c)]);
        (k[(c, c)] + f).max(0.0).sqrt()
    }

    /// The reported std and the frame's, combined (the reported std alone when the
    /// frame's uncertainty is not known).
    pub fn total_std(&self, c: usize) -> f64 {
        let s = self.reported_std(c);
        match &self.std_frame {
            Some(f) => (s * s + f[c] * f[c]).sqrt(),
            None => s,
        }
    }
}

/// Observations of one set.
pub fn observations(poses: &[PoseIn], verify: bool) -> Vec<Observation> {
    poses.iter().filter(|p| p.verify == verify).map(|p| p.obs.clone()).collect()
}

/// `identify = "auto"`: the free set less what the identifiability analysis proposes
/// to fix, repeated until the poses determine the rest. Returns the free set and the
/// names fixed.
pub fn auto_free(
    machine: &Machine,
    poses: &[PoseIn],
    settings: &Settings,
) -> Result<(Vec<usize>, Vec<String>), IdentifyError> {
    let all_ident = observations(poses, false);
    let start = settings.start.clone().unwrap_or_else(|| machine.nominal());
    let mut free = settings.free.clone();
    let mut fixed = Vec::new();
    // a base frame that frame = "fit" added stays free: the chain's parameters it makes
    // redundant are held, at nominal (see `analyse_keeping`)
    let keep = crate::machine::tracker_frame::added_parameters(machine);
    for _ in 0..machine.params.len() {
        let problem = Problem::new(machine, &all_ident, free.clone(), settings.sigma)?;
        let ident = identify::identifiability::analyse_keeping(&problem, &start, &settings.lm.identifiability, &keep);
        if ident.is_identifiable() || ident.proposed_fix.is_empty() {
            break;
        }
        free.retain(|&i| !ident.proposed_fix.contains(&machine.params[i].name));
        fixed.extend(ident.proposed_fix);
    }
    Ok((free, fixed))
}

/// Identify, verify, cross-validate and bootstrap. Progress counts the folds and
/// replicates as they finish.
// Long: the fit's steps, each a call, and the report they fill.
pub fn run(
    machine: &Machine,
    poses: &[PoseIn],
    settings: &Settings,
    progress: &dyn Progress,
) -> Result<FitReport, IdentifyError> {
    let ident_idx: Vec<usize> = (0..poses.len()).filter(|&i| !poses[i].verify).collect();
    let verify_idx: Vec<usize> = (0..poses.len()).filter(|&i| poses[i].verify).collect();
    let all_ident = observations(poses, false);
    let verify = observations(poses, true);
    let nominal = settings.start.clone().unwrap_or_else(|| machine.nominal());
    let (robust, identifiability) = identify_poses(machine, &all_ident, &nominal, settings)?;
    let fit = robust.fit.clone();
    // the rest works on the poses that stayed
    let ident: Vec<Observation> = robust.kept.iter().map(|&i| all_ident[i].clone()).collect();
    let rejected: Vec<(usize, Rejection)> = robust.rejected.iter().map(|r| (ident_idx[r.index], r.clone())).collect();
    let kept_problem = Problem::new(machine, &ident, settings.free.clone(), settings.sigma)?;
    let verify_stats = identify::diagnostics::predict(&kept_problem, &fit, &robust.covariance, &verify);
    let verify_threshold = identify::diagnostics::threshold(
        settings.reject.alpha,
        verify.len(),
        robust.covariance.dof,
        robust.covariance.k,
    )
    .sqrt();
    let mut stats = vec![identify::diagnostics::UNKNOWN; poses.len()];
    for (k, &i) in ident_idx.iter().enumerate() {
        stats[i] = robust.stats[k];
    }
    for (k, &i) in verify_idx.iter().enumerate() {
        if let Some(s) = verify_stats.get(k) {
            stats[i] = *s;
        }
    }
    let flagged_verify: Vec<usize> =
        verify_idx.iter().copied().filter(|&i| stats[i].external.sqrt() > verify_threshold).collect();
    let frame_covariance = settings
        .frame_uncertainty
        .as_ref()
        .and_then(|fu| frame_uncertainty::propagate(machine, &ident, &fit, settings.sigma, fu));
    let cluster_covariance = if settings.loss == Loss::None {
        identify::cluster_covariance(&kept_problem, &fit.params)
    } else {
        Some(fit.covariance.clone())
    };
    let std_frame =
        frame_covariance.as_ref().map(|c| (0..c.nrows()).map(|i| c[(i, i)].max(0.0).sqrt()).collect::<Vec<f64>>());
    let all: Vec<Observation> = poses.iter().map(|p| p.obs.clone()).collect();
    let residuals_before = axes_unmeasured(&all, identify::residuals(machine, &nominal, &all));
    let residuals_after = axes_unmeasured(&all, identify::residuals(machine, &fit.params, &all));
    let tables = Tables::new(
        machine,
        (&verify_idx, &verify),
        &ident_idx,
        &robust,
        &flagged_verify,
        (&residuals_before, &residuals_after),
    );

    progress.start("folds and bootstrap", (settings.folds + settings.bootstrap) as u64);
    let folds = resample::cross_validate(machine, &ident, settings, progress);
    let cv = resample::aggregate(&folds, &tables.in_sample);
    let std_scale = if settings.loss == Loss::None { resample::scaled_std_factor(&fit) } else { 1.0 };
    let replicates = resample::bootstrap(machine, &ident, &fit, settings, progress);
    progress.done();
    let bootstrap = resample::summarise(&replicates, &fit, std_scale);
    Ok(FitReport {
        fit,
        axis_fitted: identify::axis_measured(&settings.sigma),
        std_scale,
        std_frame,
        frame_covariance,
        cluster_covariance,
        identifiability,
        n_identify: ident.len(),
        n_verify: verify.len(),
        verification: tables.verification,
        in_sample: tables.in_sample,
        residuals_before,
        residuals_after,
        folds,
        cv,
        replicates,
        bootstrap,
        rejected,
        within_spread: robust.within_spread,
        selection: None,
        stats,
        threshold: robust.threshold,
        verify_threshold,
        flagged_verify,
        verification_unflagged: tables.unflagged,
        verification_before_rejection: tables.before_rejection,
        uncertainty: None,
        iso: Default::default(),
    })
}

/// The identification of the identify poses: refused when they cannot determine the
/// free parameters; the search for gross errors; then the robust loss, if one is
/// asked, from the least-squares solution, every pose judged against it.
fn identify_poses(
    machine: &Machine,
    all_ident: &[Observation],
    nominal: &[f64],
    settings: &Settings,
) -> Result<(identify::robust::RobustFit, identify::identifiability::Identifiability), IdentifyError> {
    let problem = Problem::new(machine, all_ident, settings.free.clone(), settings.sigma)?;
    let identifiability = identify::identifiability::analyse(&problem, nominal, &settings.lm.identifiability);
    if !identifiability.is_identifiable() {
        return Err(IdentifyError::NotIdentifiable(Box::new(identifiability)));
    }
    let (free, sigma) = (&settings.free, settings.sigma);
    let mut robust =
        identify::robust::identify(machine, all_ident, free, sigma, nominal, &settings.lm, &settings.reject)?;
    if settings.loss != Loss::None {
        // from the least-squares solution already found (the loss's own first fit is
        // then converged at once), and every pose judged against the fit reported
        let start = robust.fit.params.clone();
        robust.fit =
            identify::robust::fit_with_loss(machine, all_ident, free, sigma, &start, &settings.lm, settings.loss)?.0;
        let (stats, cov) = identify::diagnostics::diagnose_with(&problem, &robust.fit, false);
        robust.threshold =
            identify::diagnostics::threshold(settings.reject.alpha, all_ident.len(), cov.dof, cov.k).sqrt();
        robust.stats = stats;
        robust.covariance = cov;
    }
    Ok((robust, identifiability))
}

/// The paper's Table 4 of the verify poses (without the flagged ones, and with the
/// fit before the rejection, where those differ), and in sample.
struct Tables {
    verification: Option<Table4>,
    unflagged: Option<Table4>,
    before_rejection: Option<Table4>,
    in_sample: Table4,
}

/// Rows 3..6 of the residuals of poses that measure no axis (a table of positions)
/// are unknown, not the model's tool axis against zero: NaN, left out of Table 4.
fn axes_unmeasured(obs: &[Observation], mut r: Vec<[f64; 6]>) -> Vec<[f64; 6]> {
    for (o, r) in obs.iter().zip(&mut r) {
        if !o.measures_axis() {
            r[3..].fill(f64::NAN);
        }
    }
    r
}

impl Tables {
    /// `before`/`after`: every pose's residuals; `verify_idx`, `verify`: the verify
    /// poses and their observations, as `run` has them.
    fn new(
        machine: &Machine,
        (verify_idx, verify): (&[usize], &[Observation]),
        ident_idx: &[usize],
        robust: &identify::robust::RobustFit,
        flagged_verify: &[usize],
        (before, after): (&[[f64; 6]], &[[f64; 6]]),
    ) -> Tables {
        let rows = |r: &[[f64; 6]], idx: &[usize]| -> Vec<[f64; 6]> { idx.iter().map(|&i| r[i]).collect() };
        let verification =
            (!verify_idx.is_empty()).then(|| Table4::new(&rows(before, verify_idx), &rows(after, verify_idx)));
        let unflagged_idx: Vec<usize> = verify_idx.iter().copied().filter(|i| !flagged_verify.contains(i)).collect();
        let unflagged = (!flagged_verify.is_empty() && flagged_verify.len() < verify_idx.len())
            .then(|| Table4::new(&rows(before, &unflagged_idx), &rows(after, &unflagged_idx)));
        let before_rejection = (!robust.rejected.is_empty() && !verify_idx.is_empty()).then(|| {
            let first_after = axes_unmeasured(verify, identify::residuals(machine, &robust.first.params, verify));
            Table4::new(&rows(before, verify_idx), &first_after)
        });
        // in sample: the poses the final fit used, in pose order
        let mut kept_idx: Vec<usize> = robust.kept.iter().map(|&i| ident_idx[i]).collect();
        kept_idx.sort_unstable();
        let in_sample = Table4::new(&rows(before, &kept_idx), &rows(after, &kept_idx));
        Tables { verification, unflagged, before_rejection, in_sample }
    }
}

#[cfg(test)]
mod tests;
