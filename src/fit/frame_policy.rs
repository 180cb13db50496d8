//! How a session's base frame enters its fit, in one place: either ingest built it
//! from the origin and the axis lines (the poses are in the base frame, and the
//! frame's own uncertainty is propagated to first order beside the fit's covariance),
//! or the fit identifies it with the model (the poses stay in the tracker's
//! coordinates, the machine's base `frame` link carries the transform, started from a
//! registration of the nominal model onto the poses).

use super::{FitReport, PoseIn, Settings};
use crate::dataset::FrameJson;
use crate::dataset::frame_json::Construction;
use crate::machine::Machine;

/// The base frame's part in a fit.
#[derive(Debug, Clone, PartialEq)]
pub enum FramePolicy {
    /// Built from the lines at ingest: the poses are in the base frame.
    FromLines,
    /// Identified with the model. `positions_only`: the session measures no tool axis
    /// (a table of positions, a robot's probe without its orientation fitted).
    Identified { positions_only: bool },
}

impl FramePolicy {
    /// The policy of a dataset's frame and poses.
    pub fn of(frame: &FrameJson, poses: &[PoseIn]) -> FramePolicy {
        match frame.construction {
            Construction::Fit => FramePolicy::Identified {
                // an SA session keeps its lines and measures the tool axis with P and
                // P'; without lines, only a pose's own measured orientation gives one
                positions_only: frame.lines.is_empty() && !poses.iter().all(|p| p.obs.rot.is_some()),
            },
            Construction::FirstJoint | Construction::Paper => FramePolicy::FromLines,
        }
    }

    /// Whether the frame is part of the model (and so of its covariance).
    pub fn identified(&self) -> bool {
        matches!(self, FramePolicy::Identified { .. })
    }

    /// Set the fit up for the frame: for an identified one, the sigmas of what is
    /// measured, the start registered onto the identify poses, and the residuals
    /// weighed along the registered base axes where the sigmas differ per axis.
    pub fn prepare(
        &self,
        frame: &FrameJson,
        machine: &Machine,
        poses: &mut [PoseIn],
        settings: &mut Settings,
    ) -> Result<(), String> {
        settings.frame_uncertainty = super::frame_uncertainty::from_frame(frame, machine);
        let FramePolicy::Identified { positions_only } = *self else { return Ok(()) };
        if positions_only {
            settings.sigma = crate::identify::position_only(settings.sigma);
        }
        let ident: Vec<crate::identify::Observation> =
            poses.iter().filter(|p| !p.verify).map(|p| p.obs.clone()).collect();
        let reg = crate::identify::registration::start(machine, &machine.nominal(), &ident)?;
        // sigmas that differ per axis are along the machine's axes, and the poses are
        // in the tracker's: the residuals are weighed along the registered base axes
        // (equal sigmas are the same in any axes, and a point's own std is exact in
        // the tracker's)
        let s = settings.sigma;
        let axis_differs = crate::identify::axis_measured(&s) && !(s[3] == s[4] && s[4] == s[5]);
        if !(s[0] == s[1] && s[1] == s[2]) || axis_differs {
            let axes = crate::identify::registration::base_axes(machine, &reg.start);
            for p in poses.iter_mut() {
                p.obs.axes = axes;
            }
        }
        settings.start = Some(reg.start);
        Ok(())
    }

    /// What a parameter held by `identify = "auto"` is held at, in the fit's words.
    pub fn held_at(&self) -> &'static str {
        if self.identified() { "the start (nominal, the base frame registered)" } else { "nominal" }
    }

    /// After the fit: an identified frame's uncertainty is in the covariance already.
    pub fn finish(&self, report: &mut FitReport) {
        if self.identified() {
            report.std_frame = Some(vec![0.0; report.fit.free.len()]);
        }
    }
}
