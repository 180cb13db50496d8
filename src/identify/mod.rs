//! Identification of a machine's parameters from measured poses: the weighted
//! least-squares problem, its identifiability, and the Levenberg-Marquardt solver.

pub mod identifiability;
pub mod lm;
pub mod synthetic;

pub use identifiability::{Direction, DirectionKind, Identifiability};
pub use lm::{FitOptions, FitOutcome, Termination};

use crate::kinematics::{Chain, Columns, Pose};
use crate::machine::{Machine, Sigma};
use nalgebra::{DMatrix, DVector};

/// One measured pose: the joint values commanded and the pose `[x y z i j k]` measured,
/// both in the machine's base frame and units (mm, deg; unit tool axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub q: Vec<f64>,
    pub y: Pose,
}

/// The weighted problem: which parameters are free, the poses, the sigmas.
#[derive(Debug, Clone)]
pub struct Problem<'a> {
    pub machine: &'a Machine,
    pub obs: &'a [Observation],
    /// Indices into `machine.params` of the free parameters, in column order.
    pub free: Vec<usize>,
    pub sigma: Sigma,
    cols: Columns,
}

/// Weighted residuals and Jacobian at one parameter vector.
pub struct Linearised {
    /// `W^(1/2) (y - F(p))`, stacked `[x y z i j k]` per pose.
    pub rw: DVector<f64>,
    /// `(W^(1/2) dF/dp)'` for the free parameters (mm, deg), m x n: stored transposed,
    /// so that each pose's 6 x m Jacobian is one contiguous block of it.
    pub jt: DMatrix<f64>,
}

impl Linearised {
    /// The weighted Jacobian `W^(1/2) dF/dp`, n x m.
    pub fn jw(&self) -> DMatrix<f64> {
        self.jt.transpose()
    }

    /// The normal equations: H = J'WJ, g = J'W dy, and chi2. H goes through one
    /// matrix-matrix product (blocked, SIMD) rather than m^2 separate dot products.
    pub fn normal_equations(&self) -> (DMatrix<f64>, DVector<f64>, f64) {
        (&self.jt * self.jw(), &self.jt * &self.rw, self.rw.norm_squared())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error("no poses to identify from: give at least one measured pose")]
    NoPoses,
    #[error(
        "{needed} residuals are needed to identify {params} parameters, but only {have} were given ({poses} poses of 6 components): measure more poses"
    )]
    TooFewPoses { poses: usize, have: usize, needed: usize, params: usize },
    #[error("pose {index} has {got} joint values but machine {machine} has {want} joints")]
    JointCount { index: usize, got: usize, want: usize, machine: String },
    #[error("pose {index} has a value that is not a finite number")]
    NonFinite { index: usize },
    #[error("no parameter is free: mark at least one `identify = true` in the machine file")]
    NothingFree,
    #[error("{}", .0.refusal())]
    NotIdentifiable(Box<Identifiability>),
}

impl<'a> Problem<'a> {
    pub fn new(
        machine: &'a Machine,
        obs: &'a [Observation],
        free: Vec<usize>,
        sigma: Sigma,
    ) -> Result<Problem<'a>, IdentifyError> {
        if free.is_empty() {
            return Err(IdentifyError::NothingFree);
        }
        if obs.is_empty() {
            return Err(IdentifyError::NoPoses);
        }
        for (index, o) in obs.iter().enumerate() {
            if o.q.len() != machine.joints.len() {
                return Err(IdentifyError::JointCount {
                    index,
                    got: o.q.len(),
                    want: machine.joints.len(),
                    machine: machine.name.clone(),
                });
            }
            if o.q.iter().chain(o.y.iter()).any(|v| !v.is_finite()) {
                return Err(IdentifyError::NonFinite { index });
            }
        }
        let have = 6 * obs.len();
        if have <= free.len() {
            return Err(IdentifyError::TooFewPoses {
                poses: obs.len(),
                have,
                needed: free.len() + 1,
                params: free.len(),
            });
        }
        let cols = Columns::new(machine, &free);
        Ok(Problem { machine, obs, free, sigma, cols })
    }

    pub fn n_residuals(&self) -> usize {
        6 * self.obs.len()
    }

    pub fn n_free(&self) -> usize {
        self.free.len()
    }

    pub fn names(&self) -> Vec<String> {
        self.free.iter().map(|&i| self.machine.params[i].name.clone()).collect()
    }

    /// Full parameter vector with the free ones replaced by `x`.
    pub fn full(&self, base: &[f64], x: &[f64]) -> Vec<f64> {
        let mut p = base.to_vec();
        for (c, &i) in self.free.iter().enumerate() {
            p[i] = x[c];
        }
        p
    }

    /// Weighted residuals and Jacobian.
    pub fn linearise(&self, params: &[f64]) -> Linearised {
        let n = self.n_residuals();
        let m = self.n_free();
        let mut rw = DVector::zeros(n);
        let mut jt = DMatrix::zeros(m, n);
        let chain = Chain::new(self.machine, params);
        let w = self.sigma.map(|s| 1.0 / s);
        for (i, (o, block)) in self.obs.iter().zip(jt.as_mut_slice().chunks_exact_mut(6 * m)).enumerate() {
            // columns 6i..6i+6 of J' are the rows of this pose's Jacobian, row-major
            let f = chain.pose_and_jacobian(&o.q, &self.cols, block);
            for (r, row) in block.chunks_exact_mut(m).enumerate() {
                rw[6 * i + r] = (o.y[r] - f[r]) * w[r];
                row.iter_mut().for_each(|v| *v *= w[r]);
            }
        }
        Linearised { rw, jt }
    }
}

/// Identify the free parameters from `start` (usually nominal): refuses a set the
/// poses cannot determine, with a proposal of what to fix.
pub fn identify(problem: &Problem, start: &[f64], opts: &FitOptions) -> Result<FitOutcome, IdentifyError> {
    let ident = identifiability::analyse(problem, start, &opts.identifiability);
    if !ident.is_identifiable() {
        return Err(IdentifyError::NotIdentifiable(Box::new(ident)));
    }
    Ok(lm::solve(problem, start, opts))
}

#[cfg(test)]
mod tests;

/// Unweighted residuals `y - F(params)` per pose (mm, and unit-vector components).
pub fn residuals(machine: &Machine, params: &[f64], obs: &[Observation]) -> Vec<Pose> {
    let chain = Chain::new(machine, params);
    obs.iter()
        .map(|o| {
            let f = chain.pose(&o.q);
            std::array::from_fn(|r| o.y[r] - f[r])
        })
        .collect()
}

/// Position and orientation error norms of a residual.
pub fn error_norms(r: &Pose) -> (f64, f64) {
    ((r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt(), (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]).sqrt())
}
