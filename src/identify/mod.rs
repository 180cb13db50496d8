//! Identification of a machine's parameters from measured poses: the weighted
//! least-squares problem, its identifiability, and the Levenberg-Marquardt solver.

pub mod diagnostics;
pub mod identifiability;
pub mod lm;
pub mod registration;
pub mod robust;
pub mod synthetic;

pub use identifiability::{Direction, DirectionKind, Identifiability};
pub use lm::{FitOptions, LambdaRule, LeastSquares, Linearised, Termination};

use crate::kinematics::{Chain, Columns, Pose};
use crate::machine::{Machine, Sigma};
use nalgebra::{DMatrix, DVector};

/// One measured pose: the joint values commanded and the pose `[x y z i j k]` measured,
/// both in the machine's base frame and units (mm, deg; unit tool axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub q: Vec<f64>,
    pub y: Pose,
    /// The measurement's own std of x y z (mm), where the data gives one (a tracker's
    /// averaging): it adds in quadrature to the sigmas, which stand for the rest of
    /// the measurement's error.
    pub std: Option<[f64; 3]>,
    /// The measured orientation as a rotation vector (rad, base frame), where a 6-DoF
    /// probe measures one: rows 3..6 of the residual are then `log(R_model' R_measured)`
    /// (rad, tool frame) in place of the tool axis, weighted by the i j k sigmas.
    pub rot: Option<[f64; 3]>,
    /// The base frame's axes (columns) in the coordinates of `y`, where `y` is not in
    /// the base frame (a frame identified with the model leaves it in the tracker's):
    /// the sigmas are along the machine's axes, so the position and tool-axis
    /// residuals are weighed in their components along these.
    pub axes: Option<nalgebra::Matrix3<f64>>,
    /// The position's covariance (mm², in the coordinates of `y`) where an instrument
    /// model gives one (a tracker's MPE along and across its beam,
    /// [`crate::uncertainty::TrackerMpe::point_covariance`]): it weighs the position
    /// rows in place of the x y z sigmas, with `std` added on its diagonal.
    pub cov: Option<nalgebra::Matrix3<f64>>,
}

impl Observation {
    /// Whether the pose measures a tool axis or an orientation. A table of positions
    /// alone gives a zero axis (`y[3..6]`): its orientation rows carry nothing.
    pub fn measures_axis(&self) -> bool {
        self.rot.is_some() || self.y[3..6].iter().any(|v| *v != 0.0)
    }

    /// The whitening of the position rows where the observation has a covariance:
    /// `L^-1` with `L L'` the covariance in the components the residual is in (along
    /// `axes` where given). None without one, or where it is not positive definite.
    pub fn position_whitener(&self) -> Option<nalgebra::Matrix3<f64>> {
        let mut c = self.cov?;
        if let Some(s) = self.std {
            for k in 0..3 {
                c[(k, k)] += s[k] * s[k];
            }
        }
        let c = match self.axes {
            Some(a) => a.transpose() * c * a,
            None => c,
        };
        nalgebra::Cholesky::new(c)?.l().try_inverse()
    }

    /// The sigmas of this observation's components.
    pub fn sigma(&self, sigma: &Sigma) -> Sigma {
        match self.std {
            None => *sigma,
            Some(s) => {
                // the point's std is in the coordinates of y: along the sigmas' axes,
                // the diagonal of its rotated covariance
                let s: [f64; 3] = match self.axes {
                    None => s,
                    Some(a) => std::array::from_fn(|k| (0..3).map(|j| (a[(j, k)] * s[j]).powi(2)).sum::<f64>().sqrt()),
                };
                std::array::from_fn(|r| if r < 3 { (sigma[r] * sigma[r] + s[r] * s[r]).sqrt() } else { sigma[r] })
            }
        }
    }
}

/// Whether sigmas measure the tool axis: an infinite axis sigma (weight zero) says
/// that the poses measure positions only (points of an SMR, a table of TCPs).
pub fn axis_measured(sigma: &Sigma) -> bool {
    sigma[3..].iter().all(|s| s.is_finite())
}

/// Measured components per pose: 6, or 3 for positions only.
pub fn rows_measured(sigma: &Sigma) -> usize {
    if axis_measured(sigma) { 6 } else { 3 }
}

/// The sigmas of a session that measures positions only: the axis weighs zero.
pub fn position_only(sigma: Sigma) -> Sigma {
    [sigma[0], sigma[1], sigma[2], f64::INFINITY, f64::INFINITY, f64::INFINITY]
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
    /// Rounding of each weighted residual: the residuals are differences of
    /// coordinates of up to metres, computed in f64 (see [`LeastSquares::chi2_floor`]).
    rounding: Vec<f64>,
    /// Weight of each pose on top of the sigmas (1 unless a robust loss reweights).
    pose_weights: Option<Vec<f64>>,
    /// Whether rows 3..6 are the rotation residual (every pose measures its
    /// orientation and the sigmas weigh it) rather than the tool axis.
    rotation: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error("no poses to identify from: give at least one measured pose")]
    NoPoses,
    #[error(
        "{needed} residuals are needed to identify {params} parameters, but only {have} were given ({poses} poses of 6 components, or 3 for positions only): measure more poses"
    )]
    TooFewPoses { poses: usize, have: usize, needed: usize, params: usize },
    #[error("pose {index} has {got} joint values but machine {machine} has {want} joints")]
    JointCount { index: usize, got: usize, want: usize, machine: String },
    #[error("pose {index} has a value that is not a finite number")]
    NonFinite { index: usize },
    #[error(
        "pose {index}'s position covariance is not positive definite: check the [tracker] mpe terms (each >= 0, not all zero)"
    )]
    BadCovariance { index: usize },
    #[error(
        "{with} of {poses} poses measure an orientation and the others do not: measure it on every pose, or on none (drop the orientation columns)"
    )]
    MixedOrientation { with: usize, poses: usize },
    #[error("no parameter is free: mark at least one `identify = true` in the machine file")]
    NothingFree,
    #[error("{}", .0.refusal())]
    NotIdentifiable(Box<Identifiability>),
    #[error(
        "the model or the sigmas do not describe this session: {would} of {poses} poses would be rejected as gross errors, more than {most} ({:.0} %); check the sigmas (reduced chi2), the machine file and the measurement, or: keep every pose with --no-reject (pipeline: [reject] enabled = false), allow more with --max-rejected SHARE ([reject] max_fraction), or down-weight them with --loss huber|cauchy (loss = \"huber\")",
        share * 100.0
    )]
    TooManyRejected { would: usize, poses: usize, most: usize, share: f64 },
    #[error("the search for gross errors did not settle within {rounds} rounds (a bug: report it with the session)")]
    SearchBound { rounds: usize },
}

impl crate::error::Classified for IdentifyError {
    fn kind(&self) -> crate::error::Kind {
        use crate::error::Kind;
        match self {
            IdentifyError::NoPoses
            | IdentifyError::TooFewPoses { .. }
            | IdentifyError::JointCount { .. }
            | IdentifyError::NonFinite { .. }
            | IdentifyError::BadCovariance { .. }
            | IdentifyError::MixedOrientation { .. }
            | IdentifyError::NothingFree
            | IdentifyError::NotIdentifiable(_)
            | IdentifyError::TooManyRejected { .. } => Kind::Data,
            // the search's bound is meta's failure, not the session's
            IdentifyError::SearchBound { .. } => Kind::Failure,
        }
    }
}

impl<'a> Problem<'a> {
    /// The problem of fitting `free` to `obs`: refused with fewer residuals than
    /// parameters.
    pub fn new(
        machine: &'a Machine,
        obs: &'a [Observation],
        free: Vec<usize>,
        sigma: Sigma,
    ) -> Result<Problem<'a>, IdentifyError> {
        let problem = Problem::for_prediction(machine, obs, free, sigma)?;
        let have = rows_measured(&sigma) * obs.len();
        let params = problem.free.len();
        if have <= params {
            return Err(IdentifyError::TooFewPoses { poses: obs.len(), have, needed: params + 1, params });
        }
        Ok(problem)
    }

    /// The same poses as predictions of a model fitted elsewhere (held-out or verify
    /// poses, poses set aside): their weighted residuals and Jacobian at any
    /// parameters, however few they are.
    pub fn for_prediction(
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
            if o.q
                .iter()
                .chain(o.y.iter())
                .chain(o.std.iter().flatten())
                .chain(o.rot.iter().flatten())
                .chain(o.cov.iter().flat_map(|c| c.iter()))
                .any(|v| !v.is_finite())
            {
                return Err(IdentifyError::NonFinite { index });
            }
            if o.cov.is_some() && o.position_whitener().is_none() {
                return Err(IdentifyError::BadCovariance { index });
            }
        }
        let with = obs.iter().filter(|o| o.rot.is_some()).count();
        if with != 0 && with != obs.len() {
            return Err(IdentifyError::MixedOrientation { with, poses: obs.len() });
        }
        let rotation = with == obs.len() && axis_measured(&sigma);
        let cols = Columns::new(machine, &free);
        // a residual y - F(p) of coordinates of magnitude |y| carries the rounding of
        // both (the measurement through the frame transform, the model through the
        // chain's products): 16 ulp of the magnitude, weighted
        let rounding = obs
            .iter()
            .flat_map(|o| {
                let mut s = o.sigma(&sigma);
                if let Some(c) = o.cov {
                    (0..3).for_each(|k| s[k] = c[(k, k)].sqrt());
                }
                (0..6).map(move |r| 16.0 * f64::EPSILON * o.y[r].abs().max(1.0) / s[r])
            })
            .collect();
        Ok(Problem { machine, obs, free, sigma, cols, rounding, pose_weights: None, rotation })
    }

    /// The residuals that carry a measurement (the degrees of freedom count these):
    /// six per pose, or three where only positions are measured.
    pub fn n_residuals(&self) -> usize {
        rows_measured(&self.sigma) * self.obs.len()
    }

    /// Whether the poses measure the tool axis (else positions only).
    pub fn axis_measured(&self) -> bool {
        axis_measured(&self.sigma)
    }

    /// Whether rows 3..6 are the orientation's rotation vector (a 6-DoF probe).
    pub fn rotation_measured(&self) -> bool {
        self.rotation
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
    /// The same problem with each pose's weight multiplied by `w[i]` (a robust loss).
    pub fn with_pose_weights(mut self, w: Vec<f64>) -> Problem<'a> {
        self.pose_weights = Some(w);
        self
    }

    pub fn linearise(&self, params: &[f64]) -> Linearised {
        // six rows per pose always (an unmeasured axis weighs zero), so that every
        // pose's block sits at the same place
        let n = 6 * self.obs.len();
        let m = self.n_free();
        let mut rw = DVector::zeros(n);
        let mut jt = DMatrix::zeros(m, n);
        let chain = Chain::new(self.machine, params);
        let w0 = self.sigma.map(|s| 1.0 / s);
        for (i, (o, block)) in self.obs.iter().zip(jt.as_mut_slice().chunks_exact_mut(6 * m)).enumerate() {
            let w = if o.std.is_some() { o.sigma(&self.sigma).map(|s| 1.0 / s) } else { w0 };
            // columns 6i..6i+6 of J' are the rows of this pose's Jacobian, row-major
            let pw = self.pose_weights.as_ref().map_or(1.0, |p| p[i].sqrt());
            let r6 = if let (true, Some(rot)) = (self.rotation, o.rot) {
                let (f, rm) = chain.pose_and_angular_jacobian(&o.q, &self.cols, block);
                rotation_rows(&f, &rm, &o.y, &rot, block, m)
            } else {
                let f = chain.pose_and_jacobian(&o.q, &self.cols, block);
                std::array::from_fn(|r| o.y[r] - f[r])
            };
            let r6 = match o.axes {
                Some(a) => along_axes(&a, r6, block, m, !self.rotation),
                None => r6,
            };
            let r6 = whiten_position(o, r6, block, m);
            for (r, row) in block.chunks_exact_mut(m).enumerate() {
                let wr = if r < 3 && o.cov.is_some() { pw } else { w[r] * pw };
                rw[6 * i + r] = r6[r] * wr;
                row.iter_mut().for_each(|v| *v *= wr);
            }
        }
        Linearised { rw, jt }
    }

    /// A shift `dy` of pose `i`'s measurement (x y z i j k, in the coordinates of `y`)
    /// as its weighted residual rows move with it: the rows the parameters answer to
    /// (`dθ = C J'W dy`), weighed exactly as [`Problem::linearise`] weighs them.
    pub fn weigh_shift(&self, i: usize, dy: [f64; 6]) -> [f64; 6] {
        let o = &self.obs[i];
        let w = if o.std.is_some() { o.sigma(&self.sigma).map(|s| 1.0 / s) } else { self.sigma.map(|s| 1.0 / s) };
        let pw = self.pose_weights.as_ref().map_or(1.0, |p| p[i].sqrt());
        let mut none: [f64; 0] = [];
        let r6 = match o.axes {
            Some(a) => along_axes(&a, dy, &mut none, 0, !self.rotation),
            None => dy,
        };
        let r6 = whiten_position(o, r6, &mut none, 0);
        std::array::from_fn(|r| r6[r] * if r < 3 && o.cov.is_some() { pw } else { w[r] * pw })
    }
}

/// The position rows of a residual and its Jacobian block (row-major, `m` columns)
/// whitened by the observation's covariance, where it has one.
fn whiten_position(o: &Observation, r: Pose, block: &mut [f64], m: usize) -> Pose {
    let Some(l_inv) = o.position_whitener() else { return r };
    let v = l_inv * nalgebra::Vector3::new(r[0], r[1], r[2]);
    for c in 0..m {
        let col = l_inv * nalgebra::Vector3::new(block[c], block[m + c], block[2 * m + c]);
        for k in 0..3 {
            block[k * m + c] = col[k];
        }
    }
    [v[0], v[1], v[2], r[3], r[4], r[5]]
}

/// `log(R_model' R_measured)` (rad, tool frame) of a measured rotation vector `rot`.
fn rotation_residual(rm: &nalgebra::Matrix3<f64>, rot: &[f64; 3]) -> nalgebra::Vector3<f64> {
    use crate::kinematics::so3;
    so3::log(&(rm.transpose() * so3::exp(&nalgebra::Vector3::from(*rot))))
}

/// The residual of a pose that measures its orientation: the position difference, and
/// `log(R_model' R_measured)`; the angular velocity rows 3..6 of `block` become that
/// residual's derivative `J_l^-1 R_model' w` (see [`crate::kinematics::so3`]).
fn rotation_rows(f: &Pose, rm: &nalgebra::Matrix3<f64>, y: &Pose, rot: &[f64; 3], block: &mut [f64], m: usize) -> Pose {
    let phi = rotation_residual(rm, rot);
    let d = crate::kinematics::so3::left_jacobian_inverse(&phi) * rm.transpose();
    for c in 0..m {
        let w = nalgebra::Vector3::new(block[3 * m + c], block[4 * m + c], block[5 * m + c]);
        let v = d * w;
        for r in 0..3 {
            block[(3 + r) * m + c] = v[r];
        }
    }
    [y[0] - f[0], y[1] - f[1], y[2] - f[2], phi[0], phi[1], phi[2]]
}

/// A residual and its Jacobian rows in their components along `axes` (`axes' r`): the
/// position, and the tool axis where `axis` (not a rotation vector, which is in the
/// tool's frame already). `axes` is constant, so the Jacobian stays exact.
fn along_axes(axes: &nalgebra::Matrix3<f64>, r: Pose, block: &mut [f64], m: usize, axis: bool) -> Pose {
    let t = axes.transpose();
    let mut out = r;
    for start in if axis { &[0usize, 3][..] } else { &[0usize][..] } {
        let v = t * nalgebra::Vector3::new(r[*start], r[start + 1], r[start + 2]);
        out[*start..start + 3].copy_from_slice(v.as_slice());
        for c in 0..m {
            let col = t * nalgebra::Vector3::new(
                block[start * m + c],
                block[(start + 1) * m + c],
                block[(start + 2) * m + c],
            );
            for k in 0..3 {
                block[(start + k) * m + c] = col[k];
            }
        }
    }
    out
}

/// The kinematic problem as the generic solver sees it: the free parameters, the
/// others held at `base`.
pub struct AtBase<'p, 'a> {
    pub problem: &'p Problem<'a>,
    pub base: Vec<f64>,
}

impl LeastSquares for AtBase<'_, '_> {
    fn n_params(&self) -> usize {
        self.problem.n_free()
    }

    fn n_residuals(&self) -> usize {
        self.problem.n_residuals()
    }

    fn linearise(&self, x: &[f64]) -> Linearised {
        self.problem.linearise(&self.problem.full(&self.base, x))
    }

    fn chi2_floor(&self, lin: &Linearised) -> f64 {
        let d = &self.problem.rounding;
        lin.rw.iter().zip(d).map(|(r, d)| 2.0 * r.abs() * d + d * d).sum::<f64>()
            + 100.0 * f64::EPSILON * lin.rw.norm_squared()
    }
}

/// Everything the solver found, as data.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// Names of the free parameters, in column order.
    pub names: Vec<String>,
    /// Indices of the free parameters in the machine.
    pub free: Vec<usize>,
    /// Full parameter vector at the solution.
    pub params: Vec<f64>,
    /// Values of the free parameters.
    pub identified: Vec<f64>,
    /// (J'WJ)^-1 at the solution.
    pub covariance: DMatrix<f64>,
    pub std: Vec<f64>,
    pub correlation: DMatrix<f64>,
    pub chi2: f64,
    /// chi2 / (n - m + 1), Eq. (14).
    pub reduced_chi2: f64,
    pub n_residuals: usize,
    pub iterations: usize,
    /// Model evaluations (residual vectors computed).
    pub evaluations: usize,
    pub lambda: f64,
    pub termination: Termination,
}

impl FitOutcome {
    pub fn converged(&self) -> bool {
        self.termination.converged()
    }
}

/// The sandwich covariance `A^-1 B A^-1` of the free parameters with the poses as
/// clusters: `A = sum w_i J_i' J_i`, `B = sum w_i^2 (J_i' r_i)(J_i' r_i)'` over the
/// poses' weighted rows (`w` the poses' weights, 1 for least squares). Unlike
/// `(J'WJ)^-1` it holds whatever the sigmas say of a pose's components and their
/// correlations: a tool axis derived from the tip P and the retracted P' shares P's
/// noise, which a diagonal W cannot tell. With `leverage`, each pose's residuals are
/// first divided by `(I - H_ii)^(1/2)`, `H_ii` its block of the hat matrix (Bell &
/// McCaffrey's CR2): a fitted pose's residuals are smaller than its noise, the most
/// for the poses that set a parameter alone. None when `A` is singular.
pub fn sandwich(problem: &Problem, lin: &lm::Linearised, w: &[f64], leverage: bool) -> Option<DMatrix<f64>> {
    let m = problem.n_free();
    let mut a = DMatrix::zeros(m, m);
    for (i, wi) in w.iter().enumerate().take(problem.obs.len()) {
        let j = lin.jt.columns(6 * i, 6);
        a += j * j.transpose() * *wi;
    }
    let ai = lm::spd_inverse(&a)?;
    let mut b = DMatrix::zeros(m, m);
    for (i, wi) in w.iter().enumerate().take(problem.obs.len()) {
        let j = lin.jt.columns(6 * i, 6);
        let mut r = DVector::from(lin.rw.rows(6 * i, 6));
        if leverage {
            let h = j.transpose() * &ai * j * *wi;
            let e = (DMatrix::identity(6, 6) - h).symmetric_eigen();
            // a leverage of 1 (the pose alone sets a combination) leaves nothing to
            // correct from: its residual is 0 whatever the factor
            let inv_sqrt = e.eigenvalues.map(|v| if v > 1e-9 { 1.0 / v.sqrt() } else { 0.0 });
            r = &e.eigenvectors * DMatrix::from_diagonal(&inv_sqrt) * e.eigenvectors.transpose() * r;
        }
        let jr = j * r;
        b += &jr * jr.transpose() * (wi * wi);
    }
    Some(&ai * b * &ai)
}

/// The least-squares fit's sandwich covariance (`sandwich` with unit weights and the
/// leverage correction). None with no more poses than parameters.
pub fn cluster_covariance(problem: &Problem, params: &[f64]) -> Option<DMatrix<f64>> {
    let (n, m) = (problem.obs.len(), problem.n_free());
    if n <= m {
        return None;
    }
    let lin = problem.linearise(params);
    sandwich(problem, &lin, &vec![1.0; n], true)
}

/// Run weighted LM on the kinematic problem from `start` (full parameter vector),
/// without the identifiability check. Never fails: how it ended is in `termination`.
pub fn solve(problem: &Problem, start: &[f64], opts: &FitOptions) -> FitOutcome {
    solve_from(problem, start, problem.linearise(start), opts)
}

/// [`solve`] with the linearisation at `start` given (see [`Linearised::gather`]).
pub fn solve_from(problem: &Problem, start: &[f64], lin: Linearised, opts: &FitOptions) -> FitOutcome {
    let x0: Vec<f64> = problem.free.iter().map(|&i| start[i]).collect();
    let s = lm::minimise_from(&AtBase { problem, base: start.to_vec() }, &x0, lin, opts);
    let m = problem.n_free();
    let n = problem.n_residuals();
    let std: Vec<f64> = (0..m).map(|j| s.covariance[(j, j)].sqrt()).collect();
    let correlation = DMatrix::from_fn(m, m, |i, j| s.covariance[(i, j)] / (std[i] * std[j]));
    FitOutcome {
        names: problem.names(),
        free: problem.free.clone(),
        params: problem.full(start, &s.x),
        identified: s.x,
        covariance: s.covariance,
        std,
        correlation,
        chi2: s.chi2,
        reduced_chi2: s.chi2 / (n as f64 - m as f64 + 1.0).max(1.0),
        n_residuals: n,
        iterations: s.iterations,
        evaluations: s.evaluations,
        lambda: s.lambda,
        termination: s.termination,
    }
}

/// Identify the free parameters from `start` (usually nominal): refuses a set the
/// poses cannot determine, with a proposal of what to fix.
pub fn identify(problem: &Problem, start: &[f64], opts: &FitOptions) -> Result<FitOutcome, IdentifyError> {
    let ident = identifiability::analyse(problem, start, &opts.identifiability);
    if !ident.is_identifiable() {
        return Err(IdentifyError::NotIdentifiable(Box::new(ident)));
    }
    Ok(solve(problem, start, opts))
}

#[cfg(test)]
mod tests;

/// Unweighted residuals `y - F(params)` per pose (mm, and unit-vector components; for
/// a pose that measures its orientation, the rotation vector `log(R_model' R_measured)`
/// in rad in place of the axis).
pub fn residuals(machine: &Machine, params: &[f64], obs: &[Observation]) -> Vec<Pose> {
    let chain = Chain::new(machine, params);
    obs.iter()
        .map(|o| {
            let (f, rm) = chain.pose_and_rotation(&o.q);
            match o.rot {
                Some(rot) => {
                    let phi = rotation_residual(&rm, &rot);
                    [o.y[0] - f[0], o.y[1] - f[1], o.y[2] - f[2], phi[0], phi[1], phi[2]]
                }
                None => std::array::from_fn(|r| o.y[r] - f[r]),
            }
        })
        .collect()
}

/// Position and orientation error norms of a residual.
pub fn error_norms(r: &Pose) -> (f64, f64) {
    ((r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt(), (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]).sqrt())
}
