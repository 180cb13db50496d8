//! The fit of poses in memory: the frame's policy, the identifiability's holding
//! (`identify = "auto"`), the identification with its verification, folds and
//! bootstrap, and the warnings. What the fit stage runs between reading a dataset and
//! writing its tables, and what a library user calls on poses of their own.

use super::frame_policy::FramePolicy;
use super::{FitReport, PoseIn, Request, Settings};
use crate::dataset::FrameJson;
use crate::machine::Machine;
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
    let mut warnings = Vec::new();
    if machine.auto_identify {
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
    warnings.extend(super::warnings::warnings(machine, poses, &report));
    Ok(Calibration { report, settings, warnings })
}
