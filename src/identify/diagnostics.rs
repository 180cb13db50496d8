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

use super::lm::Linearised;
use super::{FitOutcome, Observation, Problem};
use nalgebra::DMatrix;

/// Components of a pose's residual as the diagnostics see it: the position (3) and
/// the tool axis in the plane across it (2). A unit axis has two degrees of freedom:
/// its third component (k, along the axis itself for the small tilts of a machine
/// tool) carries no information of its own, and its noise depends on the tilt, so the
/// statistics use the two components across the measured axis instead. A measured
/// orientation (a 6-DoF probe) has three, its rotation vector; positions only, none.
/// `ROWS` is the most a pose has: the arrays are that size, the count is
/// [`components`].
pub const ROWS: usize = 6;
/// Components reported per pose: x y z i j k (k NaN with a tool axis: see [`ROWS`]).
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

/// A small square matrix (at most `ROWS` x `ROWS`) on the stack, row-major: the
/// per-pose algebra of the diagnostics, without a heap allocation per pose.
type Small = [[f64; ROWS]; ROWS];

/// The Cholesky factor of a small symmetric positive definite matrix (its leading
/// k x k block): factored once, to solve for many right-hand sides (every pose
/// against one covariance).
struct Chol {
    l: Small,
    k: usize,
}

impl Chol {
    fn new(a: &Small, k: usize) -> Option<Chol> {
        let mut l = [[0.0; ROWS]; ROWS];
        for i in 0..k {
            for j in 0..=i {
                let s = a[i][j] - (0..j).map(|p| l[i][p] * l[j][p]).sum::<f64>();
                if i == j {
                    if !(s > 0.0) {
                        return None;
                    }
                    l[i][i] = s.sqrt();
                } else {
                    l[i][j] = s / l[j][j];
                }
            }
        }
        Some(Chol { l, k })
    }

    fn forward(&self, b: &[f64; ROWS]) -> [f64; ROWS] {
        let l = &self.l;
        let mut y = [0.0; ROWS];
        for i in 0..self.k {
            y[i] = (b[i] - (0..i).map(|p| l[i][p] * y[p]).sum::<f64>()) / l[i][i];
        }
        y
    }

    fn solve(&self, b: &[f64; ROWS]) -> [f64; ROWS] {
        let (l, k) = (&self.l, self.k);
        let y = self.forward(b);
        let mut x = [0.0; ROWS];
        for i in (0..k).rev() {
            x[i] = (y[i] - (i + 1..k).map(|p| l[p][i] * x[p]).sum::<f64>()) / l[i][i];
        }
        x
    }

    /// `b' a^-1 b` = |L^-1 b|^2.
    fn mahalanobis(&self, b: &[f64; ROWS]) -> f64 {
        self.forward(b).iter().map(|v| v * v).sum()
    }
}

/// Solve `a x = b` for a symmetric positive definite `a` (k x k), or None.
fn solve_spd(a: &Small, b: &[f64; ROWS], k: usize) -> Option<[f64; ROWS]> {
    Chol::new(a, k).map(|c| c.solve(b))
}

/// The constants of the trimmed estimate for k components: the consistency factor of
/// the trimmed share, and the chi-square quantile of the 97.5 % reweighting with its
/// own factor. Quantiles are iterative: computed once per k.
fn trim_constants(k: usize) -> (f64, f64, f64) {
    static CONSTANTS: [std::sync::OnceLock<(f64, f64, f64)>; ROWS + 1] =
        [const { std::sync::OnceLock::new() }; ROWS + 1];
    *CONSTANTS[k.min(ROWS)].get_or_init(|| {
        let k = k as f64;
        let q = crate::stats::chi2_isf(1.0 - TRIM, k);
        let q975 = crate::stats::chi2_isf(0.025, k);
        (crate::stats::chi2_cdf(q, k + 2.0) / TRIM, q975, crate::stats::chi2_cdf(q975, k + 2.0) / 0.975)
    })
}

fn small(m: &DMatrix<f64>) -> Small {
    std::array::from_fn(|i| std::array::from_fn(|j| if i < m.nrows() && j < m.ncols() { m[(i, j)] } else { 0.0 }))
}

fn trace(a: &Small, k: usize) -> f64 {
    (0..k).map(|i| a[i][i]).sum()
}

/// The components a problem's poses are judged in: the position (3), and the tool axis
/// across itself (2) where it is measured, or the orientation's rotation vector (3).
pub fn components(problem: &Problem) -> usize {
    if problem.rotation_measured() {
        6
    } else if problem.axis_measured() {
        5
    } else {
        3
    }
}

/// Share of the poses the residual covariance is estimated from: those with the
/// smallest residuals, so that gross errors do not inflate it and mask each other.
const TRIM: f64 = 0.75;

/// A pose's weighted residual in the diagnostics' components.
type Resid = [f64; ROWS];

fn outer_sum<'a>(blocks: impl Iterator<Item = &'a Resid>) -> Small {
    let mut sum = [[0.0; ROWS]; ROWS];
    for b in blocks {
        for i in 0..ROWS {
            for j in 0..ROWS {
                sum[i][j] += b[i] * b[j];
            }
        }
    }
    sum
}

fn scaled(a: &Small, f: f64) -> Small {
    a.map(|row| row.map(|v| v * f))
}

/// `b' a^-1 b` of every block, or None when `a` is not positive definite.
fn mahalanobis_all(a: &Small, blocks: &[Resid], k: usize) -> Option<Vec<f64>> {
    Chol::new(a, k).map(|c| blocks.iter().map(|b| c.mahalanobis(b)).collect())
}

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
    /// Components per pose (5 with the tool axis, 3 for positions only).
    pub k: usize,
}

impl ResidualCovariance {
    fn identity(s2: f64, dof: f64, n: usize, k: usize) -> ResidualCovariance {
        ResidualCovariance {
            sigma: DMatrix::identity(k, k) * s2,
            root: DMatrix::identity(k, k) * s2.sqrt(),
            dof,
            used: vec![false; n],
            consistency: 1.0,
            k,
        }
    }

    /// With its symmetric square root, or the fit's scale where `sigma` is not
    /// positive definite.
    fn with_root(sigma: Small, dof: f64, used: Vec<bool>, consistency: f64, s2: f64, k: usize) -> ResidualCovariance {
        let n = used.len();
        let sigma = DMatrix::from_fn(k, k, |i, j| sigma[i][j]);
        let eig = sigma.clone().symmetric_eigen();
        if eig.eigenvalues.iter().any(|v| !(*v > 0.0)) {
            return ResidualCovariance::identity(s2, (n as f64 - 1.0).max(1.0), n, k);
        }
        let root =
            &eig.eigenvectors * DMatrix::from_diagonal(&eig.eigenvalues.map(f64::sqrt)) * eig.eigenvectors.transpose();
        ResidualCovariance { sigma, root, dof, used, consistency, k }
    }

    /// The ordinary estimate from every pose: unbiased where there is no gross error
    /// left, but one inflates it for the others (masking).
    pub fn classical(blocks: &[Resid], share: &[f64], s2: f64, k: usize) -> ResidualCovariance {
        let n = blocks.len();
        let dof: f64 = share.iter().sum();
        if dof < 3.0 * k as f64 {
            return ResidualCovariance::identity(s2, (n as f64 - 1.0).max(1.0), n, k);
        }
        let sigma = scaled(&outer_sum(blocks.iter()), 1.0 / dof);
        ResidualCovariance::with_root(sigma, dof - 1.0, vec![true; n], 1.0, s2, k)
    }

    /// From the weighted residuals of the poses, each pose's block.
    /// `share[i]` is the share of pose i's residual that is error rather than fit,
    /// 1 - trace(H_ii)/k: residuals are smaller than the errors by the hat matrix, and
    /// the covariance estimated here is that of the errors.
    pub fn estimate(blocks: &[Resid], share: &[f64], s2: f64, k: usize) -> ResidualCovariance {
        let n = blocks.len();
        let h = ((TRIM * n as f64).round() as usize).min(n);
        if h < 3 * k {
            // too few poses for a covariance of their own: the fit's scale
            return ResidualCovariance::identity(s2, (n as f64 - 1.0).max(1.0), n, k);
        }
        let (consistency, q975, consistency975) = trim_constants(k);
        // the poses with the smallest residuals: first in the plain norm, then (a few
        // concentration steps, as in MCD) in the metric of the covariance itself, so
        // that the kept region is the ellipsoid the consistency factor is for
        let norm2 = |b: &Resid| b.iter().map(|v| v * v).sum::<f64>();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| norm2(&blocks[a]).total_cmp(&norm2(&blocks[b])));
        let mut sigma = [[0.0; ROWS]; ROWS];
        for step in 0..3 {
            let dof: f64 = order[..h].iter().map(|&i| share[i]).sum();
            sigma = scaled(&outer_sum(order[..h].iter().map(|&i| &blocks[i])), 1.0 / (dof * consistency));
            if step == 2 {
                break;
            }
            let Some(d) = mahalanobis_all(&sigma, blocks, k) else { break };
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
        if let Some(d) = mahalanobis_all(&sigma, blocks, k) {
            let inside: Vec<bool> = d.iter().map(|d| *d <= q975).collect();
            let c = inside.iter().filter(|x| **x).count();
            if c >= h {
                let dof: f64 = share.iter().zip(&inside).filter(|(_, i)| **i).map(|(s, _)| s).sum();
                consistency = consistency975;
                let sum = outer_sum(blocks.iter().zip(&inside).filter(|(_, i)| **i).map(|(b, _)| b));
                sigma = scaled(&sum, 1.0 / (dof * consistency));
                used = inside;
                count = c;
            }
        }
        ResidualCovariance::with_root(sigma, count as f64 - 1.0, used, consistency, s2, k)
    }
}

/// Each pose's residual and Jacobian in the diagnostics' components: the weighted
/// position rows as they are, and the tool-axis residual and Jacobian projected on two
/// directions across the measured axis (e1 towards base x, e2 = axis x e1), weighted
/// by the i and j sigmas. The Jacobian comes transposed (m x `ROWS` n), as in
/// [`Linearised`]: each pose's rows one contiguous block.
fn blocks(problem: &Problem, lin: &Linearised) -> (Vec<Resid>, DMatrix<f64>) {
    let sigma = problem.sigma;
    let m = problem.n_free();
    let n = problem.obs.len();
    let kk = components(problem);
    let mut res = vec![[0.0; ROWS]; n];
    let mut jt = DMatrix::zeros(m, kk * n);
    for (i, r) in res.iter_mut().enumerate() {
        // the pose's six weighted rows, row-major in J' (see `Linearised`)
        let j6 = |row: usize, c: usize| lin.jt[(c, 6 * i + row)];
        let y = &problem.obs[i].y;
        // the measured axis in the components the residual is in (see Observation::axes)
        let a = nalgebra::Vector3::new(y[3], y[4], y[5]).normalize();
        let a = problem.obs[i].axes.map_or(a, |m| m.transpose() * a);
        let x = nalgebra::Vector3::x();
        let e1 = (x - a * x.dot(&a)).try_normalize(1e-9).unwrap_or_else(nalgebra::Vector3::y);
        let e2 = a.cross(&e1);
        for k in 0..3 {
            r[k] = lin.rw[6 * i + k];
            for c in 0..m {
                jt[(c, kk * i + k)] = j6(k, c);
            }
        }
        if kk == 3 {
            // positions only: the axis is not measured
            continue;
        }
        if kk == 6 {
            // a measured orientation: its rotation vector as it is
            for k in 3..6 {
                r[k] = lin.rw[6 * i + k];
                for c in 0..m {
                    jt[(c, kk * i + k)] = j6(k, c);
                }
            }
            continue;
        }
        // unweighted axis residual and rows, then across the axis, weighted
        let raw = |k: usize| lin.rw[6 * i + 3 + k] * sigma[3 + k];
        for (row, (e, s)) in [(e1, sigma[3]), (e2, sigma[4])].into_iter().enumerate() {
            r[3 + row] = (0..3).map(|k| e[k] * raw(k)).sum::<f64>() / s;
            for c in 0..m {
                jt[(c, kk * i + 3 + row)] = (0..3).map(|k| e[k] * j6(3 + k, c) * sigma[3 + k]).sum::<f64>() / s;
            }
        }
    }
    (res, jt)
}

/// Each pose's hat block `J_i C J_i'` from the transposed stacked Jacobian: one
/// product `C J'` for all poses, then a k x k block of dot products of contiguous
/// columns per pose.
fn hats(jt: &DMatrix<f64>, c: &DMatrix<f64>, k: usize) -> Vec<Small> {
    let cj = c * jt;
    (0..jt.ncols() / k)
        .map(|i| {
            std::array::from_fn(|a| {
                std::array::from_fn(
                    |b| {
                        if a < k && b < k { cj.column(k * i + a).dot(&jt.column(k * i + b)) } else { 0.0 }
                    },
                )
            })
        })
        .collect()
}

/// x y z i' j' k from the diagnostics' k components (the rest: NaN).
fn six(v: [f64; ROWS], k: usize) -> [f64; COMPONENTS] {
    std::array::from_fn(|c| if c < k { v[c] } else { f64::NAN })
}

/// `root (I + sign H) root`: the covariance of a residual with the hat block H.
fn residual_cov(root: &Small, h: &Small, sign: f64) -> Small {
    let mid: Small = std::array::from_fn(|i| std::array::from_fn(|j| f64::from(u8::from(i == j)) + sign * h[i][j]));
    let left: Small = std::array::from_fn(|i| std::array::from_fn(|j| (0..ROWS).map(|p| root[i][p] * mid[p][j]).sum()));
    std::array::from_fn(|i| std::array::from_fn(|j| (0..ROWS).map(|p| left[i][p] * root[p][j]).sum()))
}

/// The statistics of every pose of `problem`, fitted as `fit`, and the residual
/// covariance they were judged with: the robust one (to find gross errors that mask
/// each other), or the ordinary one (for poses from which the gross errors are gone).
pub fn diagnose_with(problem: &Problem, fit: &FitOutcome, robust: bool) -> (Vec<PoseStats>, ResidualCovariance) {
    diagnose_at(problem, &problem.linearise(&fit.params), &fit.covariance, scale(fit), robust)
}

/// [`diagnose_with`] from a linearisation of `problem` at the fitted parameters, their
/// covariance and the residual variance factor `s2` of the fit.
pub fn diagnose_at(
    problem: &Problem,
    lin: &Linearised,
    covariance: &DMatrix<f64>,
    s2: f64,
    robust: bool,
) -> (Vec<PoseStats>, ResidualCovariance) {
    let k = components(problem);
    let (rw, jt) = blocks(problem, lin);
    let s2 = s2.max(f64::MIN_POSITIVE);
    let hats = hats(&jt, covariance, k);
    let share: Vec<f64> = hats.iter().map(|h| (1.0 - trace(h, k) / k as f64).max(0.05)).collect();
    let cov = if robust {
        ResidualCovariance::estimate(&rw, &share, s2, k)
    } else {
        ResidualCovariance::classical(&rw, &share, s2, k)
    };
    let root = small(&cov.root);
    let m = problem.n_free() as f64;
    let stats = (0..problem.obs.len())
        .map(|i| {
            let h = &hats[i];
            let r = &rw[i];
            let a = residual_cov(&root, h, -1.0);
            let Some(e) = solve_spd(&a, r, k) else {
                // a pose that alone determines a direction (leverage 1): no statistic
                return PoseStats { leverage: trace(h, k), in_fit: true, ..UNKNOWN };
            };
            let q: f64 = (0..k).map(|c| r[c] * e[c]).sum();
            // externally: the pose itself left out of the covariance it is judged with
            // (Sherman-Morrison), where the estimate used it
            let external = if cov.used[i] {
                let hc = (cov.dof + 1.0) * cov.consistency;
                let left = 1.0 - q / hc;
                if left > 0.0 { cov.dof / (cov.dof + 1.0) * q / left } else { f64::INFINITY }
            } else {
                q
            };
            let he: Resid = std::array::from_fn(|a| (0..k).map(|b| h[a][b] * e[b]).sum());
            let cook = (0..k).map(|c| e[c] * he[c]).sum::<f64>() / m;
            let comp =
                |f: f64| -> [f64; COMPONENTS] { six(std::array::from_fn(|c| r[c] / (a[c][c] * f).max(0.0).sqrt()), k) };
            PoseStats {
                leverage: trace(h, k),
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
    let Ok(p) = Problem::for_prediction(problem_of.machine, obs, fit.free.clone(), problem_of.sigma) else {
        return Vec::new();
    };
    let k = components(&p);
    let (rw, jt) = blocks(&p, &p.linearise(&fit.params));
    let hats = hats(&jt, &fit.covariance, k);
    let root = small(&cov.root);
    rw.iter()
        .zip(&hats)
        .map(|(r, h)| {
            let b = residual_cov(&root, h, 1.0);
            let q = Chol::new(&b, k).map_or(f64::NAN, |c| c.mahalanobis(r));
            let comp = six(std::array::from_fn(|c| r[c] / b[c][c].max(0.0).sqrt()), k);
            PoseStats {
                leverage: trace(h, k),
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
/// of freedom as nu grows; k is the components per pose (`ResidualCovariance::k`).
pub fn threshold(alpha: f64, poses: usize, dof: f64, k: usize) -> f64 {
    let k = k as f64;
    let nu = dof.max(k + 1.0);
    k * nu / (nu - k + 1.0) * crate::stats::f_isf(alpha / poses.max(1) as f64, k, nu - k + 1.0)
}
