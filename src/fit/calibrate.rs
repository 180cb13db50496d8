//! The fit of poses in memory: the frame's policy, the identifiability's holding
//! (`identify = "auto"`), the identification with its verification, folds and
//! bootstrap, and the warnings. What the fit stage runs between reading a dataset and
//! writing its tables, and what a library user calls on poses of their own.

use super::frame_policy::FramePolicy;
use super::{FitReport, PoseIn, Request, Settings};
use crate::dataset::FrameJson;
use crate::machine::{Machine, Selection};
use crate::progress::Progress;

/// A fit as it came out, with the settings it ran with and its warnings.
#[derive(Debug, Clone)]
pub struct Calibration {
    pub report: FitReport,
    pub settings: Settings,
    pub warnings: Vec<String>,
}

/// Fit `poses` (as ingest made them, with their `frame`) of `machine` as `request`
/// asks. The poses may be changed for the fit (the axes their residuals are weighed
/// along, where the frame is identified with the model).
pub fn calibrate(
    machine: &Machine,
    frame: &FrameJson,
    poses: &mut [PoseIn],
    request: &Request,
    progress: &dyn Progress,
) -> anyhow::Result<Calibration> {
    let mut settings = Settings::new(machine, request)?;
    let policy = FramePolicy::of(frame, poses);
    policy.prepare(frame, machine, poses, &mut settings).map_err(crate::error::DataError)?;
    super::assess::weigh_by_instrument(frame, poses);
    let mut warnings = Vec::new();
    let mut selection = None;
    if machine.identify == Selection::Auto {
        let (free, chosen) =
            super::select::select(machine, poses, &settings).map_err(|e| crate::error::DataError(e.to_string()))?;
        settings.free = free;
        // the model is the one that predicts best: a direction the poses determine
        // poorly is in it because it predicts, not refused
        settings.lm.identifiability.practical_std = f64::INFINITY;
        warnings.push(selection_note(&chosen, policy.held_at()));
        selection = Some(chosen);
    } else if machine.identify == Selection::Structural {
        let (free, fixed) =
            super::auto_free(machine, poses, &settings).map_err(|e| crate::error::DataError(e.to_string()))?;
        settings.free = free;
        if !fixed.is_empty() {
            warnings.push(format!(
                "identify = \"auto\": {} held at {}, which these poses cannot separate from the other parameters (the identifiability analysis' proposal)",
                fixed.join(", "),
                policy.held_at()
            ));
        }
    }
    let mut report =
        super::run(machine, poses, &settings, progress).map_err(|e| crate::error::DataError(e.to_string()))?;
    policy.finish(&mut report);
    report.selection = selection;
    // the standards' figures first: a tolerance may be set on them
    report.iso = super::iso::figures(machine, poses, &report.residuals_before, &report.residuals_after);
    let mut assessment = super::assess::assess(machine, frame, poses, &report, &settings, request.tolerance.as_ref())?;
    if request.monte_carlo > 0 {
        let obs: Vec<_> = super::assess::used_poses(poses, &report).iter().map(|p| p.obs.clone()).collect();
        progress.stage("uncertainty: Monte Carlo");
        let checked = super::monte_carlo::Checked { machine, frame, obs: &obs, report: &report, settings: &settings };
        assessment.monte_carlo = Some(super::monte_carlo::monte_carlo(
            &checked,
            &assessment,
            request.monte_carlo,
            request.monte_carlo_seed.unwrap_or(request.seed),
            progress,
        ));
    }
    report.uncertainty = Some(assessment);
    warnings.extend(super::warnings::warnings(machine, poses, &report));
    warnings.extend(report.iso.notes.iter().cloned());
    Ok(Calibration { report, settings, warnings })
}

/// What `identify = "auto"` held, and why, in one line.
fn selection_note(s: &super::select::ModelSelection, held_at: &str) -> String {
    let c = |size: usize| s.candidates.iter().find(|c| c.size == size);
    let (taken, best) = (c(s.chosen), c(s.best));
    let mut note = format!(
        "identify = \"auto\": {} of {} parameters taken, the smallest model whose {}-fold cross-validated prediction error is within one standard error of the best ({} parameters{})",
        s.chosen,
        s.order.len() + s.held_structural.len(),
        s.folds,
        s.best,
        match (taken, best) {
            (Some(t), Some(b)) =>
                format!(", held-out position RMS {:.4} mm taken, {:.4} mm best", t.position_rms, b.position_rms),
            _ => String::new(),
        }
    );
    if !s.held_structural.is_empty() {
        note += &format!("; held at {held_at}, as the model cannot separate them: {}", s.held_structural.join(", "));
    }
    if !s.held_by_prediction.is_empty() {
        note += &format!("; held as they do not predict better: {}", s.held_by_prediction.join(", "));
    }
    note
}
