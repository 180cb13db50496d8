//! A fit's results as the dataset's rows and `fit.json`, and writing them beside the
//! ingest outputs (`fit.json` last: a reader that finds it finds the tables of the
//! same fit).

use super::{FitReport, PoseIn, Settings};
use crate::dataset::fit_json::{self, FitJson};
use crate::dataset::fit_tables::{self, ParamRow, ResidualRow};
use crate::dataset::{self, InputHash, MachineId};
use crate::machine::Machine;
use crate::table;
use std::path::Path;

pub fn param_rows(machine: &Machine, rep: &FitReport) -> Vec<ParamRow> {
    let f = &rep.fit;
    f.free
        .iter()
        .enumerate()
        .map(|(c, &i)| {
            let p = &machine.params[i];
            let boot = rep.bootstrap.as_ref().map(|b| &b.params[c]);
            let pick = |g: fn(&super::ParamBootstrap) -> f64| boot.map(g).unwrap_or(f64::NAN);
            ParamRow {
                name: p.name.clone(),
                unit: p.unit.as_str().into(),
                nominal: p.nominal,
                identified: f.identified[c],
                deviation: f.identified[c] - p.nominal,
                std: f.std[c],
                std_reported: rep.reported_std(c),
                std_pct: 100.0 * rep.reported_std(c) / f.identified[c].abs(),
                std_frame: rep.std_frame.as_ref().map(|s| s[c]).unwrap_or(f64::NAN),
                std_total: rep.total_std(c),
                std_cluster: rep.cluster_std(c),
                boot_mean: pick(|b| b.mean),
                boot_std: pick(|b| b.std),
                ci_low: pick(|b| b.ci_low),
                ci_high: pick(|b| b.ci_high),
                boot_std_ratio: pick(|b| b.ratio),
                boot_flagged: boot.map(|b| b.flagged),
            }
        })
        .collect()
}

pub fn residual_rows(poses: &[PoseIn], rep: &FitReport) -> Vec<ResidualRow> {
    poses
        .iter()
        .enumerate()
        .zip(rep.residuals_before.iter().zip(&rep.residuals_after))
        .map(|((i, p), (b, a))| {
            let s = &rep.stats[i];
            let rejected = rep.rejected.iter().any(|(k, _)| *k == i);
            ResidualRow {
                pose: p.pose.clone(),
                verify: p.verify,
                before: *b,
                after: *a,
                in_fit: !p.verify && !rejected,
                rejected,
                flagged: rep.flagged_verify.contains(&i),
                leverage: s.leverage,
                studentized_internal: s.internal.sqrt(),
                studentized: s.external.sqrt(),
                cook: s.cook,
                t: s.components,
                t_external: s.components_external,
            }
        })
        .collect()
}

/// The rejects of a fit: each pose rejected as a gross error, with where it came from.
pub fn fit_rejects(poses: &[PoseIn], rep: &FitReport) -> Vec<crate::dataset::Reject> {
    rep.rejected
        .iter()
        .map(|(i, r)| {
            let p = &poses[*i];
            crate::dataset::Reject {
                source: p.source.clone(),
                line: (p.line > 0).then_some(p.line),
                name: p.pose.clone(),
                reason: format!(
                    "gross error: studentized {:.1} > {:.1} (pose {}): the pose is far from the identified model; measure it again",
                    r.studentized, r.threshold, p.pose
                ),
            }
        })
        .collect()
}

fn verification(t: &super::Table4) -> fit_json::Verification {
    fit_json::Verification { before: t.before, after: t.after, table4: t.rows() }
}

pub fn correlation_rows(rep: &FitReport) -> Vec<Vec<f64>> {
    let m = rep.fit.names.len();
    (0..m).map(|r| (0..m).map(|c| rep.fit.correlation[(r, c)]).collect()).collect()
}

pub fn fit_json(
    machine: &Machine,
    poses: &[PoseIn],
    rep: &FitReport,
    settings: &Settings,
    inputs: &[InputHash],
    warnings: &[String],
) -> FitJson {
    let f = &rep.fit;
    FitJson {
        schema: dataset::SCHEMA,
        written_by: dataset::writer(),
        machine: MachineId::of(machine),
        poses_identify: rep.n_identify,
        poses_verify: rep.n_verify,
        parameters: f.names.clone(),
        chi2: f.chi2,
        reduced_chi2: f.reduced_chi2,
        n_residuals: f.n_residuals,
        iterations: f.iterations,
        evaluations: f.evaluations,
        termination: f.termination.as_str().into(),
        termination_note: f.termination.describe().into(),
        converged: f.converged(),
        identifiability: fit_json::IdentifiabilityJson {
            singular_values: rep.identifiability.singular_values.clone(),
            condition_number: rep.identifiability.condition_number,
            undetermined: rep.identifiability.undetermined.len(),
        },
        verification: rep.verification.as_ref().map(verification),
        verification_unflagged: rep.verification_unflagged.as_ref().map(verification),
        verification_before_rejection: rep.verification_before_rejection.as_ref().map(verification),
        rejection: fit_json::RejectionJson {
            enabled: settings.reject.enabled,
            alpha: settings.reject.alpha,
            max_fraction: settings.reject.max_fraction,
            threshold: rep.threshold,
            rejected: rep
                .rejected
                .iter()
                .map(|(i, r)| fit_json::RejectedPose {
                    pose: poses[*i].pose.clone(),
                    studentized: r.studentized,
                    threshold: r.threshold,
                })
                .collect(),
            verify_threshold: rep.verify_threshold,
            flagged_verify: rep.flagged_verify.iter().map(|&i| poses[i].pose.clone()).collect(),
            within_spread: rep.within_spread,
        },
        in_sample: rep.in_sample.after,
        cv: rep.cv.clone(),
        bootstrap: rep.bootstrap.as_ref().map(|b| fit_json::BootstrapJson {
            replicates: b.replicates,
            converged: b.converged,
            failed: b.failed.clone(),
            flagged: b.params.iter().filter(|p| p.flagged).map(|p| p.name.clone()).collect(),
        }),
        settings: fit_json::FitSettingsJson {
            loss: settings.loss,
            lambda_rule: settings.lm.rule,
            folds: settings.folds,
            bootstrap: settings.bootstrap,
            seed: settings.seed,
            sigma: settings.sigma,
            frame_uncertainty: settings.frame_uncertainty.clone(),
        },
        warnings: warnings.to_vec(),
        inputs: inputs.to_vec(),
        outputs: Vec::new(),
        model_selection: rep.selection.clone(),
        request: serde_json::to_value(&settings.request).ok(),
        conformity: rep.uncertainty.as_ref().and_then(|u| u.conformity.clone()),
        iso9283: rep.iso.iso9283.clone(),
        iso230_2: rep.iso.iso230_2.clone(),
    }
}

/// Write the fit's outputs into `dir`, each atomically, `fit.json` last.
pub fn write_all(
    dir: &Path,
    machine: &Machine,
    poses: &[PoseIn],
    rep: &FitReport,
    settings: &Settings,
    inputs: &[InputHash],
    warnings: &[String],
) -> anyhow::Result<()> {
    let names = &rep.fit.names;
    table::write_parquet(&dir.join(dataset::PARAMS), &mut fit_tables::params_frame(&param_rows(machine, rep))?)?;
    table::write_parquet(
        &dir.join(dataset::CORRELATION),
        &mut fit_tables::correlation_frame(names, &correlation_rows(rep))?,
    )?;
    let total = rep.session_covariance();
    let rows: Vec<Vec<f64>> = (0..total.nrows()).map(|i| total.row(i).iter().copied().collect()).collect();
    table::write_parquet(&dir.join(dataset::COVARIANCE), &mut fit_tables::correlation_frame(names, &rows)?)?;
    table::write_parquet(&dir.join(dataset::RESIDUALS), &mut fit_tables::residuals_frame(&residual_rows(poses, rep))?)?;
    table::write_parquet(&dir.join(dataset::CV), &mut fit_tables::cv_frame(&rep.folds)?)?;
    table::write_parquet(&dir.join(dataset::BOOTSTRAP), &mut fit_tables::bootstrap_frame(names, &rep.replicates)?)?;
    // the rejects: the ingest's as they were, and this fit's (a refit replaces them)
    let path = dir.join(dataset::REJECTS);
    let mut staged: Vec<(String, crate::dataset::Reject)> = dataset::records::read_rejects_staged(&path)?
        .into_iter()
        .filter(|(stage, _)| stage != dataset::records::STAGE_FIT)
        .collect();
    staged.extend(fit_rejects(poses, rep).into_iter().map(|r| (dataset::records::STAGE_FIT.to_string(), r)));
    let staged: Vec<(&str, crate::dataset::Reject)> = staged.iter().map(|(s, r)| (s.as_str(), r.clone())).collect();
    table::write_parquet(&path, &mut dataset::records::rejects_frame_staged(&staged)?)?;
    if let Some(a) = &rep.uncertainty {
        table::write_parquet(&dir.join(dataset::TCP_MAP), &mut super::uncertainty_output::map_frame(machine, a)?)?;
        let u = super::uncertainty_output::json(machine, &rep.fit.free, &rep.fit.identified, a);
        crate::atomic::write(&dir.join(dataset::UNCERTAINTY), dataset::json::to_string(&u)?.as_bytes())?;
    }
    let mut json = fit_json(machine, poses, rep, settings, inputs, warnings);
    // the tables' identity: fit.json, written last, says which tables are this fit's
    for name in [
        dataset::PARAMS,
        dataset::CORRELATION,
        dataset::COVARIANCE,
        dataset::RESIDUALS,
        dataset::CV,
        dataset::BOOTSTRAP,
        dataset::TCP_MAP,
        dataset::UNCERTAINTY,
    ] {
        if !dir.join(name).exists() {
            continue;
        }
        json.outputs.push(dataset::hash(name, &dataset::read_bytes(&dir.join(name), "fit")?));
    }
    let json = dataset::json::to_string(&json)?;
    crate::atomic::write(&dir.join(dataset::FIT), json.as_bytes())?;
    Ok(())
}
