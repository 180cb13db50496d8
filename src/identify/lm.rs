//! Weighted Levenberg-Marquardt, generic over a small trait ([`LeastSquares`]:
//! weighted residuals, their Jacobian, and how finely chi2 can be resolved), so that
//! the same solver runs the kinematic identification and the public test problems
//! solvers prove themselves on (the NIST StRD suite, `tests/nist_strd.rs`).
//!
//! The step is Marquardt's, `h = [J'WJ + lambda diag(J'WJ)]^-1 J'W dy`, with the rho
//! test against eps4 = 0.1. Two rules update lambda:
//! - Gavin's (the paper's): lambda0 = 0.01, /10 on an accepted step, x10 on a
//!   rejected one;
//! - Nielsen's (Madsen, Nielsen & Tingleff 2004): lambda0 = 1e-3, on acceptance
//!   lambda * max(1/3, 1 - (2 rho - 1)^3), on rejection lambda * nu with nu doubling.
//!   It loses less time when the quadratic model is poor.
//!
//! The stopping rules are in units of the parameters' uncertainty: the parameters
//! mix degrees near 90 and millimetres near 1, and the errors sought are thousandths
//! of a degree, so a test relative to the parameter value (theta1 = 90 with 1e-3 stops
//! 0.09 deg away) is useless. With H = J'WJ and the gradient g = J'W dy:
//! - gradient: the Newton decrement sqrt(g' H^-1 g), the length of the remaining
//!   Gauss-Newton step in standard deviations, is below `tol_gradient`, or the chi2
//!   it could still gain (its square) is below what chi2 can resolve: the problem's
//!   [`LeastSquares::chi2_floor`], from the magnitudes of what the residuals are
//!   differences of. A minimum within rounding is a minimum, and is reported so;
//! - step: every component of an accepted step is below `tol_step` of that
//!   parameter's standard deviation sqrt(diag H^-1);
//! - chi2: the reduced chi2 is below `tol_chi2` (an exact fit).
//!
//! A fit that stops for another reason (too many iterations, lambda runaway while
//! the remaining step is still significant, a model that turns non-finite) is an
//! outcome with that reason, not an error.

use super::identifiability::IdentifiabilityOptions;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Weighted residuals and Jacobian at one parameter vector.
pub struct Linearised {
    /// `W^(1/2) (y - F(x))`.
    pub rw: DVector<f64>,
    /// `(W^(1/2) dF/dx)'`, m x n: stored transposed, so that each observation's rows
    /// of the Jacobian are one contiguous block of it.
    pub jt: DMatrix<f64>,
}

impl Linearised {
    /// The weighted Jacobian `W^(1/2) dF/dx`, n x m.
    pub fn jw(&self) -> DMatrix<f64> {
        self.jt.transpose()
    }

    /// The rows of the poses `poses` (repeats allowed), in that order: a problem of
    /// those poses linearised at the same point. Each pose has six rows (an
    /// unmeasured row weighs zero), one contiguous block of `jt`.
    pub fn gather(&self, poses: &[usize]) -> Linearised {
        let m = self.jt.nrows();
        let mut rw = DVector::zeros(6 * poses.len());
        let mut jt = DMatrix::zeros(m, 6 * poses.len());
        let from = self.jt.as_slice();
        for (k, (&i, block)) in poses.iter().zip(jt.as_mut_slice().chunks_exact_mut(6 * m)).enumerate() {
            block.copy_from_slice(&from[6 * m * i..6 * m * (i + 1)]);
            rw.rows_mut(6 * k, 6).copy_from(&self.rw.rows(6 * i, 6));
        }
        Linearised { rw, jt }
    }

    /// The normal equations: H = J'WJ, g = J'W dy, and chi2. H goes through one
    /// matrix-matrix product (blocked, SIMD) rather than m^2 separate dot products.
    pub fn normal_equations(&self) -> (DMatrix<f64>, DVector<f64>, f64) {
        (&self.jt * self.jw(), &self.jt * &self.rw, self.rw.norm_squared())
    }
}

/// A weighted nonlinear least-squares problem, as the solver sees it.
pub trait LeastSquares {
    fn n_params(&self) -> usize;
    fn n_residuals(&self) -> usize;
    /// Weighted residuals `W^(1/2)(y - F(x))` and the transposed weighted Jacobian of
    /// F (not of the residual) at `x`.
    fn linearise(&self, x: &[f64]) -> Linearised;
    /// The smallest change of chi2 that can be told from rounding at this point. The
    /// default is 100 ulp of chi2; a problem whose residuals are differences of large
    /// numbers (coordinates of 1000 mm measured to 0.01 mm) says how large.
    fn chi2_floor(&self, lin: &Linearised) -> f64 {
        100.0 * f64::EPSILON * lin.rw.norm_squared()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum LambdaRule {
    /// Gavin 2017, the paper's: lambda0 = 0.01, /10 and x10.
    Gavin,
    /// Nielsen's smooth update with a doubling factor on rejection.
    #[default]
    Nielsen,
}

#[derive(Debug, Clone, Serialize)]
pub struct FitOptions {
    pub rule: LambdaRule,
    /// Start value of lambda (None: the rule's own: 0.01 for Gavin, 1e-3 for Nielsen).
    pub lambda0: Option<f64>,
    /// Acceptance threshold of the rho test.
    pub eps4: f64,
    pub max_iterations: usize,
    pub tol_gradient: f64,
    pub tol_step: f64,
    pub tol_chi2: f64,
    /// Above this lambda no step can lower chi2 any more: stop.
    pub lambda_max: f64,
    pub identifiability: IdentifiabilityOptions,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            // better than the paper's on NIST StRD (24 + 26 of 27 against 22 + 25),
            // the same on the kinematic problems (README, tests/nist_strd.rs)
            rule: LambdaRule::Nielsen,
            lambda0: None,
            eps4: 0.1,
            max_iterations: 100,
            tol_gradient: 1e-6,
            tol_step: 1e-7,
            tol_chi2: 1e-20,
            lambda_max: 1e12,
            identifiability: IdentifiabilityOptions::default(),
        }
    }
}

impl FitOptions {
    /// The lambda a fit starts with: the user's, else the rule's own (0.01 for
    /// Gavin's, 1e-3 for Nielsen's).
    pub fn lambda_start(&self) -> f64 {
        self.lambda0.unwrap_or(match self.rule {
            LambdaRule::Gavin => 0.01,
            LambdaRule::Nielsen => 1e-3,
        })
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// Converged: the remaining Gauss-Newton step is below tol_gradient sigmas, or
    /// what it could gain is below chi2's rounding.
    Gradient,
    /// Converged: the last accepted step was below tol_step sigmas in every parameter.
    Step,
    /// Converged: reduced chi2 below tol_chi2 (the model fits exactly).
    Chi2,
    /// Not converged: the iteration limit was reached.
    MaxIterations,
    /// Not converged: lambda grew past lambda_max without any step lowering chi2,
    /// while the remaining step was still significant.
    LambdaRunaway,
    /// Not converged: the model or the data gave a non-finite value.
    NonFinite,
}

impl Termination {
    pub fn converged(self) -> bool {
        matches!(self, Termination::Gradient | Termination::Step | Termination::Chi2)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Termination::Gradient => "gradient",
            Termination::Step => "step",
            Termination::Chi2 => "chi2",
            Termination::MaxIterations => "max_iterations",
            Termination::LambdaRunaway => "lambda_runaway",
            Termination::NonFinite => "non_finite",
        }
    }

    /// A sentence for the report.
    pub fn describe(self) -> &'static str {
        match self {
            Termination::Gradient => "converged: the remaining step is far below the parameters' uncertainty",
            Termination::Step => "converged: the last step was far below the parameters' uncertainty",
            Termination::Chi2 => "converged: the model fits the poses exactly",
            Termination::MaxIterations => {
                "NOT converged: iteration limit reached (check the start values and the sigmas)"
            }
            Termination::LambdaRunaway => {
                "NOT converged: no step lowers chi2 any more (the data may be inconsistent with the model)"
            }
            Termination::NonFinite => "NOT converged: the model gave non-finite values (check the poses)",
        }
    }
}

/// What the generic solver found.
#[derive(Debug, Clone)]
pub struct Solution {
    pub x: Vec<f64>,
    /// (J'WJ)^-1 at the solution (NaN when singular).
    pub covariance: DMatrix<f64>,
    pub chi2: f64,
    pub iterations: usize,
    /// Model evaluations (residual vectors computed).
    pub evaluations: usize,
    pub lambda: f64,
    pub termination: Termination,
}

/// Cholesky inverse of a symmetric positive definite matrix, or None.
pub fn spd_inverse(h: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    h.clone().cholesky().map(|c| c.inverse())
}

fn all_finite(v: &DVector<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The damped normal equations of one linearisation, in variables scaled by `d`
/// (z = d h): `(Hs + lambda I) z = gs` with `Hs = D^-1 H D^-1`, `gs = D^-1 g`. Solved by
/// Cholesky; when the scaled system is too ill-conditioned for that (cond(J)^2 beyond
/// f64, as in NIST's MGH10), by the SVD of the scaled Jacobian, which does not square
/// the condition number.
struct Damped {
    d: DVector<f64>,
    hs: DMatrix<f64>,
    gs: DVector<f64>,
    /// Cholesky of `Hs` (undamped), kept for the Newton decrement and the covariance.
    chol: Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    /// SVD of `D^-1 J'` (m x n): left vectors U (m x m), singular values, and `V' rw`.
    svd: Option<(DMatrix<f64>, DVector<f64>, DVector<f64>)>,
}

impl Damped {
    fn new(lin: &Linearised, h: &DMatrix<f64>, g: &DVector<f64>, d: &DVector<f64>) -> Damped {
        let m = d.len();
        let hs = DMatrix::from_fn(m, m, |i, j| h[(i, j)] / (d[i] * d[j]));
        let gs = g.component_div(d);
        // reciprocal condition estimate of Hs from its Cholesky factor
        let chol = hs.clone().cholesky();
        let ill = match &chol {
            None => true,
            Some(c) => {
                let l = c.l_dirty();
                let diag: Vec<f64> = (0..m).map(|i| l[(i, i)].abs()).collect();
                let (lo, hi) = diag.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
                !(lo / hi > 1e-6)
            }
        };
        let svd = ill.then(|| {
            let mut jts = lin.jt.clone();
            for (i, mut row) in jts.row_iter_mut().enumerate() {
                row /= d[i];
            }
            let svd = jts.svd(true, true);
            let u = svd.u.unwrap_or_else(|| DMatrix::identity(m, m));
            let vt = svd.v_t.unwrap_or_else(|| DMatrix::zeros(m, lin.rw.len()));
            let vtr = &vt * &lin.rw;
            (u, svd.singular_values, vtr)
        });
        Damped { d: d.clone(), hs, gs, chol, svd }
    }

    /// The step h for `lambda`, and the predicted reduction of chi2.
    fn step(&self, lambda: f64) -> Option<(DVector<f64>, f64)> {
        let m = self.d.len();
        let z = match &self.svd {
            // undamped: the factor at hand is that of Hs + 0 I
            None if lambda == 0.0 => self.chol.as_ref()?.solve(&self.gs),
            None => {
                let mut a = self.hs.clone();
                for j in 0..m {
                    a[(j, j)] += lambda;
                }
                a.cholesky()?.solve(&self.gs)
            }
            Some((u, s, vtr)) => {
                let mut c = DVector::zeros(m);
                for k in 0..s.len().min(m) {
                    let denom = s[k] * s[k] + lambda;
                    if denom > 0.0 {
                        c[k] = s[k] * vtr[k] / denom;
                    }
                }
                u * c
            }
        };
        // predicted reduction: z'(lambda z + gs)
        let predicted = z.dot(&(&z * lambda + &self.gs));
        Some((z.component_div(&self.d), predicted))
    }
}

/// Run weighted LM from `x0`. Never fails: how it ended is in `termination`.
pub fn minimise<P: LeastSquares + ?Sized>(problem: &P, x0: &[f64], opts: &FitOptions) -> Solution {
    minimise_from(problem, x0, problem.linearise(x0), opts)
}

/// [`minimise`] from `x0` whose linearisation `lin` is at hand already (a bootstrap
/// replicate's rows at the full fit's solution are the full fit's rows).
// Long: the Levenberg-Marquardt iteration as one loop in the order of Nielsen's algorithm; its state (x, lambda, nu, the last Jacobian) would otherwise travel through every call.
pub fn minimise_from<P: LeastSquares + ?Sized>(
    problem: &P,
    x0: &[f64],
    lin: Linearised,
    opts: &FitOptions,
) -> Solution {
    let m = problem.n_params();
    let n = problem.n_residuals();
    let mut x = x0.to_vec();
    let mut evaluations = 1;
    let mut lambda = opts.lambda_start();
    let mut nu = 2.0;
    let mut iterations = 0;
    let dof = (n as f64 - m as f64 + 1.0).max(1.0);

    let (mut h_mat, mut g, mut chi2) = lin.normal_equations();
    // what chi2 can resolve: 100 ulp while steps go on being accepted (so that a fit
    // stops where it always did, on tol_gradient); the problem's own floor, from the
    // magnitudes its residuals are differences of, once no step lowers chi2, to tell a
    // minimum within rounding from a runaway
    let ulps = |chi2: f64| 100.0 * f64::EPSILON * chi2;
    let mut floor = problem.chi2_floor(&lin);
    // Marquardt's scaling: sqrt(diag H), the largest seen so far (MINPACK's choice),
    // so that a column that fades far from the solution keeps being damped
    let scale_of = |h: &DMatrix<f64>, prev: Option<&DVector<f64>>| -> DVector<f64> {
        let dmax = h.diagonal().max().max(f64::MIN_POSITIVE).sqrt();
        DVector::from_fn(m, |j, _| {
            let d = h[(j, j)].max(0.0).sqrt().max(1e-10 * dmax);
            prev.map_or(d, |p| d.max(p[j]))
        })
    };
    let mut d = scale_of(&h_mat, None);
    let mut damped = Damped::new(&lin, &h_mat, &g, &d);
    let mut termination = if !all_finite(&lin.rw) || h_mat.iter().any(|v| !v.is_finite()) {
        Some(Termination::NonFinite)
    } else if chi2 / dof < opts.tol_chi2 {
        Some(Termination::Chi2)
    } else if gradient_small(&damped, chi2 / dof, ulps(chi2), opts) {
        Some(Termination::Gradient)
    } else {
        None
    };

    while termination.is_none() {
        if iterations >= opts.max_iterations {
            termination = Some(Termination::MaxIterations);
            break;
        }
        iterations += 1;
        let Some((step, predicted)) = damped.step(lambda) else {
            lambda *= 10.0;
            if lambda > opts.lambda_max {
                termination = Some(Termination::LambdaRunaway);
            }
            continue;
        };
        let x_try: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
        // The trial point is linearised at once: most LM steps are accepted, and the
        // Jacobian costs little more than the residuals it comes with.
        let lin_try = problem.linearise(&x_try);
        evaluations += 1;
        let chi2_try = if all_finite(&lin_try.rw) { lin_try.rw.norm_squared() } else { f64::INFINITY };
        let rho = if predicted > 0.0 { (chi2 - chi2_try) / predicted } else { -1.0 };

        if rho > opts.eps4 {
            x = x_try;
            (h_mat, g, chi2) = lin_try.normal_equations();
            floor = problem.chi2_floor(&lin_try);
            if h_mat.iter().any(|v| !v.is_finite()) {
                termination = Some(Termination::NonFinite);
                break;
            }
            d = scale_of(&h_mat, Some(&d));
            damped = Damped::new(&lin_try, &h_mat, &g, &d);
            match opts.rule {
                LambdaRule::Gavin => lambda = (lambda / 10.0).max(1e-12),
                LambdaRule::Nielsen => {
                    lambda *= (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                    lambda = lambda.max(1e-15);
                    nu = 2.0;
                }
            }
            let s2 = chi2 / dof;
            if s2 < opts.tol_chi2 {
                termination = Some(Termination::Chi2);
            } else if gradient_small(&damped, s2, ulps(chi2), opts) {
                termination = Some(Termination::Gradient);
            } else if newton_decrement(&damped).is_some_and(|dec| dec * dec < s2)
                && let Some(hinv) = &spd_inverse(&h_mat)
            {
                // a step far below the uncertainty ends the fit only where the
                // remaining Gauss-Newton step is below one standard deviation too: a
                // heavily damped step far from the minimum is small as well (tested
                // first: it is the cheaper, and the inverse is needed only then)
                let small =
                    (0..m).all(|j| step[j].abs() < opts.tol_step * (hinv[(j, j)] * s2.max(f64::MIN_POSITIVE)).sqrt());
                if small {
                    termination = Some(Termination::Step);
                }
            }
        } else {
            // no step lowers chi2: at a minimum within rounding, or lambda must grow
            if gradient_small(&damped, chi2 / dof, floor, opts) {
                termination = Some(Termination::Gradient);
                break;
            }
            match opts.rule {
                LambdaRule::Gavin => lambda *= 10.0,
                LambdaRule::Nielsen => {
                    lambda *= nu;
                    nu *= 2.0;
                }
            }
            if lambda > opts.lambda_max {
                termination = Some(Termination::LambdaRunaway);
            }
        }
    }

    let covariance = covariance(&damped, &h_mat);
    Solution {
        x,
        covariance,
        chi2,
        iterations,
        evaluations,
        lambda,
        termination: termination.unwrap_or(Termination::MaxIterations),
    }
}

/// (J'WJ)^-1, through the scaled system (and its SVD where that is ill-conditioned).
fn covariance(damped: &Damped, h: &DMatrix<f64>) -> DMatrix<f64> {
    let m = h.nrows();
    let d = &damped.d;
    let scaled = match &damped.svd {
        None => damped.chol.as_ref().map(|c| c.inverse()),
        Some((u, s, _)) => {
            if s.iter().any(|v| !(*v > 0.0)) {
                None
            } else {
                let inv_s2 = DMatrix::from_diagonal(&s.map(|v| 1.0 / (v * v)));
                Some(u * inv_s2 * u.transpose())
            }
        }
    };
    match scaled {
        Some(c) => DMatrix::from_fn(m, m, |i, j| c[(i, j)] / (d[i] * d[j])),
        None => DMatrix::from_element(m, m, f64::NAN),
    }
}

/// The remaining Gauss-Newton step is below `tol_gradient` standard deviations (the
/// covariance scaled by the reduced chi2 `s2`, so that the rule means the same for any
/// weighting), or the chi2 it would gain (its square) is below `floor`: no step can
/// then be told from rounding.
fn gradient_small(damped: &Damped, s2: f64, floor: f64, opts: &FitOptions) -> bool {
    newton_decrement(damped).is_some_and(|d| d * d < opts.tol_gradient * opts.tol_gradient * s2 || d * d <= floor)
}

/// sqrt(g' H^-1 g): the Gauss-Newton step's length in (unscaled) standard deviations.
fn newton_decrement(damped: &Damped) -> Option<f64> {
    let (z, _) = damped.step(0.0)?;
    let zs = z.component_mul(&damped.d);
    Some(zs.dot(&damped.gs).max(0.0).sqrt())
}
