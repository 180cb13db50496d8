//! `meta fit`: identification, verification, cross-validation and bootstrap of an
//! ingested dataset, written beside the ingest outputs.

use super::Outcome;
use crate::fit::verify::change;
use crate::fit::{FitReport, Request};
use crate::machine::Machine;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Processed dataset folder (the output of `meta ingest`).
    pub dataset: PathBuf,
    /// Machine (a built-in name or a file); default: the one the dataset was ingested
    /// with (a different one is refused).
    #[arg(long)]
    pub machine: Option<String>,
    /// Folds of the cross-validation over the identify poses (0: none, else 2 or more).
    /// The validation reported: `identify = "auto"` chooses its model with its own 10.
    #[arg(long, default_value = "5", value_parser = super::parse_folds)]
    pub folds: usize,
    /// Bootstrap replicates of the identification (0: none).
    #[arg(long, default_value_t = 1000, value_parser = super::parse_bootstrap)]
    pub bootstrap: usize,
    /// Seed of the fold assignment and the bootstrap resamples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Measurement sigmas x,y,z (mm), i,j,k (rad), each > 0; default: the machine file's.
    #[arg(long, value_parser = super::parse_sigma, allow_hyphen_values = true)]
    pub sigma: Option<[f64; 6]>,
    /// Hold these parameters at nominal (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Identify these as well (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<String>,
    /// Family-wise error of the gross-error test over the poses (Bonferroni).
    #[arg(long, default_value = "0.001", value_parser = super::parse_open_share)]
    pub reject_alpha: f64,
    /// More rejected poses than this share is a data error.
    #[arg(long, default_value = "0.1", value_parser = super::parse_share)]
    pub max_rejected: f64,
    /// Keep every pose: no rejection of gross errors (the diagnostics are still written).
    #[arg(long)]
    pub no_reject: bool,
    /// A robust loss instead of the rejection (IRLS, sandwich covariance).
    #[arg(long, value_enum, default_value = "none")]
    pub loss: crate::identify::robust::Loss,
    /// The solver's lambda update: nielsen (default), or gavin (the paper's).
    #[arg(long, value_enum, default_value = "nielsen")]
    pub lambda_rule: crate::identify::LambdaRule,
    /// Judge the corrected machine against a tolerance (mm; ISO 14253-1): `0.05`
    /// (volumetric) or `volumetric=0.05,axis=0.03`; the standards' figures of the
    /// session's test poses as `iso9283_ap=`, `iso9283_rp=`, `iso230_a=`. Exit 6: does
    /// not conform; 7: not proven.
    #[arg(long, value_parser = super::parse_tolerance)]
    pub tolerance: Option<crate::accuracy::Tolerance>,
}

/// The lines `meta fit` prints.
// Long: the lines `meta fit` prints, one after another.
pub fn summary(machine: &Machine, rep: &FitReport, warnings: &[String], dir: &Path) -> String {
    let f = &rep.fit;
    let mut s = format!(
        "identified {} from {}: {}, {} iterations, reduced chi2 {:.3}\n",
        crate::text::count(f.names.len(), "parameter", "parameters"),
        crate::text::count(rep.n_identify, "pose", "poses"),
        f.termination.describe(),
        f.iterations,
        f.reduced_chi2
    );
    // with a reduced chi2 far from 1 the std scaled by sqrt(chi2) too: the scatter
    // the poses show (boot/cov is then against it)
    let factor = rep.std_scale;
    let scaled = factor != 1.0;
    s += &format!(
        "{:<8} {:>5} {:>12} {:>12} {:>10}{} {:>10}\n",
        "param",
        "unit",
        "nominal",
        "identified",
        "std",
        if scaled { format!(" {:>12}", "std*sqrtchi2") } else { String::new() },
        "boot/cov"
    );
    for (c, &i) in f.free.iter().enumerate() {
        let p = &machine.params[i];
        let ratio = rep.bootstrap.as_ref().map(|b| format!("{:.2}", b.params[c].ratio)).unwrap_or_default();
        s += &format!(
            "{:<8} {:>5} {:>12.4} {:>12.4} {:>10.5}{} {:>10}\n",
            p.name,
            p.unit.as_str(),
            p.nominal,
            f.identified[c],
            f.std[c],
            if scaled { format!(" {:>12.5}", f.std[c] * factor) } else { String::new() },
            ratio
        );
    }
    match &rep.verification {
        Some(t) => {
            s += &format!(
                "verification on {}: position error {:.4} -> {:.4} mm ({}), {}\n",
                crate::text::count(rep.n_verify, "pose", "poses"),
                t.before.position_mean,
                t.after.position_mean,
                change(t.before.position_mean, t.after.position_mean),
                crate::fit::verify::orientation_clause(
                    rep.axis_fitted,
                    t.before.orientation_mean,
                    t.after.orientation_mean,
                    |v| format!("{v:.3e}")
                ),
            )
        }
        None => s += "no verify poses: no verification (give some poses the set `verify` in the axis log)\n",
    }
    if !rep.rejected.is_empty() {
        s +=
            &format!("rejected {} identify poses as gross errors (threshold {:.1})", rep.rejected.len(), rep.threshold);
        if let (Some(b), Some(a)) = (&rep.verification_before_rejection, &rep.verification) {
            s += &format!(
                "; verification position error with them {:.4} mm, without them {:.4} mm",
                b.after.position_mean, a.after.position_mean
            );
        }
        s += "\n";
    }
    if let Some(cv) = &rep.cv {
        s += &format!(
            "cross-validation ({} folds, {} converged): position error {:.4} +- {:.4} mm held out vs {:.4} mm in sample (x{:.2})\n",
            cv.folds, cv.converged, cv.position_mean, cv.position_spread, cv.in_sample_position_mean, cv.position_ratio
        );
    }
    if let Some(b) = &rep.bootstrap {
        let flagged: Vec<&str> = b.params.iter().filter(|p| p.flagged).map(|p| p.name.as_str()).collect();
        s += &format!("bootstrap: {} of {} replicates converged", b.converged, b.replicates);
        if flagged.is_empty() {
            s += "; bootstrap and covariance std agree for every parameter\n";
        } else {
            let (lo, hi) = crate::fit::thresholds::BOOT_RATIO_RANGE;
            s += &format!("; bootstrap/covariance std outside {lo}..{hi} for {}\n", flagged.join(", "));
        }
    }
    if let Some(s9) = &rep.iso.iso9283 {
        s += &format!(
            "ISO 9283 ({} poses): AP {:.4} mm before calibration, {:.4} mm after; RP {:.4} mm\n",
            s9.poses.len(),
            s9.ap_before_mm,
            s9.ap_after_mm,
            s9.rp_mm
        );
    }
    for a in &rep.iso.iso230_2 {
        let f = &a.after;
        s += &format!(
            "ISO 230-2 axis {} ({} targets, {} runs): A {:.4}, E {:.4}, R {:.4}, M {:.4}, B {:.4} mm after calibration\n",
            a.axis, a.targets, a.runs, f.a, f.e, f.r, f.m, f.b
        );
    }
    if let Some(u) = &rep.uncertainty {
        if let Some(w) = crate::fit::tcp_map::worst(&u.map) {
            s += &format!(
                "uncertainty: TCP U (k = 2) up to {:.4} mm over the workspace, {:.4} mm at the measured poses (uncertainty.json, tcp_map.parquet)\n",
                w.expanded_worst, u.measured_max_u
            );
        }
        if let Some(c) = &u.conformity {
            s += &format!("{}\n", super::conformity_line(c));
        }
    }
    for w in warnings {
        s += &format!("warning: {w}\n");
    }
    s += &format!("wrote params, correlation, residuals, cv, bootstrap (.parquet) and fit.json to {}", dir.display());
    s
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let machine =
        args.machine.as_deref().map(|m| crate::machine::builtin::resolve(m, std::path::Path::new("."))).transpose()?;
    let request = Request {
        folds: args.folds,
        bootstrap: args.bootstrap,
        seed: args.seed,
        sigma: args.sigma,
        fix: args.fix.clone(),
        free: args.free.clone(),
        reject: crate::identify::robust::RejectOptions {
            enabled: !args.no_reject,
            alpha: args.reject_alpha,
            max_fraction: args.max_rejected,
        },
        loss: args.loss,
        rule: args.lambda_rule,
        tolerance: args.tolerance,
        monte_carlo: 0,
        monte_carlo_seed: None,
    };
    let progress = super::progress::Terminal::new();
    let f = crate::fit::fit_dataset(&args.dataset, machine.as_ref(), &request, &progress)?;
    say!("{}", summary(&f.machine, &f.report, &f.warnings, &args.dataset));
    let conformity = f.report.uncertainty.as_ref().and_then(|u| u.conformity.as_ref());
    Ok(Outcome::of_conformity(conformity.into_iter()))
}
