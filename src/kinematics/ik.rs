//! Inverse kinematics of a model with five joints or more: the joint values that put
//! the tool tip at a position and the tool axis along a direction (position exactly,
//! the axis as two angles), by damped Newton from a start (the nominal solution). With
//! more than five joints (a 6R robot) the five conditions leave a freedom (the turn
//! about the tool axis): the damped step takes the smallest change from the start.

use crate::kinematics::{Chain, Pose};
use nalgebra::{Dyn, OMatrix, SMatrix, SVector, U5, Vector3};

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct IkOptions {
    pub max_iterations: usize,
    /// Converged below this position error (mm) ...
    pub tol_position_mm: f64,
    /// ... and this tool-axis error (rad).
    pub tol_axis: f64,
    /// Finite-difference step of the joint Jacobian (mm, deg).
    pub step: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions { max_iterations: 60, tol_position_mm: 1e-9, tol_axis: 1e-12, step: 1e-6 }
    }
}

/// Why the solver stopped without a solution.
#[derive(Debug, Clone, PartialEq)]
pub enum IkFailure {
    NotConverged {
        position_mm: f64,
        axis_rad: f64,
    },
    /// The tool axis came out reversed: the target direction cannot be reached from
    /// this start.
    Reversed,
    NonFinite,
}

impl std::fmt::Display for IkFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IkFailure::NotConverged { position_mm, axis_rad } => write!(
                f,
                "unreachable: no joint values put the tool there (closest {position_mm:.3e} mm, {axis_rad:.3e} rad off)"
            ),
            IkFailure::Reversed => write!(f, "unreachable: the tool axis would point the opposite way"),
            IkFailure::NonFinite => write!(f, "unreachable: the model gave non-finite values"),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    pub iterations: usize,
    pub position_error_mm: f64,
    pub axis_error_rad: f64,
}

/// Two unit vectors perpendicular to `a` (and to each other).
fn perpendiculars(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if a.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = a.cross(&helper).normalize();
    (u, a.cross(&u))
}

/// Errors of a pose against the target: position (mm) and axis angle (rad).
pub fn pose_errors(f: &Pose, target: &Pose) -> (f64, f64) {
    let dp = Vector3::new(f[0] - target[0], f[1] - target[1], f[2] - target[2]).norm();
    let a = Vector3::new(f[3], f[4], f[5]);
    let t = Vector3::new(target[3], target[4], target[5]);
    (dp, a.cross(&t).norm().atan2(a.dot(&t)))
}

/// Axis components are weighted like 1 m of lever, so that the two kinds of error
/// count alike in the damped step.
const AXIS_WEIGHT_MM: f64 = 1000.0;

fn residual(f: &Pose, target: &Pose, u: &Vector3<f64>, v: &Vector3<f64>) -> SVector<f64, 5> {
    let a = Vector3::new(f[3], f[4], f[5]);
    SVector::<f64, 5>::new(
        f[0] - target[0],
        f[1] - target[1],
        f[2] - target[2],
        AXIS_WEIGHT_MM * a.dot(u),
        AXIS_WEIGHT_MM * a.dot(v),
    )
}

/// The fewest joints that can set a position and a tool axis.
pub const MIN_JOINTS: usize = 5;

/// Solve for a chain of at least [`MIN_JOINTS`] joints. `target` is `[x y z i j k]`
/// (the axis need not be unit).
pub fn solve(chain: &Chain, target: &Pose, start: &[f64], opts: &IkOptions) -> Result<IkSolution, IkFailure> {
    let n = start.len();
    if n < MIN_JOINTS {
        return Err(IkFailure::NonFinite);
    }
    let t_axis = Vector3::new(target[3], target[4], target[5]);
    let norm = t_axis.norm();
    if !(norm > 0.0) || target.iter().any(|v| !v.is_finite()) {
        return Err(IkFailure::NonFinite);
    }
    let t_axis = t_axis / norm;
    let target: Pose = [target[0], target[1], target[2], t_axis.x, t_axis.y, t_axis.z];
    let (u, v) = perpendiculars(&t_axis);
    let mut q = start.to_vec();
    let mut f = chain.pose(&q);
    let mut r = residual(&f, &target, &u, &v);
    let mut lambda = 1e-9;
    let mut iterations = 0;
    let done = |f: &Pose| {
        let (p, a) = pose_errors(f, &target);
        p <= opts.tol_position_mm && a <= opts.tol_axis
    };
    while !done(&f) && iterations < opts.max_iterations {
        iterations += 1;
        let mut j = OMatrix::<f64, U5, Dyn>::zeros(n);
        let mut qh = q.clone();
        for c in 0..n {
            qh[c] = q[c] + opts.step;
            let rc = residual(&chain.pose(&qh), &target, &u, &v);
            qh[c] = q[c];
            j.set_column(c, &((rc - r) / opts.step));
        }
        // the damped minimum-norm step J' (J J' + lambda D)^-1 (-r): the five
        // conditions in the row space of J, so that with more than five joints the
        // freedom left (the turn about the tool axis) is not moved (for five joints
        // it is the Newton step itself); J J' is 5 x 5 for any number of joints
        let jjt: SMatrix<f64, 5, 5> = &j * j.transpose();
        let mut accepted = false;
        for _ in 0..12 {
            let mut a = jjt;
            for d in 0..5 {
                a[(d, d)] += lambda * jjt[(d, d)].max(1e-12);
            }
            let Some(y) = a.lu().solve(&(-r)) else {
                lambda *= 10.0;
                continue;
            };
            let step = j.transpose() * y;
            let qn: Vec<f64> = (0..n).map(|c| q[c] + step[c]).collect();
            let fnew = chain.pose(&qn);
            let rn = residual(&fnew, &target, &u, &v);
            if rn.iter().all(|x| x.is_finite()) && rn.norm() < r.norm() {
                q = qn;
                f = fnew;
                r = rn;
                lambda = (lambda / 10.0).max(1e-12);
                accepted = true;
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            break;
        }
    }
    if f.iter().any(|x| !x.is_finite()) {
        return Err(IkFailure::NonFinite);
    }
    let (p, a) = pose_errors(&f, &target);
    if Vector3::new(f[3], f[4], f[5]).dot(&t_axis) < 0.0 {
        return Err(IkFailure::Reversed);
    }
    // converged, or as close as floating point gets (1e-6 mm and 1e-9 rad are the
    // promise; the tolerances ask far less)
    if p <= 1e-7 && a <= 1e-10 {
        Ok(IkSolution { q, iterations, position_error_mm: p, axis_error_rad: a })
    } else {
        Err(IkFailure::NotConverged { position_mm: p, axis_rad: a })
    }
}
