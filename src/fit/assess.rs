//! Is the machine good: the uncertainty budget of a fit, the TCP uncertainty map of
//! the corrected model, and the ISO 14253-1 decision where a tolerance is set. What
//! the fit stage adds after the identification (docs/uncertainty.md).

use super::budget::{self, Budget, FrameShare};
use super::conformity::{self, PoseError};
use super::tcp_map::{self, MapPoint};
use super::{FitReport, PoseIn, Settings};
use crate::accuracy::Tolerance;
use crate::dataset::FrameJson;
use crate::dataset::frame_json::Construction;
use crate::dataset::uncertainty_json::Conformity;
use crate::error::DataError;
use crate::identify::Observation;
use crate::machine::Machine;
use crate::uncertainty::Instrument;
use nalgebra::{Matrix3, Vector3};

/// What the fit stage found of the fit's uncertainty.
#[derive(Debug, Clone)]
pub struct Assessment {
    pub budget: Budget,
    pub map: Vec<MapPoint>,
    /// How the map's configurations were chosen.
    pub sampling: String,
    /// The largest U (k = 2, worst direction) at the identify poses (mm).
    pub measured_max_u: f64,
    pub conformity: Option<Conformity>,
    /// The Monte Carlo check, where asked (`Request::monte_carlo`).
    pub monte_carlo: Option<crate::dataset::uncertainty_json::MonteCarloJson>,
}

/// Each pose's position covariance from the session's tracker, where `[tracker]`
/// gives its MPE: it weighs the fit in place of the x y z sigmas.
pub fn weigh_by_instrument(frame: &FrameJson, poses: &mut [PoseIn]) {
    let Some(ins) = &frame.instrument else { return };
    for p in poses {
        p.obs.cov = Some(point_covariance(ins, &p.obs));
    }
}

/// The measurement covariance of a point (mm², in the coordinates of `y`): the MPE's
/// along and across the beam, and the SMR's centring.
pub fn point_covariance(ins: &Instrument, o: &Observation) -> Matrix3<f64> {
    let y = Vector3::new(o.y[0], o.y[1], o.y[2]);
    let c = ins.mpe.point_covariance(&y, &Vector3::from(ins.position_base_mm));
    let smr = ins.smr_centring_um.map_or(0.0, |b| ins.mpe.distribution.standard(b) / 1000.0);
    c + Matrix3::identity() * smr * smr
}

/// The identify poses the final fit used (the rejected ones left out).
pub fn used_poses<'a>(poses: &'a [PoseIn], report: &FitReport) -> Vec<&'a PoseIn> {
    let rejected: Vec<usize> = report.rejected.iter().map(|r| r.0).collect();
    poses.iter().enumerate().filter(|(i, p)| !p.verify && !rejected.contains(i)).map(|(_, p)| p).collect()
}

/// The budget, the map and the decision of `report`'s fit.
pub fn assess(
    machine: &Machine,
    frame: &FrameJson,
    poses: &[PoseIn],
    report: &FitReport,
    settings: &Settings,
    tolerance: Option<&Tolerance>,
) -> Result<Assessment, DataError> {
    let used = used_poses(poses, report);
    let obs: Vec<Observation> = used.iter().map(|p| p.obs.clone()).collect();
    let env: Vec<Option<[f64; 3]>> = used.iter().map(|p| p.env).collect();
    let frame_share = match (&report.frame_covariance, frame.construction) {
        (Some(_), _) => settings.frame_uncertainty.as_ref().map_or(FrameShare::Unknown, FrameShare::Lines),
        (None, Construction::Fit) => FrameShare::InFit,
        (None, _) => FrameShare::Unknown,
    };
    let inputs = budget::Inputs {
        machine,
        obs: &obs,
        env: &env,
        fit: &report.fit,
        sigma: settings.sigma,
        instrument: frame.instrument.as_ref(),
        settings: frame.uncertainty.unwrap_or_default(),
        cluster: report.cluster_covariance.as_ref(),
        frame: frame_share,
        loss: settings.loss,
    };
    let budget = budget::budget(&inputs)
        .ok_or_else(|| DataError("the uncertainty budget: the fit's poses no longer form a problem".into()))?;
    let (qs, sampling) = tcp_map::configurations(machine);
    let map = tcp_map::map(machine, &report.fit.params, &report.fit.free, &budget.total, &qs);
    let measured: Vec<Vec<f64>> = obs.iter().map(|o| o.q.clone()).collect();
    let measured_max_u = tcp_map::map(machine, &report.fit.params, &report.fit.free, &budget.total, &measured)
        .iter()
        .map(|p| p.expanded_worst)
        .fold(0.0, f64::max);
    let conformity = match tolerance {
        None => None,
        Some(t) => Some(judge(machine, frame, poses, report, settings, &budget, t)?),
    };
    Ok(Assessment { budget, map, sampling, measured_max_u, conformity, monte_carlo: None })
}

/// The decision over the verify poses: each one's error under the corrected model,
/// with the measurement's covariance of it (the point's and the common scales').
fn judge(
    machine: &Machine,
    frame: &FrameJson,
    poses: &[PoseIn],
    report: &FitReport,
    settings: &Settings,
    budget: &Budget,
    tol: &Tolerance,
) -> Result<Conformity, DataError> {
    let scale = |name: &str| budget.entries.iter().find(|e| e.name == name).and_then(|e| e.input_u).map(|u| u.0);
    let (expansion, refraction) = (scale("temperature"), scale("refraction"));
    // where the identify poses scatter more than their inputs state (the reduced chi2
    // above its range), a verify point is as noisy: its stated covariance is scaled by
    // the chi2, never down
    let scatter = super::resample::scaled_std_factor(&report.fit).powi(2).max(1.0);
    let errors: Vec<PoseError> = poses
        .iter()
        .zip(&report.residuals_after)
        .filter(|(p, _)| p.verify)
        .map(|(p, r)| {
            let o = &p.obs;
            let y = Vector3::new(o.y[0], o.y[1], o.y[2]);
            let mut cov = match &frame.instrument {
                Some(ins) => point_covariance(ins, o),
                None => Matrix3::from_diagonal(&Vector3::new(settings.sigma[0], settings.sigma[1], settings.sigma[2]))
                    .map(|v| v * v),
            };
            if let Some(s) = o.std {
                cov += Matrix3::from_diagonal(&Vector3::new(s[0] * s[0], s[1] * s[1], s[2] * s[2]));
            }
            cov *= scatter;
            if let Some(u) = expansion {
                cov += y * y.transpose() * (u * u);
            }
            if let (Some(u), Some(ins)) = (refraction, &frame.instrument) {
                let d = y - Vector3::from(ins.position_base_mm);
                cov += d * d.transpose() * (u * u);
            }
            let e = Vector3::new(r[0], r[1], r[2]);
            // in the base axes where the poses are in the tracker's (a frame fitted)
            let (e, cov) = match o.axes {
                Some(a) => (a.transpose() * e, a.transpose() * cov * a),
                None => (e, cov),
            };
            PoseError { pose: p.pose.clone(), error: e, cov }
        })
        .collect();
    if errors.is_empty() {
        return Err(DataError(
            "a tolerance is judged on the verify poses, and this session has none: mark some poses verify in the axis log's set column (or keep verify_fraction above 0)".into(),
        ));
    }
    let mut c = conformity::judge(tol, &errors);
    if tol.on_standards() {
        let more = super::iso::judge_figures(tol, machine, &errors, settings.seed).map_err(DataError)?;
        c.figures.extend(more);
        c.decision = conformity::overall(c.figures.iter().map(|f| f.decision));
    }
    Ok(c)
}
