//! What `meta fit` reads (`poses.parquet`) and writes beside it: `params.parquet`,
//! `correlation.parquet`, `residuals.parquet`, `cv.parquet`, `bootstrap.parquet` and
//! `fit.json`. Column names are a contract users script against.

use super::verify::{COMPONENTS, Table4, Table4Row};
use super::{FitReport, PoseIn, Settings};
use crate::identify::Observation;
use crate::ingest::output::InputHash;
use crate::machine::Machine;
use crate::table;
use polars::prelude::*;
use std::path::Path;

/// The poses of `poses.parquet`, joint values in the machine's chain order.
pub fn load_poses(path: &Path, machine: &Machine) -> anyhow::Result<Vec<PoseIn>> {
    let df = table::read_parquet(path)?;
    let pose = table::str_column(&df, "pose", path)?;
    let set = table::str_column(&df, "set", path)?;
    let q: Vec<Vec<f64>> =
        machine.joints.iter().map(|j| table::f64_column(&df, &j.name, path)).collect::<anyhow::Result<_>>()?;
    let y: Vec<Vec<f64>> = COMPONENTS.iter().map(|c| table::f64_column(&df, c, path)).collect::<anyhow::Result<_>>()?;
    let mut out = Vec::with_capacity(pose.len());
    for (r, (name, set)) in pose.into_iter().zip(set).enumerate() {
        let verify = match set.as_str() {
            "identify" => false,
            "verify" => true,
            other => {
                return Err(crate::cli::DataError(format!(
                    "{}, row {}: set `{other}` is neither identify nor verify: ingest the session again",
                    path.display(),
                    r + 1
                ))
                .into());
            }
        };
        let obs = Observation { q: q.iter().map(|c| c[r]).collect(), y: std::array::from_fn(|k| y[k][r]) };
        if obs.q.iter().chain(obs.y.iter()).any(|v| !v.is_finite()) {
            return Err(crate::cli::DataError(format!(
                "{}, row {} (pose `{name}`): a value is missing or not finite: ingest the session again",
                path.display(),
                r + 1
            ))
            .into());
        }
        out.push(PoseIn { pose: name, verify, obs });
    }
    Ok(out)
}

fn f64s(name: &str, v: Vec<f64>) -> Column {
    Column::new(name.into(), v)
}

pub fn params_frame(machine: &Machine, rep: &FitReport) -> PolarsResult<DataFrame> {
    let f = &rep.fit;
    let m = f.free.len();
    let boot = |pick: fn(&super::ParamBootstrap) -> f64| -> Vec<f64> {
        (0..m).map(|c| rep.bootstrap.as_ref().map(|b| pick(&b.params[c])).unwrap_or(f64::NAN)).collect()
    };
    let nominal: Vec<f64> = f.free.iter().map(|&i| machine.params[i].nominal).collect();
    DataFrame::new(
        m,
        vec![
            Column::new("name".into(), f.names.clone()),
            Column::new("unit".into(), f.free.iter().map(|&i| machine.params[i].unit.as_str()).collect::<Vec<_>>()),
            f64s("nominal", nominal.clone()),
            f64s("identified", f.identified.clone()),
            f64s("deviation", (0..m).map(|c| f.identified[c] - nominal[c]).collect()),
            f64s("std", f.std.clone()),
            f64s("std_pct", (0..m).map(|c| 100.0 * f.std[c] / f.identified[c].abs()).collect()),
            f64s("std_frame", (0..m).map(|c| rep.std_frame.as_ref().map(|s| s[c]).unwrap_or(f64::NAN)).collect()),
            f64s("std_total", (0..m).map(|c| rep.total_std(c)).collect()),
            f64s("boot_mean", boot(|b| b.mean)),
            f64s("boot_std", boot(|b| b.std)),
            f64s("ci_low", boot(|b| b.ci_low)),
            f64s("ci_high", boot(|b| b.ci_high)),
            f64s("boot_std_ratio", boot(|b| b.ratio)),
            Column::new(
                "boot_flagged".into(),
                (0..m).map(|c| rep.bootstrap.as_ref().map(|b| b.params[c].flagged)).collect::<Vec<_>>(),
            ),
        ],
    )
}

pub fn correlation_frame(rep: &FitReport) -> PolarsResult<DataFrame> {
    let f = &rep.fit;
    let m = f.names.len();
    let mut cols = vec![Column::new("name".into(), f.names.clone())];
    for (c, n) in f.names.iter().enumerate() {
        cols.push(f64s(n, (0..m).map(|r| f.correlation[(r, c)]).collect()));
    }
    DataFrame::new(m, cols)
}

pub fn residuals_frame(poses: &[PoseIn], rep: &FitReport) -> PolarsResult<DataFrame> {
    let n = poses.len();
    let mut cols = vec![
        Column::new("pose".into(), poses.iter().map(|p| p.pose.as_str()).collect::<Vec<_>>()),
        Column::new(
            "set".into(),
            poses.iter().map(|p| if p.verify { "verify" } else { "identify" }).collect::<Vec<_>>(),
        ),
    ];
    for (tag, r) in [("before", &rep.residuals_before), ("after", &rep.residuals_after)] {
        for (k, c) in COMPONENTS.iter().enumerate() {
            cols.push(f64s(&format!("d{c}_{tag}"), r.iter().map(|e| e[k]).collect()));
        }
        let norms: Vec<(f64, f64)> = r.iter().map(crate::identify::error_norms).collect();
        cols.push(f64s(&format!("position_{tag}"), norms.iter().map(|e| e.0).collect()));
        cols.push(f64s(&format!("orientation_{tag}"), norms.iter().map(|e| e.1).collect()));
    }
    DataFrame::new(n, cols)
}

pub fn cv_frame(rep: &FitReport) -> PolarsResult<DataFrame> {
    let f = &rep.folds;
    let col = |name: &str, pick: fn(&super::FoldResult) -> f64| f64s(name, f.iter().map(pick).collect());
    DataFrame::new(
        f.len(),
        vec![
            Column::new("fold".into(), f.iter().map(|x| x.fold as u32).collect::<Vec<_>>()),
            Column::new("n_train".into(), f.iter().map(|x| x.n_train as u32).collect::<Vec<_>>()),
            Column::new("n_test".into(), f.iter().map(|x| x.n_test as u32).collect::<Vec<_>>()),
            Column::new("termination".into(), f.iter().map(|x| x.termination.as_str()).collect::<Vec<_>>()),
            Column::new("converged".into(), f.iter().map(|x| x.converged).collect::<Vec<_>>()),
            Column::new("iterations".into(), f.iter().map(|x| x.iterations as u32).collect::<Vec<_>>()),
            col("reduced_chi2", |x| x.reduced_chi2),
            col("test_chi2_per_residual", |x| x.test_chi2_per_residual),
            col("position_mean", |x| x.test_position_mean),
            col("position_max", |x| x.test_position_max),
            col("orientation_mean", |x| x.test_orientation_mean),
            col("orientation_max", |x| x.test_orientation_max),
        ],
    )
}

pub fn bootstrap_frame(rep: &FitReport) -> PolarsResult<DataFrame> {
    let r = &rep.replicates;
    let mut cols = vec![
        Column::new("replicate".into(), r.iter().map(|x| x.replicate as u32).collect::<Vec<_>>()),
        Column::new("termination".into(), r.iter().map(|x| x.termination.as_str()).collect::<Vec<_>>()),
        Column::new("converged".into(), r.iter().map(|x| x.converged).collect::<Vec<_>>()),
        Column::new("iterations".into(), r.iter().map(|x| x.iterations as u32).collect::<Vec<_>>()),
        f64s("reduced_chi2", r.iter().map(|x| x.reduced_chi2).collect()),
    ];
    for (c, n) in rep.fit.names.iter().enumerate() {
        cols.push(f64s(n, r.iter().map(|x| x.values[c]).collect()));
    }
    DataFrame::new(r.len(), cols)
}

#[derive(serde::Serialize)]
pub struct FitJson<'a> {
    pub meta_version: &'static str,
    pub machine: &'a str,
    pub poses_identify: usize,
    pub poses_verify: usize,
    pub parameters: &'a [String],
    pub chi2: f64,
    pub reduced_chi2: f64,
    pub n_residuals: usize,
    pub iterations: usize,
    pub evaluations: usize,
    pub termination: &'static str,
    pub termination_note: &'static str,
    pub converged: bool,
    pub identifiability: Identifiability<'a>,
    pub verification: Option<Verification>,
    pub in_sample: &'a super::verify::ErrorStats,
    pub cv: Option<&'a super::CvAggregate>,
    pub bootstrap: Option<BootSummary<'a>>,
    pub settings: &'a Settings,
    pub inputs: &'a [InputHash],
}

#[derive(serde::Serialize)]
pub struct Identifiability<'a> {
    pub singular_values: &'a [f64],
    pub condition_number: f64,
    pub undetermined: usize,
}

#[derive(serde::Serialize)]
pub struct Verification {
    pub before: super::verify::ErrorStats,
    pub after: super::verify::ErrorStats,
    pub table4: Vec<Table4Row>,
}

#[derive(serde::Serialize)]
pub struct BootSummary<'a> {
    pub replicates: usize,
    pub converged: usize,
    pub failed: &'a [(usize, String)],
    pub flagged: Vec<&'a str>,
}

pub fn fit_json(machine: &Machine, rep: &FitReport, settings: &Settings, inputs: &[InputHash]) -> String {
    let f = &rep.fit;
    let out = FitJson {
        meta_version: env!("CARGO_PKG_VERSION"),
        machine: &machine.name,
        poses_identify: rep.n_identify,
        poses_verify: rep.n_verify,
        parameters: &f.names,
        chi2: f.chi2,
        reduced_chi2: f.reduced_chi2,
        n_residuals: f.n_residuals,
        iterations: f.iterations,
        evaluations: f.evaluations,
        termination: f.termination.as_str(),
        termination_note: f.termination.describe(),
        converged: f.converged(),
        identifiability: Identifiability {
            singular_values: &rep.identifiability.singular_values,
            condition_number: rep.identifiability.condition_number,
            undetermined: rep.identifiability.undetermined.len(),
        },
        verification: rep.verification.as_ref().map(|t: &Table4| Verification {
            before: t.before,
            after: t.after,
            table4: t.rows(),
        }),
        in_sample: &rep.in_sample.after,
        cv: rep.cv.as_ref(),
        bootstrap: rep.bootstrap.as_ref().map(|b| BootSummary {
            replicates: b.replicates,
            converged: b.converged,
            failed: &b.failed,
            flagged: b.params.iter().filter(|p| p.flagged).map(|p| p.name.as_str()).collect(),
        }),
        settings,
        inputs,
    };
    // NaN (no verify poses, a failed fold) is written as null.
    serde_json::to_string_pretty(&out).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// Write the fit's outputs into `dir`, each atomically, `fit.json` last: a reader that
/// finds `fit.json` finds the tables of the same fit.
pub fn write_all(
    dir: &Path,
    machine: &Machine,
    poses: &[PoseIn],
    rep: &FitReport,
    settings: &Settings,
    inputs: &[InputHash],
) -> anyhow::Result<()> {
    table::write_parquet(&dir.join("params.parquet"), &mut params_frame(machine, rep)?)?;
    table::write_parquet(&dir.join("correlation.parquet"), &mut correlation_frame(rep)?)?;
    table::write_parquet(&dir.join("residuals.parquet"), &mut residuals_frame(poses, rep)?)?;
    table::write_parquet(&dir.join("cv.parquet"), &mut cv_frame(rep)?)?;
    table::write_parquet(&dir.join("bootstrap.parquet"), &mut bootstrap_frame(rep)?)?;
    crate::atomic::write(&dir.join("fit.json"), fit_json(machine, rep, settings, inputs).as_bytes())?;
    Ok(())
}
