//! A calibration checked on another day: the chain one session identified is kept, the
//! frames named (the base, the tool point) are identified again on a new session's
//! poses, and the paper's Table 4 says what the old calibration is worth there. Before:
//! the nominal model, its frames registered the same way; after: the calibration.
//! Users measure again after a shift, a move or a repair; the tracker stands elsewhere
//! and the probe sits anew, while the joints' geometry should hold.
//!
//! Re-registration is fitted on the poses it judges, so its error is in-sample for
//! the frames' few parameters (9 of a base and a tool point): it is the error of the
//! chain, not a prediction of the frames.

use super::{PoseIn, Table4};
use crate::dataset::{self, Dataset, fitted};
use crate::error::{DataError, UsageError};
use crate::identify::{self, FitOptions, Observation, Problem, registration};
use crate::machine::{LinkKind, Machine, Sigma};
use std::path::Path;

/// What `meta verify` found.
#[derive(Debug, Clone)]
pub struct Reverified {
    /// The parameters identified again (indices into the machine's).
    pub register: Vec<usize>,
    /// Before (nominal, registered) and after (the calibration, registered), on every
    /// pose of the new session.
    pub table: Table4,
    pub before: Vec<[f64; 6]>,
    pub after: Vec<[f64; 6]>,
    /// The full parameter vectors after the registration.
    pub params_before: Vec<f64>,
    pub params_after: Vec<f64>,
    /// The calibration with its own frames, not registered again (None when the new
    /// session's frame differs in kind): what carrying the old frames over gives.
    pub transfer: Option<Table4>,
    pub poses: Vec<String>,
    /// RMS of the 3-D position error (mm): before, after, and carried over.
    pub rms: Rms,
    /// Whether the new session measured orientation (else its rows are left out).
    pub orientation: bool,
}

impl Reverified {
    /// Table 4's rows of what the session measured: positions only leave the
    /// orientation rows out (their numbers would be of the nominal tool axis).
    pub fn rows(&self) -> Vec<crate::dataset::fit_json::Table4Row> {
        rows_measured(&self.table, self.orientation)
    }
}

fn rows_measured(t: &Table4, orientation: bool) -> Vec<crate::dataset::fit_json::Table4Row> {
    t.rows().into_iter().filter(|r| orientation || r.unit != "rad").collect()
}

/// The root mean square of the position error norms (mm), the figure robot
/// calibration papers quote.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Rms {
    pub before: f64,
    pub after: f64,
    pub transfer: f64,
}

/// RMS of the position error norms of residuals `r` (mm).
pub fn position_rms(r: &[[f64; 6]]) -> f64 {
    let s: f64 = r.iter().map(|e| e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sum();
    (s / r.len().max(1) as f64).sqrt()
}

/// The parameters `names` stand for: `base` the first link's (a `frame`), `tool` the
/// last link's position (and its rotation where the poses measure orientation), any
/// other name a parameter of the machine.
pub fn register_set(machine: &Machine, names: &[String], orientation: bool) -> Result<Vec<usize>, String> {
    let frame_params = |link: Option<&crate::machine::Link>, fields: usize| -> Result<Vec<usize>, String> {
        match link.map(|l| &l.kind) {
            Some(kind @ LinkKind::Frame { .. }) => {
                Ok(kind.fields().take(fields).flat_map(|(_, f)| f.params.iter().map(|p| p.0)).collect())
            }
            // a machine without that frame link (a machine tool whose base frame each
            // session's ingest builds from its own lines): nothing to identify again
            _ => Ok(Vec::new()),
        }
    };
    let mut out = Vec::new();
    for n in names {
        match n.as_str() {
            "base" => out.extend(frame_params(machine.links.first(), 6).map_err(|e| format!("--register base: {e}"))?),
            "tool" => out.extend(
                frame_params(machine.links.last(), if orientation { 6 } else { 3 })
                    .map_err(|e| format!("--register tool: {e}"))?,
            ),
            other => out.push(machine.param_index(other).ok_or_else(|| {
                format!("--register {other}: not base, tool or a parameter of machine {}", machine.name)
            })?),
        }
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// Register `model` onto `obs` by the parameters `register`: a closed-form start (the
/// base by Kabsch, the tool point by least squares), then LM on those alone.
fn register(
    machine: &Machine,
    model: &[f64],
    obs: &[Observation],
    register: &[usize],
    sigma: Sigma,
    lm: &FitOptions,
) -> Result<Vec<f64>, DataError> {
    if register.is_empty() {
        return Ok(model.to_vec());
    }
    let start = match registration::start(machine, model, obs) {
        Ok(r) => r.start,
        Err(_) => model.to_vec(),
    };
    // only what is named moves: the start's other values are the model's
    let mut p = model.to_vec();
    for &i in register {
        p[i] = start[i];
    }
    let problem = Problem::new(machine, obs, register.to_vec(), sigma).map_err(|e| DataError(e.to_string()))?;
    let out = identify::solve(&problem, &p, lm);
    if !out.params.iter().all(|v| v.is_finite()) {
        return Err(DataError("the registration diverged: check that the session measured this machine".into()));
    }
    Ok(out.params)
}

/// Judge the calibration `calibrated` on the poses `poses` of another session.
pub fn reverify(
    machine: &Machine,
    calibrated: &[f64],
    poses: &[PoseIn],
    register_idx: &[usize],
    sigma: Sigma,
    lm: &FitOptions,
) -> Result<Reverified, DataError> {
    let obs: Vec<Observation> = poses.iter().map(|p| p.obs.clone()).collect();
    if obs.len() < 3 {
        return Err(DataError(format!("{} poses: a registration needs at least 3", obs.len())));
    }
    let orientation = obs.iter().all(|o| o.rot.is_some());
    let sigma = if orientation { sigma } else { identify::position_only(sigma) };
    let params_before = register(machine, &machine.nominal(), &obs, register_idx, sigma, lm)?;
    let params_after = register(machine, calibrated, &obs, register_idx, sigma, lm)?;
    let before = identify::residuals(machine, &params_before, &obs);
    let after = identify::residuals(machine, &params_after, &obs);
    let carried = identify::residuals(machine, calibrated, &obs);
    let rms = Rms { before: position_rms(&before), after: position_rms(&after), transfer: position_rms(&carried) };
    let transfer = Some(Table4::new(&before, &carried));
    Ok(Reverified {
        rms,
        register: register_idx.to_vec(),
        table: Table4::new(&before, &after),
        before,
        after,
        params_before,
        params_after,
        transfer,
        poses: poses.iter().map(|p| p.pose.clone()).collect(),
        orientation,
    })
}

/// `meta verify`: the calibration of the fitted dataset `model` judged on the ingested
/// dataset `new`, which must have been ingested with the same machine.
pub fn reverify_dataset(new: &Path, model: &Path, names: &[String]) -> anyhow::Result<(Machine, Reverified)> {
    let model_ds = Dataset::new(model);
    let machine = model_ds.machine(None)?;
    let calibrated = fitted::identified_params(&model_ds, &machine)?;
    let new_ds = Dataset::new(new);
    let new_machine = new_ds.machine(None)?;
    if dataset::MachineId::of(&new_machine) != dataset::MachineId::of(&machine) {
        return Err(UsageError(format!(
            "{} was ingested with machine {} and {} fitted with {} (another definition): ingest the new session with --machine {}",
            new.display(),
            new_machine.name,
            model.display(),
            machine.name,
            model_ds.path(dataset::MACHINE).display()
        ))
        .into());
    }
    let poses = super::stage::load_poses(&new_ds, &machine)?;
    let orientation = poses.iter().all(|p| p.obs.rot.is_some());
    let register_idx = register_set(&machine, names, orientation).map_err(UsageError)?;
    let out = reverify(&machine, &calibrated, &poses, &register_idx, machine.sigma, &FitOptions::default())
        .map_err(|e| anyhow::Error::new(e).context(new.display().to_string()))?;
    Ok((machine, out))
}

/// `verify.json`: what `meta verify` found, beside the new session's poses.
pub const VERIFY: &str = "verify.json";

#[derive(serde::Serialize)]
struct VerifyJson<'a> {
    schema: u32,
    written_by: String,
    model: String,
    machine: dataset::MachineId,
    poses: usize,
    /// Parameter name -> (nominal model registered, calibration registered).
    registered: std::collections::BTreeMap<&'a str, [f64; 2]>,
    position_rms_mm: Rms,
    table4: Vec<dataset::fit_json::Table4Row>,
    transfer: Option<Vec<dataset::fit_json::Table4Row>>,
    /// Per pose: (pose, position error before, after, mm).
    per_pose: Vec<(&'a str, f64, f64)>,
}

/// Write `verify.json` into the new session's dataset folder; returns its path.
pub fn write(new: &Path, model: &Path, machine: &Machine, v: &Reverified) -> anyhow::Result<std::path::PathBuf> {
    let norm = |r: &[f64; 6]| identify::error_norms(r).0;
    let json = VerifyJson {
        schema: dataset::SCHEMA,
        written_by: dataset::writer(),
        model: model.display().to_string(),
        machine: dataset::MachineId::of(machine),
        poses: v.poses.len(),
        registered: v
            .register
            .iter()
            .map(|&i| (machine.params[i].name.as_str(), [v.params_before[i], v.params_after[i]]))
            .collect(),
        position_rms_mm: v.rms,
        table4: v.rows(),
        transfer: v.transfer.as_ref().map(|t| rows_measured(t, v.orientation)),
        per_pose: v
            .poses
            .iter()
            .zip(v.before.iter().zip(&v.after))
            .map(|(p, (b, a))| (p.as_str(), norm(b), norm(a)))
            .collect(),
    };
    let text = serde_json::to_string_pretty(&json)? + "\n";
    let path = new.join(VERIFY);
    crate::atomic::write(&path, text.as_bytes())
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}
