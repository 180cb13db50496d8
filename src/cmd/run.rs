//! `meta run [PIPELINE]`: ingest, fit and report as a pipeline says; a nightly
//! pipeline processes every new session of a root and tracks drift.

use super::Outcome;
use crate::machine::Machine;
use crate::pipeline::{Mode, Overrides, Pipeline};
use crate::progress::Progress;
use std::path::PathBuf;

use crate::text::shown;

/// `say!` with control characters escaped: a session's name or path (a folder
/// named with a newline) cannot forge a line of the cron log.
macro_rules! say {
    ($($t:tt)*) => {
        crate::cmd::say!("{}", shown(&format!($($t)*)))
    };
}

#[derive(clap::Args, Debug)]
#[command(
    after_help = "Exit codes: 0 all good; 1 failure (I/O, internal); 2 wrong usage; 3 data error (a bad input file, \
a session that could not be processed); 4 drift alarm (a session processed by this run is out of control: a shift or a \
trend of its parameters against the in-control reference); 5 another run holds the lock; 6 a session does not \
conform to the pipeline's [tolerance] (ISO 14253-1); 7 a session's conformity is not proven. A drift alarm goes over 6 \
and 7, and they over a failed session."
)]
pub struct Args {
    /// Pipeline file; default: pipelines/demo.toml (the source checkout's demo), else
    /// pipelines/calibrate.toml (what `meta init` writes), in the current folder.
    pub pipeline: Option<PathBuf>,
    /// Raw input (a session folder; for a nightly pipeline, the root of session folders).
    #[arg(long)]
    pub raw: Option<PathBuf>,
    /// Processed output folder.
    #[arg(long)]
    pub processed: Option<PathBuf>,
    /// Report folder.
    #[arg(long)]
    pub reports: Option<PathBuf>,
    /// Seed of the fold assignment and the bootstrap resamples, over the pipeline's `seed`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Folds of the cross-validation reported (0: none, else 2 or more), over the
    /// pipeline's `folds`; `identify = "auto"` chooses its model with its own 10.
    #[arg(long, value_parser = super::parse_folds)]
    pub folds: Option<usize>,
    /// Bootstrap replicates of the identification (0: none), over the pipeline's `bootstrap`.
    #[arg(long, value_parser = super::parse_bootstrap)]
    pub bootstrap: Option<usize>,
    /// Judge the corrected machine against a tolerance (mm; ISO 14253-1), over the
    /// pipeline's [tolerance]: `0.05` (volumetric) or `volumetric=0.05,axis=0.03`; the
    /// standards' figures as `iso9283_ap=`, `iso9283_rp=`, `iso230_a=`.
    #[arg(long, value_parser = super::parse_tolerance)]
    pub tolerance: Option<crate::accuracy::Tolerance>,
    /// After a documented maintenance: start a new in-control reference at this
    /// session (nightly pipelines); the sessions from it on are its baseline.
    #[arg(long, value_name = "SESSION")]
    pub rebaseline: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let overrides = Overrides {
        raw: args.raw,
        processed: args.processed,
        reports: args.reports,
        seed: args.seed,
        folds: args.folds,
        bootstrap: args.bootstrap,
        tolerance: args.tolerance,
    };
    let path = match args.pipeline {
        Some(p) => p,
        None => default_pipeline()?,
    };
    let p = Pipeline::load(&path)?.resolve(&overrides);
    let machine = p.load_machine()?;
    if let Some(s) = &args.rebaseline {
        if p.mode != Mode::Nightly {
            return Err(crate::error::UsageError(format!(
                "--rebaseline is for nightly pipelines; {} is mode = \"{}\"",
                path.display(),
                match p.mode {
                    Mode::Single => "single",
                    Mode::Plan => "plan",
                    Mode::Verify => "verify",
                    _ => "sessions",
                }
            ))
            .into());
        }
        crate::nightly::check_rebaseline(&p.raw, s)?;
        crate::nightly::drift::rebaseline(&p.processed_dir(), s)?;
        say!("re-baseline: a new in-control reference starts at session {s}");
    }
    match p.mode {
        Mode::Single => single(&p, &machine),
        Mode::Sessions | Mode::Nightly => nightly(&p, &machine),
        Mode::Plan => plan(&p, &machine),
        Mode::Verify => verify(&p, &machine),
    }
}

/// `mode = "verify"`: the model session processed (ingest, fit, report), then every
/// other session of the raw root processed and its poses judged against the model's
/// calibration, the frames named identified again (`meta verify`).
fn verify(p: &Pipeline, machine: &Machine) -> anyhow::Result<Outcome> {
    let progress = super::progress::Terminal::new();
    let (sessions, not_sessions) = crate::nightly::session_dirs(&p.raw)?;
    let model_raw = p.raw.join(&p.verify.model);
    if !sessions.contains(&model_raw) {
        return Err(crate::error::UsageError(format!(
            "[verify] model = \"{}\" is not a session folder of {}: name one of {}",
            p.verify.model,
            p.raw.display(),
            sessions.iter().filter_map(|s| s.file_name()).map(|n| n.to_string_lossy()).collect::<Vec<_>>().join(", ")
        ))
        .into());
    }
    let processed_root = p.processed_dir();
    let reports_root = p.reports_dir();
    let run = |raw: &std::path::Path| {
        let name = raw.file_name().unwrap_or_default();
        let (processed, reports) = (processed_root.join(name), reports_root.join(name));
        crate::pipeline::run_session(raw, &processed, &reports, p, machine, &[], &progress).map(|r| (r, processed))
    };
    let (model_run, model_dir) = run(&model_raw)?;
    print_session(&model_run.summary(&model_raw, &model_dir, &reports_root.join(&p.verify.model)));
    let mut failed = 0;
    for raw in sessions.iter().filter(|s| **s != model_raw) {
        let judged = run(raw).and_then(|(_, dir)| {
            let (m, v) = crate::fit::reverify::reverify_dataset(&dir, &model_dir, &p.verify.register)?;
            super::verify::write(&dir, &model_dir, &m, &v)?;
            Ok(v)
        });
        match judged {
            Ok(v) => say!(
                "verify {}: {}, position error RMS {:.4} mm nominal -> {:.4} mm with the calibration of {} ({}), {} identified again",
                raw.display(),
                crate::text::count(v.poses.len(), "pose", "poses"),
                v.rms.before,
                v.rms.after,
                p.verify.model,
                crate::fit::verify::change(v.rms.before, v.rms.after),
                p.verify.register.join(" and ")
            ),
            Err(e) => {
                failed += 1;
                say!("failed: {}: {}", raw.display(), crate::error::chain_message(&e));
            }
        }
    }
    for (s, why) in &not_sessions {
        say!("skipped: {s}: {why}");
    }
    Ok(if failed > 0 { Outcome::SessionsFailed } else { Outcome::Done })
}

/// `mode = "plan"`: `meta plan` with the pipeline's `[plan]`, and its report.
fn plan(p: &Pipeline, machine: &Machine) -> anyhow::Result<Outcome> {
    let s = &p.plan;
    let out = p.plan_dir();
    let settings = super::plan::Settings {
        stroke: s.stroke.iter().map(|(n, [lo, hi])| (n.clone(), *lo, *hi)).collect(),
        speed: s.speed.iter().map(|(n, v)| (n.clone(), *v)).collect(),
        poses: s.poses,
        target_std: s.target_std.clone(),
        verify: s.verify,
        candidates: s.candidates,
        seed: p.seed,
        criterion: s.criterion,
        positions_only: s.positions_only,
        retract: s.retract,
        nc: s.nc.then_some(super::plan::NcSettings { dwell_s: s.dwell, dialect: s.nc_dialect }),
    };
    for line in super::plan::execute(machine, &settings, &out)? {
        say!("{line}");
    }
    let reports = p.reports_dir().join("plan");
    crate::report::plan_report::write(&out, &reports)
        .map_err(|e| e.context(format!("writing the plan report to {}", reports.display())))?;
    say!("report: {}", reports.join("plan.md").display());
    Ok(Outcome::Done)
}

/// The pipelines `meta run` runs when none is given, in this order.
pub const DEFAULT_PIPELINES: [&str; 2] = ["pipelines/demo.toml", "pipelines/calibrate.toml"];

fn default_pipeline() -> anyhow::Result<PathBuf> {
    DEFAULT_PIPELINES.iter().map(PathBuf::from).find(|p| p.is_file()).ok_or_else(|| {
        let here = std::env::current_dir().map(|d| d.display().to_string()).unwrap_or_else(|_| ".".into());
        crate::error::DataError(format!(
            "no pipeline given, and neither {} exists in {here}: give the pipeline file (meta run PIPELINE), or set up this folder with `meta init`",
            DEFAULT_PIPELINES.join(" nor ")
        ))
        .into()
    })
}

fn single(p: &Pipeline, machine: &Machine) -> anyhow::Result<Outcome> {
    let processed = p.processed_dir();
    let reports = p.reports_dir();
    let progress = super::progress::Terminal::new();
    let run = crate::pipeline::run_session(&p.raw, &processed, &reports, p, machine, &[], &progress)?;
    let summary = run.summary(&p.raw, &processed, &reports);
    print_session(&summary);
    Ok(Outcome::of_conformity(summary.conformity.iter()))
}

/// What one processed session gave: its warnings and rejects (stderr), the ingest,
/// fit and verification lines, the report's warnings and where the report is.
fn print_session(s: &crate::pipeline::SessionSummary) {
    for w in &s.ingest.warnings {
        say_err!("warning: {}", shown(w));
    }
    super::ingest::print_rejects(&s.ingest.rejects, &s.processed.join(crate::dataset::REJECTS));
    say!("{}", s.ingest.line(&s.raw, &s.processed));
    say!("fit: {}, reduced chi2 {:.3}", s.termination, s.reduced_chi2);
    if let Some(t) = &s.verification {
        say!(
            "verification on {}: position error {:.4} -> {:.4} mm ({}), {}",
            crate::text::count(s.n_verify, "pose", "poses"),
            t.before.position_mean,
            t.after.position_mean,
            crate::fit::verify::change(t.before.position_mean, t.after.position_mean),
            crate::fit::verify::orientation_clause(
                s.axis_fitted,
                t.before.orientation_mean,
                t.after.orientation_mean,
                |v| format!("{v:.3e}")
            )
        );
    }
    for w in &s.warnings {
        say!("warning: {w}");
    }
    if let Some(c) = &s.conformity {
        say!("{}", super::conformity_line(c));
    }
    say!("report: {}", s.reports.join("report.md").display());
}

fn nightly(p: &Pipeline, machine: &Machine) -> anyhow::Result<Outcome> {
    let progress = super::progress::Terminal::new();
    let what = if p.mode == Mode::Nightly { "nightly" } else { "sessions" };
    progress.stage(&format!("{what} {}", p.raw.display()));
    let out = crate::nightly::run(p, machine, &progress)?;
    for s in &out.summaries {
        print_session(s);
    }
    say!(
        "{what} {}: {} processed, {} already done, {} failed",
        p.raw.display(),
        crate::text::count(out.processed.len(), "session", "sessions"),
        out.skipped.len(),
        out.failed.len()
    );
    for (s, why) in &out.not_sessions {
        say!("skipped: {s}: {why}");
    }
    for (s, e) in &out.failed {
        say!("failed: {s}: {e}");
    }
    for v in &out.alarms {
        let (what, stat) = match v.alarm {
            crate::nightly::spc::Alarm::Trend => {
                ("trend", format!("MEWMA {:.1} (limit {:.1})", v.mewma, v.mewma_limit))
            }
            _ => ("shift", format!("T2 {:.1} (limit {:.1})", v.t2, v.t2_limit)),
        };
        // the named parameter's own chart first: it, not T2, may be what crossed
        let lead = v.lead.as_ref().map_or(String::new(), |(n, x, l)| {
            let chart = if v.alarm == crate::nightly::spc::Alarm::Trend { "EWMA" } else { "z" };
            format!("{n} {chart} {x:+.1} (limit {l:.1}); ")
        });
        // in the parameters' own units too: a sigma alone does not tell a metrologist
        // whether the machine moved by a micrometre or a millimetre
        let changes: Vec<String> = v.changes.iter().map(|(n, d, u)| format!("{n} {d:+.4} {u}")).collect::<Vec<_>>();
        let changed = if changes.is_empty() {
            String::new()
        } else {
            format!("; change from the reference: {}", changes.join(", "))
        };
        say!("DRIFT ({what}): {}: {lead}{stat}; behind it: {}{changed}", v.session, v.named.join(", "));
    }
    for (s, n) in &out.too_many_rejected {
        say!(
            "REJECTS: {s}: {n} poses rejected as gross errors, more than the pipeline's {} ([drift] max_rejected)",
            p.drift.max_rejected
        );
    }
    // a run that processed nothing yet has written no history to point at
    let history = p.processed_dir().join(crate::nightly::history::HISTORY_NAME);
    if history.exists() {
        say!("history: {}", history.display());
    }
    if p.mode == Mode::Nightly {
        say!("drift report: {}", p.reports_dir().join("drift/drift.md").display());
    }
    let conformity = Outcome::of_conformity(out.summaries.iter().filter_map(|s| s.conformity.as_ref()));
    Ok(if !out.alarms.is_empty() || !out.too_many_rejected.is_empty() {
        Outcome::Drift
    } else if conformity != Outcome::Done {
        conformity
    } else if !out.failed.is_empty() {
        Outcome::SessionsFailed
    } else {
        Outcome::Done
    })
}
