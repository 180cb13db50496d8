//! How much of a parameter's uncertainty comes from the base frame. The frame is
//! measured too (an origin point and two fitted lines), and its error moves every
//! measured pose the same way; the fit's covariance, which treats the poses as the
//! only noisy data, cannot see that. Each session re-measures the frame, so between
//! sessions the parameters that absorb a frame rotation (for compound5 theta1, alpha5,
//! alpha6) scatter several times their covariance std.
//!
//! First order: a frame rotation `dR` about the base axes moves the poses by
//! `dy = dR x y`, an origin error by `dy = -dO`; the fit answers with
//! `dp = C J'W dy`. The frame's own uncertainty comes from the line fits: the
//! perpendicular noise of each line's points, over the spread of their stroke.

use crate::dataset::FrameJson;
use crate::dataset::frame_json::Construction;
use crate::identify::{FitOutcome, Observation, Problem};
use crate::machine::Machine;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

pub use crate::dataset::fit_json::FrameUncertainty;

/// The free parameters' response to a shift `dy(i)` of every pose (`dθ = C J'W dy`).
pub type Response<'a> = dyn Fn(&dyn Fn(usize) -> [f64; 6]) -> DVector<f64> + 'a;

/// [`Response`] of `problem`'s parameters, linearised as `lin`, with `c` its
/// `(J'WJ)^-1`: each shift weighed exactly as the fit weighs its pose's rows.
pub fn response<'a>(
    problem: &'a Problem,
    lin: &'a crate::identify::Linearised,
    c: &'a DMatrix<f64>,
) -> impl Fn(&dyn Fn(usize) -> [f64; 6]) -> DVector<f64> + 'a {
    move |dy| {
        let n = lin.jt.ncols() / 6;
        let mut v = DVector::zeros(6 * n);
        for i in 0..n {
            v.rows_mut(6 * i, 6).copy_from_slice(&problem.weigh_shift(i, dy(i)));
        }
        c * (&lin.jt * v)
    }
}

/// From `frame.json`: the lines' straightness and stroke, and which one is primary.
/// None when the frame has no two lines with three points or more.
pub fn from_frame(frame: &FrameJson, machine: &Machine) -> Option<FrameUncertainty> {
    // a frame identified with the model is in the fit's covariance already
    if frame.lines.len() != 2 || frame.construction == Construction::Fit {
        return None;
    }
    let mut per_line = Vec::new();
    for l in &frame.lines {
        let joint = machine.joint_index(&l.axis)?;
        let t: Vec<f64> = l.deviations.iter().map(|p| p.0).collect();
        let n = t.len();
        if n < 3 || !l.straightness_rms_mm.is_finite() {
            return None;
        }
        let rms = l.straightness_rms_mm;
        // 3-D distance from the line: two perpendicular components, 2 of 2n dof used
        let sigma = rms / 2f64.sqrt() * (n as f64 / (n as f64 - 2.0)).sqrt();
        let mean = t.iter().sum::<f64>() / n as f64;
        let s = t.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
        if !(s > 0.0) {
            return None;
        }
        per_line.push((crate::kinematics::joint_direction(machine, joint), sigma, sigma / s.sqrt()));
    }
    let primary = if frame.construction == Construction::Paper { 1 } else { 0 };
    let (u, _, theta_p) = per_line[primary];
    let theta_s = per_line[1 - primary].2;
    let uu = u * u.transpose();
    let cov = (Matrix3::identity() - uu) * theta_p.powi(2) + uu * theta_s.powi(2);
    Some(FrameUncertainty {
        rotation_cov: std::array::from_fn(|r| std::array::from_fn(|c| cov[(r, c)])),
        origin_std_mm: 0.5 * (per_line[0].1 + per_line[1].1),
    })
}

/// Covariance of the free parameters due to the frame's uncertainty: a frame rotation
/// moves several parameters together (theta1, alpha5 and alpha6 for compound5), so the
/// whole matrix matters to a chart of all of them, not only its diagonal.
pub fn propagate(
    machine: &Machine,
    obs: &[Observation],
    fit: &FitOutcome,
    sigma: [f64; 6],
    fu: &FrameUncertainty,
) -> Option<DMatrix<f64>> {
    let problem = Problem::new(machine, obs, fit.free.clone(), sigma).ok()?;
    let lin = problem.linearise(&fit.params);
    Some(share(&response(&problem, &lin, &fit.covariance), obs, fu, fit.free.len()))
}

/// The frame's share of the `m` free parameters' covariance, given the parameters'
/// response to a shift `dy(i)` of every pose: a rotation `dR` moves pose `i` by
/// `dR x y_i` (its axis too), an origin error by `-dO`.
pub fn share(response: &Response, obs: &[Observation], fu: &FrameUncertainty, m: usize) -> DMatrix<f64> {
    let mut g_rot = DMatrix::zeros(m, 3);
    let mut g_org = DMatrix::zeros(m, 3);
    for k in 0..3 {
        let e = Vector3::ith(k, 1.0);
        let rot = response(&|i: usize| {
            let o = &obs[i];
            let p = e.cross(&Vector3::new(o.y[0], o.y[1], o.y[2]));
            let a = e.cross(&Vector3::new(o.y[3], o.y[4], o.y[5]));
            [p.x, p.y, p.z, a.x, a.y, a.z]
        });
        let org = response(&|_: usize| {
            let mut d = [0.0; 6];
            d[k] = 1.0;
            d
        });
        g_rot.set_column(k, &rot);
        g_org.set_column(k, &org);
    }
    let rc = fu.rotation_cov;
    let sr = DMatrix::from_fn(3, 3, |r, c| rc[r][c]);
    &g_rot * sr * g_rot.transpose() + &g_org * g_org.transpose() * fu.origin_std_mm.powi(2)
}
