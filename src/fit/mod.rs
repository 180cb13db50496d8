//! `meta fit`: identification on the identify poses, verification on the verify
//! poses (the paper's Table 4), k-fold cross-validation and a bootstrap of the
//! identification, the last two in parallel.
//!
//! Determinism: every fold and replicate draws from its own stream (seed, index) and
//! the results are collected in index order, so that they do not depend on the number
//! of threads. A fold or replicate that does not converge is kept with its reason.

pub mod frame_uncertainty;
pub mod output;
pub mod resample;
pub mod stage;
pub mod thresholds;
pub mod verify;
pub mod warnings;

use crate::error::DataError;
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
}

/// What a user asks of a fit (flags or a pipeline), before the machine is known.
#[derive(Debug, Clone, Default)]
pub struct Request {
    pub folds: usize,
    pub bootstrap: usize,
    pub seed: u64,
    /// Default: the machine file's.
    pub sigma: Option<Sigma>,
    pub fix: Vec<String>,
    pub free: Vec<String>,
}

impl Settings {
    /// The settings of a fit of `machine` as asked. A pipeline's values arrive here
    /// unchecked by clap, so they are checked again.
    pub fn new(machine: &Machine, r: &Request) -> Result<Settings, DataError> {
        if r.folds == 1 {
            return Err(DataError("folds = 1 leaves nothing to train on: use 0 (no cross-validation) or 2 or more".into()));
        }
        let sigma = r.sigma.unwrap_or(machine.sigma);
        if sigma.iter().any(|s| !(*s > 0.0 && s.is_finite())) {
            return Err(DataError(format!("sigma {sigma:?}: every sigma must be a positive number")));
        }
        Ok(Settings {
            folds: r.folds,
            bootstrap: r.bootstrap,
            seed: r.seed,
            sigma,
            free: free_parameters(machine, &r.fix, &r.free)?,
            frame_uncertainty: None,
            lm: FitOptions::default(),
        })
    }
}

/// The parameters to identify: the machine's `identify = true` set, with `free` added
/// and `fix` taken away (by name).
pub fn free_parameters(machine: &Machine, fix: &[String], free: &[String]) -> Result<Vec<usize>, DataError> {
    let fix = machine.param_indices(fix).map_err(|e| DataError(format!("--fix: {e}")))?;
    let add = machine.param_indices(free).map_err(|e| DataError(format!("--free: {e}")))?;
    Ok((0..machine.params.len())
        .filter(|i| (machine.params[*i].identify || add.contains(i)) && !fix.contains(i))
        .collect())
}

/// Everything `meta fit` found.
#[derive(Debug, Clone)]
pub struct FitReport {
    pub fit: FitOutcome,
    /// Std of each free parameter due to the base frame's uncertainty (None when the
    /// frame's uncertainty is not known).
    pub std_frame: Option<Vec<f64>>,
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
}

impl FitReport {
    /// The covariance std and the frame's, combined (the covariance std alone when the
    /// frame's uncertainty is not known).
    pub fn total_std(&self, c: usize) -> f64 {
        let s = self.fit.std[c];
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

/// Identify, verify, cross-validate and bootstrap. Progress counts the folds and
/// replicates as they finish.
pub fn run(
    machine: &Machine,
    poses: &[PoseIn],
    settings: &Settings,
    progress: &dyn Progress,
) -> Result<FitReport, IdentifyError> {
    let ident = observations(poses, false);
    let verify = observations(poses, true);
    let nominal = machine.nominal();
    let problem = Problem::new(machine, &ident, settings.free.clone(), settings.sigma)?;
    let identifiability = identify::identifiability::analyse(&problem, &nominal, &settings.lm.identifiability);
    let fit = identify::identify(&problem, &nominal, &settings.lm)?;
    let std_frame = settings
        .frame_uncertainty
        .as_ref()
        .and_then(|fu| frame_uncertainty::propagate(machine, &ident, &fit, settings.sigma, fu));

    let all: Vec<Observation> = poses.iter().map(|p| p.obs.clone()).collect();
    let residuals_before = identify::residuals(machine, &nominal, &all);
    let residuals_after = identify::residuals(machine, &fit.params, &all);
    let of_set = |r: &[[f64; 6]], v: bool| -> Vec<[f64; 6]> {
        poses.iter().zip(r).filter(|(p, _)| p.verify == v).map(|(_, r)| *r).collect()
    };
    let verification =
        (!verify.is_empty()).then(|| Table4::new(&of_set(&residuals_before, true), &of_set(&residuals_after, true)));
    let in_sample = Table4::new(&of_set(&residuals_before, false), &of_set(&residuals_after, false));

    progress.start("folds and bootstrap", (settings.folds + settings.bootstrap) as u64);
    let folds = resample::cross_validate(machine, &ident, settings, progress);
    let cv = resample::aggregate(&folds, &in_sample);
    let replicates = resample::bootstrap(machine, &ident, &fit, settings, progress);
    progress.done();
    let bootstrap = resample::summarise(&replicates, &fit);
    Ok(FitReport {
        fit,
        std_frame,
        identifiability,
        n_identify: ident.len(),
        n_verify: verify.len(),
        verification,
        in_sample,
        residuals_before,
        residuals_after,
        folds,
        cv,
        replicates,
        bootstrap,
    })
}

#[cfg(test)]
mod tests;
