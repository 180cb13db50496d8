//! How each pose sits in an identification: its leverage, its studentized residuals
//! (per component and as a pose), Cook's distance. The weighted hat matrix is
//! `H = W^1/2 J (J'WJ)^-1 J' W^1/2`; a pose's block `H_ii` (6 x 6 for position and
//! tool axis) gives
//! - leverage: trace(H_ii), the pose's share of the fit (they sum to the parameter count);
//! - the pose statistic `Q_i = r_i' (I - H_ii)^-1 r_i` of its weighted residual r_i:
//!   with the right sigmas and no gross error it is chi-square with as many degrees of
//!   freedom as the pose has rows. Divided by the fit's residual variance s^2 it is the
//!   internally studentized statistic; divided by s_(i)^2, the variance with the pose
//!   left out, the externally studentized one, which a gross error in the pose itself
//!   cannot mask (k F(k, n - m - k) distributed);
//! - per component, `r_ij / (s sqrt(1 - h_jj))` (internal) and with s_(i) (external):
//!   standard normal;
//! - Cook's distance `e' H_ii e / (m s^2)`, e = (I - H_ii)^-1 r_i: how far the
//!   parameters move when the pose is left out, in units of their confidence region.
//!
//! A pose not in the fit (a verify pose, a rejected one) is judged as a prediction:
//! `Q = r' (I + H)^-1 r`, with H = J C J' of that pose.

use super::{FitOutcome, Observation, Problem};
use nalgebra::{DMatrix, DVector};

/// Components of a pose's residual as the diagnostics see it: the position (3) and
/// the tool axis in the plane across it (2). A unit axis has two degrees of freedom:
/// its third component (k, along the axis itself for the small tilts of a machine
/// tool) carries no information of its own, and its noise depends on the tilt, so the
/// statistics use the two components across the measured axis instead.
pub const ROWS: usize = 5;
/// Components reported per pose: x y z i j k (k NaN: see [`ROWS`]).
pub const COMPONENTS: usize = 6;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PoseStats {
    pub leverage: f64,
    /// Q_i / s^2.
    pub internal: f64,
    /// Q_i / s_(i)^2 (equal to `internal` for a pose not in the fit).
    pub external: f64,
    pub cook: f64,
    /// Internally studentized residual of each component.
    /// (x y z, then the axis across itself: i' j', and k NaN).
    pub components: [f64; COMPONENTS],
    /// Externally studentized residual of each component.
    pub components_external: [f64; COMPONENTS],
    /// Whether the pose was in the fit (else it is judged as a prediction).
    pub in_fit: bool,
}

/// Statistics that could not be computed.
pub const UNKNOWN: PoseStats = PoseStats {
    leverage: f64::NAN,
    internal: f64::NAN,
    external: f64::NAN,
    cook: f64::NAN,
    components: [f64::NAN; COMPONENTS],
    components_external: [f64::NAN; COMPONENTS],
    in_fit: false,
};

/// The residual variance factor of a fit: chi2 / (n - m).
pub fn scale(fit: &FitOutcome) -> f64 {
    fit.chi2 / (fit.n_residuals as f64 - fit.free.len() as f64).max(1.0)
}

/// One pose's block of the weighted Jacobian (6 x m) from the transposed one.
fn block6(jt: &DMatrix<f64>, i: usize) -> DMatrix<f64> {
    jt.columns(6 * i, 6).transpose()
}

fn solve_spd(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    a.clone().cholesky().map(|c| c.solve(b))
}

/// Share of the poses the residual covariance is estimated from: those with the
/// smallest residuals, so that gross errors do not inflate it and mask each other.
const TRIM: f64 = 0.75;

/// The covariance of a pose's weighted residual, as the poses show it. With the right
/// sigmas and independent components it is the identity; a sigma off by 3x, or the
/// tool axis measured from the same points as the position (P and P', whose errors
/// correlate the two), shows here and is allowed for. Estimated robustly: the
/// covariance of the `TRIM` share of poses with the smallest residuals, made
/// consistent for the normal by the truncated chi-square's moment.
#[derive(Debug, Clone)]
pub struct ResidualCovariance {
    pub sigma: DMatrix<f64>,
    /// Symmetric square root of `sigma`.
    pub root: DMatrix<f64>,
    /// Degrees of freedom of the estimate (poses used - 1).
    pub dof: f64,
    /// Which poses the estimate used, and its consistency factor (1 for the fit's
    /// own scale).
    pub used: Vec<bool>,
    pub consistency: f64,
}

impl ResidualCovariance {
    fn identity(s2: f64, dof: f64, n: usize) -> ResidualCovariance {
        ResidualCovariance {
            sigma: DMatrix::identity(ROWS, ROWS) * s2,
            root: DMatrix::identity(ROWS, ROWS) * s2.sqrt(),
            dof,
            used: vec![false; n],
            consistency: 1.0,
        }
    }

    /// The ordinary estimate from every pose: unbiased where there is no gross error
    /// left, but one inflates it for the others (masking).
    pub fn classical(blocks: &[DVector<f64>], share: &[f64], s2: f64) -> ResidualCovariance {
        let n = blocks.len();
        let dof: f64 = share.iter().sum();
        if dof < 3.0 * ROWS as f64 {
            return ResidualCovariance::identity(s2, (n as f64 - 1.0).max(1.0), n);
        }
        let mut sum = DMatrix::zeros(ROWS, ROWS);
        for b in blocks {
            sum += b * b.transpose();
        }
        let sigma = sum / dof;
        let eig = sigma.clone().symmetric_eigen();
        if eig.eigenvalues.iter().any(|v| !(*v > 0.0)) {
            return ResidualCovariance::identity(s2, (n as f64 - 1.0).max(1.0), n);
        }
        let root =
            &eig.eigenvectors * DMatrix::from_diagonal(&eig.eigenvalues.map(f64::sqrt)) * eig.eigenvectors.transpose();
        ResidualCovariance { sigma, root, dof: dof - 1.0, used: vec![true; n], consistency: 1.0 }
    }

    /// From the weighted residuals of the poses, each pose's block.
    /// `share[i]` is the share of pose i's residual that is error rather than fit,
    /// 1 - trace(H_ii)/k: residuals are smaller than the errors by the hat matrix, and
    /// the covariance estimated here is that of the errors.
    pub fn estimate(blocks: &[DVector<f64>], share: &[f64], s2: f64) -> ResidualCovariance {
        let n = blocks.len();
        let h = ((TRIM * n as f64).round() as usize).min(n);
        if h < 3 * ROWS {
            // too few poses for a covariance of their own: the fit's scale
            return ResidualCovariance::identity(s2, (n as f64 - 1.0).max(1.0), n);
        }
        let k = ROWS as f64;
        let q = crate::stats::chi2_isf(1.0 - TRIM, k);
        let consistency = crate::stats::chi2_cdf(q, k + 2.0) / TRIM;
        // the poses with the smallest residuals: first in the plain norm, then (a few
        // concentration steps, as in MCD) in the metric of the covariance itself, so
        // that the kept region is the ellipsoid the consistency factor is for
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| blocks[a].norm_squared().total_cmp(&blocks[b].norm_squared()));
        let mut sigma = DMatrix::zeros(ROWS, ROWS);
        for step in 0..3 {
            let mut sum = DMatrix::zeros(ROWS, ROWS);
            for &i in &order[..h] {
                sum += &blocks[i] * blocks[i].transpose();
            }
            let dof: f64 = order[..h].iter().map(|&i| share[i]).sum();
            sigma = sum / (dof * consistency);
            if step == 2 {
                break;
            }
            let Some(chol) = sigma.clone().cholesky() else { break };
            let d: Vec<f64> = blocks.iter().map(|b| b.dot(&chol.solve(b))).collect();
            order.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
        }
        // the reweighting step (RMCD): every pose within the 97.5 % ellipsoid of that
        // estimate, which is nearly all of a clean session, for an estimate close to
        // the ordinary covariance in efficiency and small-sample bias
        let mut used = vec![false; n];
        for &i in &order[..h] {
            used[i] = true;
        }
        let (mut count, mut consistency) = (h, consistency);
        if let Some(chol) = sigma.clone().cholesky() {
            let q975 = crate::stats::chi2_isf(0.025, k);
            let inside: Vec<bool> = blocks.iter().map(|b| b.dot(&chol.solve(b)) <= q975).collect();
            let c = inside.iter().filter(|x| **x).count();
            if c >= h {
                let mut sum = DMatrix::zeros(ROWS, ROWS);
                let mut dof = 0.0;
                for ((b, _), sh) in blocks.iter().zip(&inside).zip(share).filter(|((_, i), _)| **i) {
                    sum += b * b.transpose();
                    dof += sh;
                }
                consistency = crate::stats::chi2_cdf(q975, k + 2.0) / 0.975;
                sigma = sum / (dof * consistency);
                used = inside;
                count = c;
            }
        }
        let eig = sigma.clone().symmetric_eigen();
        if eig.eigenvalues.iter().any(|v| !(*v > 0.0)) {
            return ResidualCovariance::identity(s2, (n as f64 - 1.0).max(1.0), n);
        }
        let root =
            &eig.eigenvectors * DMatrix::from_diagonal(&eig.eigenvalues.map(f64::sqrt)) * eig.eigenvectors.transpose();
        ResidualCovariance { sigma, root, dof: count as f64 - 1.0, used, consistency }
    }
}

/// Each pose's residual and Jacobian in the diagnostics' components: the weighted
/// position rows as they are, and the tool-axis residual and Jacobian projected on two
/// directions across the measured axis (e1 towards base x, e2 = axis x e1), weighted
/// by the i and j sigmas.
fn blocks(problem: &Problem, params: &[f64]) -> Vec<(DVector<f64>, DMatrix<f64>)> {
    let lin = problem.linearise(params);
    let sigma = problem.sigma;
    (0..problem.obs.len())
        .map(|i| {
            let j6 = block6(&lin.jt, i);
            let m = j6.ncols();
            let y = &problem.obs[i].y;
            let a = nalgebra::Vector3::new(y[3], y[4], y[5]).normalize();
            let x = nalgebra::Vector3::x();
            let e1 = (x - a * x.dot(&a)).try_normalize(1e-9).unwrap_or_else(|| nalgebra::Vector3::y());
            let e2 = a.cross(&e1);
            let mut r = DVector::zeros(ROWS);
            let mut j = DMatrix::zeros(ROWS, m);
            for k in 0..3 {
                r[k] = lin.rw[6 * i + k];
                j.set_row(k, &j6.row(k));
            }
            // unweighted axis residual and rows, then across the axis, weighted
            let raw = |k: usize| lin.rw[6 * i + 3 + k] * sigma[3 + k];
            for (row, (e, s)) in [(e1, sigma[3]), (e2, sigma[4])].into_iter().enumerate() {
                r[3 + row] = (0..3).map(|k| e[k] * raw(k)).sum::<f64>() / s;
                for c in 0..m {
                    j[(3 + row, c)] = (0..3).map(|k| e[k] * j6[(3 + k, c)] * sigma[3 + k]).sum::<f64>() / s;
                }
            }
            (r, j)
        })
        .collect()
}

/// x y z i' j' k from the diagnostics' five components (k: NaN).
fn six(v: [f64; ROWS]) -> [f64; COMPONENTS] {
    [v[0], v[1], v[2], v[3], v[4], f64::NAN]
}

/// `root (I + sign H) root`: the covariance of a residual with the hat block H.
fn residual_cov(cov: &ResidualCovariance, h: &DMatrix<f64>, sign: f64) -> DMatrix<f64> {
    &cov.root * (DMatrix::identity(ROWS, ROWS) + h * sign) * &cov.root
}

/// The statistics of every pose of `problem`, fitted as `fit`, and the residual
/// covariance they were judged with: the robust one (to find gross errors that mask
/// each other), or the ordinary one (for poses from which the gross errors are gone).
pub fn diagnose_with(problem: &Problem, fit: &FitOutcome, robust: bool) -> (Vec<PoseStats>, ResidualCovariance) {
    let b = blocks(problem, &fit.params);
    let rw: Vec<DVector<f64>> = b.iter().map(|x| x.0.clone()).collect();
    let c = &fit.covariance;
    let s2 = scale(fit).max(f64::MIN_POSITIVE);
    let hats: Vec<DMatrix<f64>> = b.iter().map(|(_, j)| j * c * j.transpose()).collect();
    let share: Vec<f64> = hats.iter().map(|h| (1.0 - h.trace() / ROWS as f64).max(0.05)).collect();
    let cov = if robust {
        ResidualCovariance::estimate(&rw, &share, s2)
    } else {
        ResidualCovariance::classical(&rw, &share, s2)
    };
    let m = problem.n_free() as f64;
    let stats = (0..problem.obs.len())
        .map(|i| {
            let h = &hats[i];
            let r = &rw[i];
            let a = residual_cov(&cov, h, -1.0);
            let Some(e) = solve_spd(&a, r) else {
                // a pose that alone determines a direction (leverage 1): no statistic
                return PoseStats { leverage: h.trace(), in_fit: true, ..UNKNOWN };
            };
            let q = r.dot(&e);
            // externally: the pose itself left out of the covariance it is judged with
            // (Sherman-Morrison), where the estimate used it
            let external = if cov.used[i] {
                let hc = (cov.dof + 1.0) * cov.consistency;
                let left = 1.0 - q / hc;
                if left > 0.0 { cov.dof / (cov.dof + 1.0) * q / left } else { f64::INFINITY }
            } else {
                q
            };
            let cook = e.dot(&(h * &e)) / m;
            let comp =
                |f: f64| -> [f64; COMPONENTS] { six(std::array::from_fn(|k| r[k] / (a[(k, k)] * f).max(0.0).sqrt())) };
            PoseStats {
                leverage: h.trace(),
                internal: q,
                external,
                cook,
                components: comp(1.0),
                components_external: comp(q / external.max(f64::MIN_POSITIVE)),
                in_fit: true,
            }
        })
        .collect();
    (stats, cov)
}

/// The statistics of poses not in the fit, as predictions of the fitted model, judged
/// with the residual covariance of the fit's poses.
pub fn predict(
    problem_of: &Problem,
    fit: &FitOutcome,
    cov: &ResidualCovariance,
    obs: &[Observation],
) -> Vec<PoseStats> {
    if obs.is_empty() {
        return Vec::new();
    }
    let Ok(p) = Problem::new(problem_of.machine, obs, fit.free.clone(), problem_of.sigma) else {
        return Vec::new();
    };
    let blk = blocks(&p, &fit.params);
    let c = &fit.covariance;
    (0..obs.len())
        .map(|i| {
            let (r, j) = (&blk[i].0, &blk[i].1);
            let h = j * c * j.transpose();
            let b = residual_cov(cov, &h, 1.0);
            let q = solve_spd(&b, r).map(|e| r.dot(&e)).unwrap_or(f64::NAN);
            let comp = six(std::array::from_fn(|k| r[k] / b[(k, k)].max(0.0).sqrt()));
            PoseStats {
                leverage: h.trace(),
                internal: q,
                external: q,
                cook: f64::NAN,
                components: comp,
                components_external: comp,
                in_fit: false,
            }
        })
        .collect()
}

/// The threshold of a pose statistic at a family-wise error `alpha` over `poses`
/// poses (Bonferroni), when the residual covariance it is judged with is estimated
/// with `dof` degrees of freedom: Hotelling's T^2, `k nu / (nu - k + 1) F(k, nu - k + 1)`
/// at the tail `alpha / poses`, which tends to the chi-square quantile with k degrees
/// of freedom as nu grows.
pub fn threshold(alpha: f64, poses: usize, dof: f64) -> f64 {
    let k = ROWS as f64;
    let nu = dof.max(k + 1.0);
    k * nu / (nu - k + 1.0) * crate::stats::f_isf(alpha / poses.max(1) as f64, k, nu - k + 1.0)
}
