//! Weighted Levenberg-Marquardt in Gavin's form (Gavin 2017, as model.md restates it):
//! `h = [J'WJ + lambda diag(J'WJ)]^-1 J'W dy`, lambda0 = 0.01, the rho test against
//! eps4 = 0.1, lambda divided by 10 on an accepted step and multiplied by 10 on a
//! rejected one.
//!
//! The stopping rules are in units of the parameters' uncertainty: the parameters mix
//! degrees near 90 and millimetres near 1, and the errors sought are thousandths of a
//! degree, so a test relative to the parameter value (theta1 = 90 with 1e-3 stops
//! 0.09 deg away) is useless. With H = J'WJ and the gradient g = J'W dy:
//! - gradient: the Newton decrement sqrt(g' H^-1 g), the length of the remaining
//!   Gauss-Newton step measured in standard deviations, is below `tol_gradient`, or
//!   the chi2 it could still gain is below chi2's floating-point resolution;
//! - step: every component of an accepted step is below `tol_step` of that
//!   parameter's standard deviation sqrt(diag H^-1);
//! - chi2: the reduced chi2 is below `tol_chi2` (an exact fit).
//! A fit that stops for another reason (too many iterations, lambda runaway, a model
//! that turns non-finite) is an outcome with that reason, not an error.

use super::Problem;
use super::identifiability::IdentifiabilityOptions;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct FitOptions {
    pub lambda0: f64,
    /// Acceptance threshold of the rho test.
    pub eps4: f64,
    pub lambda_down: f64,
    pub lambda_up: f64,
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
            lambda0: 0.01,
            eps4: 0.1,
            lambda_down: 10.0,
            lambda_up: 10.0,
            max_iterations: 100,
            tol_gradient: 1e-6,
            tol_step: 1e-7,
            tol_chi2: 1e-20,
            lambda_max: 1e12,
            identifiability: IdentifiabilityOptions::default(),
        }
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// Converged: the remaining Gauss-Newton step is below tol_gradient sigmas.
    Gradient,
    /// Converged: the last accepted step was below tol_step sigmas in every parameter.
    Step,
    /// Converged: reduced chi2 below tol_chi2 (the model fits exactly).
    Chi2,
    /// Not converged: the iteration limit was reached.
    MaxIterations,
    /// Not converged: lambda grew past lambda_max without any step lowering chi2.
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

/// Cholesky inverse of a symmetric positive definite matrix, or None.
fn spd_inverse(h: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    h.clone().cholesky().map(|c| c.inverse())
}

fn all_finite(v: &DVector<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Run weighted LM from `start` (full parameter vector). Never fails: how it ended is
/// in `termination`.
pub fn solve(problem: &Problem, start: &[f64], opts: &FitOptions) -> FitOutcome {
    let m = problem.n_free();
    let n = problem.n_residuals();
    let mut x: Vec<f64> = problem.free.iter().map(|&i| start[i]).collect();
    let mut params = start.to_vec();

    let lin = problem.linearise(&params);
    let mut evaluations = 1;
    let mut lambda = opts.lambda0;
    let mut iterations = 0;
    let dof = (n as f64 - m as f64 + 1.0).max(1.0);

    let (mut h_mat, mut g, mut chi2) = lin.normal_equations();
    let mut termination = if !all_finite(&lin.rw) || h_mat.iter().any(|v| !v.is_finite()) {
        Some(Termination::NonFinite)
    } else if chi2 / dof < opts.tol_chi2 {
        Some(Termination::Chi2)
    } else if gradient_small(&h_mat, &g, chi2, opts) {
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
        let diag = h_mat.diagonal();
        let mut a = h_mat.clone();
        for j in 0..m {
            a[(j, j)] += lambda * diag[j];
        }
        let step = match a.cholesky() {
            Some(c) => c.solve(&g),
            None => {
                lambda *= opts.lambda_up;
                if lambda > opts.lambda_max {
                    termination = Some(Termination::LambdaRunaway);
                }
                continue;
            }
        };
        let x_try: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
        let p_try = problem.full(&params, &x_try);
        // The trial point is linearised at once: most LM steps are accepted, and the
        // Jacobian costs little more than the residuals it comes with.
        let lin_try = problem.linearise(&p_try);
        evaluations += 1;
        let chi2_try = if all_finite(&lin_try.rw) { lin_try.rw.norm_squared() } else { f64::INFINITY };
        let scaled: DVector<f64> = step.component_mul(&diag) * lambda;
        let predicted = step.dot(&(scaled + &g));
        let rho = if predicted > 0.0 { (chi2 - chi2_try) / predicted } else { -1.0 };

        if rho > opts.eps4 {
            x = x_try;
            params = p_try;
            let lin = lin_try;
            (h_mat, g, chi2) = lin.normal_equations();
            if h_mat.iter().any(|v| !v.is_finite()) {
                termination = Some(Termination::NonFinite);
                break;
            }
            lambda = (lambda / opts.lambda_down).max(1e-12);

            let hinv = spd_inverse(&h_mat);
            if chi2 / dof < opts.tol_chi2 {
                termination = Some(Termination::Chi2);
            } else if gradient_small(&h_mat, &g, chi2, opts) {
                termination = Some(Termination::Gradient);
            } else if let Some(hinv) = &hinv {
                let small = (0..m).all(|j| step[j].abs() < opts.tol_step * hinv[(j, j)].sqrt());
                if small {
                    termination = Some(Termination::Step);
                }
            }
        } else {
            lambda *= opts.lambda_up;
            if lambda > opts.lambda_max {
                termination = Some(Termination::LambdaRunaway);
            }
        }
    }

    let covariance = spd_inverse(&h_mat).unwrap_or_else(|| DMatrix::from_element(m, m, f64::NAN));
    let std: Vec<f64> = (0..m).map(|j| covariance[(j, j)].sqrt()).collect();
    let correlation = DMatrix::from_fn(m, m, |i, j| covariance[(i, j)] / (std[i] * std[j]));
    FitOutcome {
        names: problem.names(),
        free: problem.free.clone(),
        identified: x,
        params,
        covariance,
        std,
        correlation,
        chi2,
        reduced_chi2: chi2 / dof,
        n_residuals: n,
        iterations,
        evaluations,
        lambda,
        termination: termination.unwrap_or(Termination::MaxIterations),
    }
}

/// The remaining Gauss-Newton step is below `tol_gradient` standard deviations, or
/// the chi2 it would gain (its square) is below what chi2 can resolve in floating
/// point: no step can then be told from rounding, and pushing on only makes lambda
/// run away.
fn gradient_small(h: &DMatrix<f64>, g: &DVector<f64>, chi2: f64, opts: &FitOptions) -> bool {
    newton_decrement(h, g).is_some_and(|d| d < opts.tol_gradient || d * d <= 100.0 * f64::EPSILON * chi2)
}

/// sqrt(g' H^-1 g): the Gauss-Newton step's length in standard deviations.
fn newton_decrement(h: &DMatrix<f64>, g: &DVector<f64>) -> Option<f64> {
    let c = h.clone().cholesky()?;
    let s = c.solve(g);
    Some(g.dot(&s).max(0.0).sqrt())
}
