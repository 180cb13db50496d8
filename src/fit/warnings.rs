//! What a metrologist must not miss in a fit: computed once, here, printed by
//! `meta fit`, recorded in `fit.json` and shown by the report.

use super::thresholds::{BOOT_RATIO_RANGE, CHI2_RANGE, CORRELATION_LIMIT, RANGE_END_SHARE};
use super::verify::change;
use super::{FitReport, PoseIn};
use crate::machine::Machine;

// Long: a list of independent checks, a paragraph each, in the order the report shows them.
pub fn warnings(machine: &Machine, poses: &[PoseIn], rep: &FitReport) -> Vec<String> {
    let mut w = Vec::new();
    let f = &rep.fit;
    if !f.converged() {
        w.push(format!("the identification did not converge: {}", f.termination.describe()));
    }
    if !(CHI2_RANGE.0..=CHI2_RANGE.1).contains(&f.reduced_chi2) {
        w.push(format!(
            "reduced chi2 is {:.3}, far from 1: the sigmas do not describe the measurement noise (or the model misses an error); the stds are scaled by a wrong factor (meta fit shows them scaled by sqrt(chi2) too, and the bootstrap is judged against those)",
            f.reduced_chi2
        ));
    }
    if let Some(t) = &rep.verification {
        for (what, unit, b, a) in [
            ("position", "mm", t.before.position_mean, t.after.position_mean),
            ("orientation", "rad", t.before.orientation_mean, t.after.orientation_mean),
        ] {
            // an orientation that was not fitted (positions only) is verified, not
            // promised
            if a > b && (what == "position" || rep.axis_fitted) {
                w.push(format!(
                    "the identified model is WORSE on the verify poses: {what} error {b:.4} -> {a:.4} {unit} ({}); do not use it, look for bad poses or a model error",
                    change(b, a)
                ));
            }
        }
    }
    if !rep.rejected.is_empty() {
        let names: Vec<String> =
            rep.rejected.iter().map(|(i, r)| format!("{} ({:.1})", poses[*i].pose, r.studentized)).collect();
        w.push(format!(
            "{} identify poses were rejected as gross errors (studentized statistic above {:.1}): {}; they are in rejects.parquet, measure them again",
            rep.rejected.len(),
            rep.threshold,
            names.join(", ")
        ));
    }
    if rep.within_spread > 0 {
        w.push(format!(
            "{} identify poses are beyond the gross-error threshold ({:.1}) but within the spread of the others (Tukey's far fence of the session's statistics) or, fitted, predict the others better than without them: the model's own misfit, kept; a richer model (a compliance term, more error parameters) may describe them",
            rep.within_spread, rep.threshold
        ));
    }
    if !rep.flagged_verify.is_empty() {
        let names: Vec<&str> = rep.flagged_verify.iter().map(|&i| poses[i].pose.as_str()).collect();
        w.push(format!(
            "{} verify poses are far from the identified model (studentized statistic above {:.1}): {}; Table 4 without them is in fit.json (verification_unflagged)",
            names.len(),
            rep.verify_threshold,
            names.join(", ")
        ));
    }
    if let Some(cv) = &rep.cv {
        if cv.overfitting {
            w.push(format!(
                "held-out error is {:.2}x the in-sample error: the model overfits (fix some parameters or measure more poses)",
                cv.position_ratio.max(cv.orientation_ratio)
            ));
        }
        if cv.converged < cv.folds {
            w.push(format!(
                "{} of {} folds did not converge (reasons in cv.parquet)",
                cv.folds - cv.converged,
                cv.folds
            ));
        }
    }
    if let Some(b) = &rep.bootstrap
        && b.converged < b.replicates
    {
        w.push(format!(
            "{} of {} bootstrap replicates did not converge (reasons in bootstrap.parquet)",
            b.replicates - b.converged,
            b.replicates
        ));
    }
    let m = f.names.len();
    for r in 0..m {
        for c in r + 1..m {
            let rho = f.correlation[(r, c)];
            if rho.abs() > CORRELATION_LIMIT {
                w.push(format!(
                    "{} and {} are correlated (rho = {rho:.3}): their values trade off; only their combination is well determined",
                    f.names[r], f.names[c]
                ));
            }
        }
    }
    if let Some(b) = &rep.bootstrap {
        for p in b.params.iter().filter(|p| p.ratio.is_finite()) {
            if !(BOOT_RATIO_RANGE.0..=BOOT_RATIO_RANGE.1).contains(&p.ratio) {
                w.push(format!(
                    "{}: bootstrap std is {:.2}x the covariance std: the linearised uncertainty is not reliable for it",
                    p.name, p.ratio
                ));
            }
        }
    }
    let mut near = Vec::new();
    for p in poses {
        for (j, v) in machine.joints.iter().zip(&p.obs.q) {
            let (lo, hi) = j.range;
            let margin = RANGE_END_SHARE * (hi - lo);
            if hi > lo && (v - lo < margin || hi - v < margin) {
                near.push(format!("{} ({} = {v})", p.pose, j.name));
                break;
            }
        }
    }
    if !near.is_empty() {
        let shown: Vec<&str> = near.iter().take(8).map(String::as_str).collect();
        w.push(format!(
            "{} poses are within {} % of an axis' range end, where the axes may behave differently: {}{}",
            near.len(),
            RANGE_END_SHARE * 100.0,
            shown.join(", "),
            if near.len() > 8 { ", ..." } else { "" }
        ));
    }
    w
}
