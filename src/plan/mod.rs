//! Optimal experiment design of a calibration session: which poses, and how many.
//!
//! The identification's covariance is `P = (J'WJ)^-1`, summed over the poses' weighted
//! Jacobian blocks `J_i` (6 rows, or 3 for positions only) at the nominal parameters.
//! A plan chooses N poses out of candidates (random or Halton joint vectors inside the
//! measuring strokes) to make P small:
//! - greedily, each step adding the candidate with the largest log det gain (D);
//! - then exchange passes (Fedorov): each chosen pose is taken out and the best
//!   candidate put in its place, kept when the criterion falls.
//!
//! Every addition and removal is a rank-k update of P (Woodbury:
//! `P' = P - P J' (I + J P J')^-1 J P`, k = rows of a pose), so a candidate costs
//! `O(k m^2)`, not a refactorisation. The default criterion is minimax relative std:
//! the largest ratio of a parameter's predicted std to its target.

pub mod build;
pub mod iso;
pub mod output;
pub mod sequence;

use crate::identify::{Observation, Problem};
use crate::machine::{JointKind, Machine, Sigma};
use nalgebra::{DMatrix, DVector, Vector3};
use rayon::prelude::*;

/// What a plan minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// The largest ratio of a parameter's predicted std to its target.
    Minimax,
    /// D-optimal: the largest determinant of the information.
    D,
    /// A-optimal: the smallest sum of the relative variances.
    A,
    /// E-optimal (O3): the largest smallest eigenvalue of the relative information,
    /// the worst-determined combination of parameters in units of their targets.
    E,
    /// The largest noise amplification index O4 of the relative information
    /// (Nahvi and Hollerbach: smallest^2 / largest eigenvalue).
    O4,
}

impl Criterion {
    /// The criterion as pipelines and plan.json name it.
    pub fn as_str(self) -> &'static str {
        match self {
            Criterion::Minimax => "minimax",
            Criterion::D => "d",
            Criterion::A => "a",
            Criterion::E => "e",
            Criterion::O4 => "o4",
        }
    }
}

/// The candidates measured exactly by the nominal model: what their Jacobians and
/// their identifiability are taken at.
fn nominal_observations(machine: &Machine, nominal: &[f64], qs: &[Vec<f64>]) -> Vec<Observation> {
    let chain = crate::kinematics::Chain::new(machine, nominal);
    qs.iter()
        .map(|q| Observation { q: q.clone(), y: chain.pose(q), std: None, rot: None, axes: None, cov: None })
        .collect()
}

/// The joint vector of P' for the pose `q`: the tip moved by `retract` along the tool
/// axis (as `meta simulate` measures P') by the prismatic joints alone, from the
/// nominal model. A prismatic joint moves the tip along a fixed direction, so the
/// increments solve a 3 x k linear system exactly. `chain`: the nominal model's.
pub fn retracted(machine: &Machine, chain: &crate::kinematics::Chain, q: &[f64], retract: f64) -> Option<Vec<f64>> {
    let f = chain.pose(q);
    let (p, z) = (Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5]));
    let lin: Vec<usize> = (0..q.len()).filter(|&j| machine.joints[j].kind == JointKind::Prismatic).collect();
    if lin.len() < 3 {
        // three linear axes at least retract along any tool axis
        return None;
    }
    let mut a = DMatrix::zeros(3, lin.len());
    for (c, &j) in lin.iter().enumerate() {
        let mut qj = q.to_vec();
        qj[j] += 1.0;
        let g = chain.pose(&qj);
        for r in 0..3 {
            a[(r, c)] = g[r] - p[r];
        }
    }
    let svd = a.clone().svd(true, true);
    if svd.singular_values.iter().filter(|s| **s > 1e-9).count() < 3 {
        return None;
    }
    let d = svd.solve(&DVector::from_column_slice((z * retract).as_slice()), 1e-12).ok()?;
    let mut out = q.to_vec();
    for (c, &j) in lin.iter().enumerate() {
        out[j] += d[c];
    }
    Some(out)
}

/// The weighted Jacobian block of each candidate pose (rows x free parameters).
pub fn blocks(machine: &Machine, free: &[usize], sigma: Sigma, qs: &[Vec<f64>]) -> Option<Vec<DMatrix<f64>>> {
    let nominal = machine.nominal();
    let obs = nominal_observations(machine, &nominal, qs);
    let problem = Problem::new(machine, &obs, free.to_vec(), sigma).ok()?;
    let lin = problem.linearise(&nominal);
    let m = free.len();
    let rows: Vec<usize> = if crate::identify::axis_measured(&sigma) { (0..6).collect() } else { (0..3).collect() };
    Some((0..qs.len()).map(|i| DMatrix::from_fn(rows.len(), m, |r, c| lin.jt[(c, 6 * i + rows[r])])).collect())
}

/// The noise covariance of each candidate's weighted rows (rows x rows, in units of
/// the sigmas) when the tracker measures the tip P and the retracted tip P' with the
/// position sigmas each and the tool axis is `(P' - P) / |P' - P|`, as `meta
/// simulate` measures it: the axis rows share P's noise (`-S N / r`) and carry
/// `2 N S N / r^2`, `N = I - a a'`, not the sigmas `i, j, k` the fit weighs them by.
/// For positions only, the identity.
pub fn tip_noise(machine: &Machine, sigma: Sigma, qs: &[Vec<f64>], retract: f64) -> Vec<DMatrix<f64>> {
    if !crate::identify::axis_measured(&sigma) {
        return vec![DMatrix::identity(3, 3); qs.len()];
    }
    let chain = crate::kinematics::Chain::new(machine, &machine.nominal());
    let s = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(sigma[0], sigma[1], sigma[2]).map(|v| v * v));
    let w = DVector::from_iterator(6, sigma.iter().map(|v| 1.0 / v));
    qs.iter()
        .map(|q| {
            let f = chain.pose(q);
            let a = nalgebra::Vector3::new(f[3], f[4], f[5]);
            let n = nalgebra::Matrix3::identity() - a * a.transpose();
            let cross = -(s * n) / retract;
            let axis = n * s * n * (2.0 / (retract * retract));
            let mut c = DMatrix::zeros(6, 6);
            c.view_mut((0, 0), (3, 3)).copy_from(&s);
            c.view_mut((0, 3), (3, 3)).copy_from(&cross);
            c.view_mut((3, 0), (3, 3)).copy_from(&cross.transpose());
            c.view_mut((3, 3), (3, 3)).copy_from(&axis);
            DMatrix::from_fn(6, 6, |i, j| c[(i, j)] * w[i] * w[j])
        })
        .collect()
}

/// The covariance of the identified parameters from the poses `chosen`, weighed as
/// the fit weighs them but with each pose's true noise `noise` (`tip_noise`): the
/// sandwich `H^-1 (sum J_i' C_i J_i) H^-1`, `H = sum J_i' J_i`. None when the poses do
/// not determine every parameter.
pub fn predicted_covariance(blocks: &[DMatrix<f64>], noise: &[DMatrix<f64>], chosen: &[usize]) -> Option<DMatrix<f64>> {
    let hi = information(blocks, chosen).cholesky()?.inverse();
    let m = hi.nrows();
    let meat = chosen.iter().fold(DMatrix::zeros(m, m), |a, &i| a + blocks[i].transpose() * &noise[i] * &blocks[i]);
    Some(&hi * meat * &hi)
}

/// The predicted std per parameter from `predicted_covariance`.
pub fn sandwich_std(blocks: &[DMatrix<f64>], noise: &[DMatrix<f64>], chosen: &[usize]) -> Option<Vec<f64>> {
    let c = predicted_covariance(blocks, noise, chosen)?;
    Some((0..c.nrows()).map(|i| c[(i, i)].max(0.0).sqrt()).collect())
}

/// The parameters the candidates `qs` identify, and those held: with `auto`
/// (`identify = "auto"`), what the identifiability analysis proposes to hold is held
/// and the analysis repeated, as the fit does. Err: why the candidates cannot identify
/// them (the fit's refusal: which combinations stay undetermined, what to hold).
pub fn identified_free(
    machine: &Machine,
    free: &[usize],
    sigma: Sigma,
    qs: &[Vec<f64>],
    auto: bool,
) -> Result<(Vec<usize>, Vec<String>), String> {
    let nominal = machine.nominal();
    let obs = nominal_observations(machine, &nominal, qs);
    let (mut free, mut held) = (free.to_vec(), Vec::new());
    for _ in 0..=machine.params.len() {
        // nothing free: said by the caller, which finds no Jacobian to plan with
        let Ok(problem) = Problem::new(machine, &obs, free.clone(), sigma) else { break };
        let ident = crate::identify::identifiability::analyse(&problem, &nominal, &Default::default());
        if ident.is_identifiable() {
            break;
        }
        if !auto || ident.proposed_fix.is_empty() {
            return Err(ident.refusal());
        }
        free.retain(|&i| !ident.proposed_fix.contains(&machine.params[i].name));
        held.extend(ident.proposed_fix);
    }
    Ok((free, held))
}

/// Information `sum J_i' J_i` of the poses `chosen`.
pub fn information(blocks: &[DMatrix<f64>], chosen: &[usize]) -> DMatrix<f64> {
    let m = blocks.first().map_or(0, |b| b.ncols());
    chosen.iter().fold(DMatrix::zeros(m, m), |a, &i| a + blocks[i].transpose() * &blocks[i])
}

/// Predicted std per parameter of the poses `chosen` (None when they do not determine
/// every parameter).
pub fn predicted_std(blocks: &[DMatrix<f64>], chosen: &[usize]) -> Option<Vec<f64>> {
    let p = information(blocks, chosen).cholesky()?.inverse();
    Some((0..p.nrows()).map(|i| p[(i, i)].sqrt()).collect())
}

/// The criterion of covariance `p` against `target` stds.
fn score(p: &DMatrix<f64>, target: &[f64], criterion: Criterion) -> f64 {
    match criterion {
        Criterion::Minimax => (0..p.nrows()).map(|i| p[(i, i)].max(0.0).sqrt() / target[i]).fold(0.0, f64::max),
        Criterion::A => (0..p.nrows()).map(|i| p[(i, i)] / (target[i] * target[i])).sum(),
        // log det P = -log det(information)
        Criterion::D => {
            p.clone().cholesky().map_or(f64::INFINITY, |c| c.l().diagonal().iter().map(|v| 2.0 * v.ln()).sum())
        }
        Criterion::E | Criterion::O4 => {
            p.clone().cholesky().map_or(f64::INFINITY, |c| spectral(&c.inverse(), target, criterion))
        }
    }
}

/// E or O4 of an information matrix `h` relative to `target` (the information of the
/// parameters in units of their targets, `T H T`), negated: smaller is better.
fn spectral(h: &DMatrix<f64>, target: &[f64], criterion: Criterion) -> f64 {
    let m = h.nrows();
    let scaled = DMatrix::from_fn(m, m, |i, j| h[(i, j)] * target[i] * target[j]);
    let ev = scaled.symmetric_eigenvalues();
    let (lo, hi) = ev.iter().fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
    match criterion {
        Criterion::E => -lo,
        _ if hi > 0.0 => -(lo * lo / hi),
        _ => 0.0,
    }
}

/// Exchange passes for E or O4: eigenvalues cannot be updated by rank k, so each
/// trial forms the information and its spectrum (`O(m^3)`), over the candidates
/// `shortlist`. Returns the exchanges made.
fn exchange_spectral(
    blocks: &[DMatrix<f64>],
    chosen: &mut [usize],
    target: &[f64],
    criterion: Criterion,
    passes: usize,
    shortlist: &[usize],
) -> usize {
    let gram = |i: usize| blocks[i].transpose() * &blocks[i];
    let mut h = information(blocks, chosen);
    let mut best = spectral(&h, target, criterion);
    let mut exchanges = 0;
    for _ in 0..passes {
        let mut improved = false;
        for slot in 0..chosen.len() {
            let without = &h - gram(chosen[slot]);
            let found = shortlist
                .par_iter()
                .filter(|i| !chosen.contains(i))
                .map(|&i| (i, spectral(&(&without + gram(i)), target, criterion)))
                .filter(|(_, s)| s.is_finite())
                .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            if let Some((i, s)) = found
                && s < best - 1e-12 * best.abs()
            {
                chosen[slot] = i;
                h = without + gram(i);
                best = s;
                exchanges += 1;
                improved = true;
            }
        }
        h = information(blocks, chosen);
        best = spectral(&h, target, criterion);
        if !improved {
            break;
        }
    }
    exchanges
}

/// Candidates the spectral exchanges try: at most about 2000, evenly spaced.
const SPECTRAL_SHORTLIST: usize = 2000;

/// `P` after adding (`sign` +1) or removing (-1) the block `j`: Woodbury.
fn update(p: &DMatrix<f64>, j: &DMatrix<f64>, sign: f64) -> Option<DMatrix<f64>> {
    let pj = p * j.transpose();
    let s = DMatrix::identity(j.nrows(), j.nrows()) * sign + j * &pj;
    let si = s.try_inverse()?;
    Some(p - &pj * si * pj.transpose())
}

/// The criterion after adding block `j` to covariance `p`, from the rank-k terms alone
/// (`pj = P J'`, `S = I + J P J'`): the diagonal of `P' = P - pj S^-1 pj'` for minimax
/// and A, and `log det P' = log det P - log det S` for D (`logdet` is log det P).
fn score_after(p: &DMatrix<f64>, j: &DMatrix<f64>, target: &[f64], criterion: Criterion, logdet: f64) -> Option<f64> {
    let pj = p * j.transpose();
    let s = DMatrix::identity(j.nrows(), j.nrows()) + j * &pj;
    if criterion == Criterion::D {
        let c = s.cholesky()?;
        return Some(logdet - c.l().diagonal().iter().map(|v| 2.0 * v.ln()).sum::<f64>());
    }
    let si = s.try_inverse()?;
    let w = &pj * si;
    let diag = (0..p.nrows()).map(|r| p[(r, r)] - w.row(r).dot(&pj.row(r)));
    Some(match criterion {
        Criterion::Minimax => diag.zip(target).map(|(v, t)| v.max(0.0).sqrt() / t).fold(0.0, f64::max),
        // A; E and O4 are not scored by rank k (`exchange_spectral`)
        _ => diag.zip(target).map(|(v, t)| v / (t * t)).sum(),
    })
}

/// The best candidate to add to `p` (not in `taken`), the covariance with it and its
/// score. Candidates are scored from their rank-k terms; only the winner's covariance
/// is formed.
fn best_addition(
    p: &DMatrix<f64>,
    blocks: &[DMatrix<f64>],
    taken: &[bool],
    target: &[f64],
    criterion: Criterion,
) -> Option<(usize, DMatrix<f64>, f64)> {
    let logdet = if criterion == Criterion::D { score(p, target, Criterion::D) } else { 0.0 };
    let (i, s) = (0..blocks.len())
        .into_par_iter()
        .filter(|&i| !taken[i])
        .filter_map(|i| score_after(p, &blocks[i], target, criterion, logdet).filter(|s| s.is_finite()).map(|s| (i, s)))
        // ties go to the lower index: the result does not depend on the thread count
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))?;
    Some((i, update(p, &blocks[i], 1.0)?, s))
}

/// The first `n` candidates of the greedy D-optimal sequence: each the largest log det
/// gain over those before it. Regularised by a prior information of 1e-6 of the
/// largest candidate's on each parameter, so that the first steps are defined.
pub fn greedy(blocks: &[DMatrix<f64>], n: usize) -> Option<Vec<usize>> {
    let m = blocks.first()?.ncols();
    let scale = blocks.iter().map(|b| b.norm_squared()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let mut p = DMatrix::identity(m, m) / (1e-6 * scale);
    let mut taken = vec![false; blocks.len()];
    let mut chosen = Vec::with_capacity(n);
    let unit = vec![1.0; m];
    for _ in 0..n.min(blocks.len()) {
        let (i, q, _) = best_addition(&p, blocks, &taken, &unit, Criterion::D)?;
        taken[i] = true;
        chosen.push(i);
        p = q;
    }
    Some(chosen)
}

/// The largest ratio of predicted std to target of the poses `chosen` (infinite
/// when they do not determine every parameter).
pub fn max_ratio(blocks: &[DMatrix<f64>], chosen: &[usize], target: &[f64]) -> f64 {
    predicted_std(blocks, chosen).map_or(f64::INFINITY, |s| worst_ratio(&s, target))
}

/// The largest ratio of a std to its target.
pub fn worst_ratio(std: &[f64], target: &[f64]) -> f64 {
    std.iter().zip(target).map(|(a, t)| a / t).fold(0.0, f64::max)
}

/// A plan: the chosen candidates (in the order chosen), its criterion, and how many
/// exchanges the passes made.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub chosen: Vec<usize>,
    pub score: f64,
    pub exchanges: usize,
}

/// Choose `n` of the candidates' `blocks` for `criterion` against `target`: greedy
/// D-optimal, then up to `passes` exchange passes for the criterion. The greedy start is regularised (a prior
/// information of 1e-6 of the largest candidate's on each parameter), which the
/// exchanges then wash out; the final score is that of the chosen poses alone.
pub fn choose(blocks: &[DMatrix<f64>], n: usize, target: &[f64], criterion: Criterion, passes: usize) -> Option<Plan> {
    let m = target.len();
    if n > blocks.len() || m == 0 {
        return None;
    }
    // the greedy start is D-optimal whatever the criterion (the largest log det gain):
    // minimax greedily from nothing chases one parameter at a time into a corner the
    // exchanges cannot leave
    choose_from(blocks, greedy(blocks, n)?, target, criterion, passes)
}

/// `choose` from the start `chosen` (the first n of a `greedy` sequence: a longer
/// one's prefix is the same).
pub fn choose_from(
    blocks: &[DMatrix<f64>],
    mut chosen: Vec<usize>,
    target: &[f64],
    criterion: Criterion,
    passes: usize,
) -> Option<Plan> {
    if chosen.len() > blocks.len() || target.is_empty() {
        return None;
    }
    let mut taken = vec![false; blocks.len()];
    for &i in &chosen {
        taken[i] = true;
    }
    let mut exchanges = 0;
    if matches!(criterion, Criterion::E | Criterion::O4) {
        let stride = blocks.len().div_ceil(SPECTRAL_SHORTLIST).max(1);
        let shortlist: Vec<usize> = (0..blocks.len()).filter(|i| i % stride == 0).collect();
        exchanges += exchange_spectral(blocks, &mut chosen, target, criterion, passes, &shortlist);
    } else {
        exchanges += exchange(blocks, &mut chosen, &mut taken, target, criterion, passes)?;
    }
    let p = information(blocks, &chosen).cholesky()?.inverse();
    Some(Plan { score: score(&p, target, criterion), chosen, exchanges })
}

/// Up to `passes` exchange passes over `chosen` for `criterion`: each chosen pose
/// taken out and the best candidate put in its place, kept when the criterion falls.
/// Returns the exchanges made.
fn exchange(
    blocks: &[DMatrix<f64>],
    chosen: &mut [usize],
    taken: &mut [bool],
    target: &[f64],
    criterion: Criterion,
    passes: usize,
) -> Option<usize> {
    let exact =
        |chosen: &[usize]| -> Option<DMatrix<f64>> { information(blocks, chosen).cholesky().map(|c| c.inverse()) };
    let mut p = exact(chosen)?;
    let mut best = score(&p, target, criterion);
    let mut exchanges = 0;
    for _ in 0..passes {
        let mut improved = false;
        for slot in chosen.iter_mut() {
            let out = *slot;
            let Some(without) = update(&p, &blocks[out], -1.0) else { continue };
            taken[out] = false;
            match best_addition(&without, blocks, taken, target, criterion) {
                Some((i, q, s)) if s < best * (1.0 - 1e-9) && i != out => {
                    taken[i] = true;
                    *slot = i;
                    p = q;
                    best = s;
                    exchanges += 1;
                    improved = true;
                }
                _ => taken[out] = true,
            }
        }
        // the updates drift by rounding: start each pass from the exact inverse
        p = exact(chosen)?;
        best = score(&p, target, criterion);
        if !improved {
            break;
        }
    }
    Some(exchanges)
}

/// Observability indices of an information matrix (weighted, the parameters scaled
/// to unit columns so that mm and deg compare): the condition number, Borm and Menq's
/// O1 (the geometric mean of the singular values over sqrt(poses)), O3 (the smallest
/// singular value) and Nahvi and Hollerbach's O4 (smallest^2 / largest).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Indices {
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub condition_number: f64,
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub o1: f64,
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub o3: f64,
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub o4: f64,
}

pub fn indices(blocks: &[DMatrix<f64>], chosen: &[usize]) -> Indices {
    let info = information(blocks, chosen);
    let m = info.nrows();
    let d = DVector::from_fn(m, |i, _| info[(i, i)].max(f64::MIN_POSITIVE).sqrt());
    let scaled = DMatrix::from_fn(m, m, |i, j| info[(i, j)] / (d[i] * d[j]));
    let mut ev: Vec<f64> = scaled.symmetric_eigenvalues().iter().map(|v| v.max(0.0).sqrt()).collect();
    ev.sort_by(f64::total_cmp);
    let (lo, hi) = (ev.first().copied().unwrap_or(0.0), ev.last().copied().unwrap_or(0.0));
    let gm = (ev.iter().map(|v| v.max(f64::MIN_POSITIVE).ln()).sum::<f64>() / m.max(1) as f64).exp();
    Indices {
        condition_number: if lo > 0.0 { hi / lo } else { f64::INFINITY },
        o1: gm / (chosen.len().max(1) as f64).sqrt(),
        o3: lo,
        o4: if hi > 0.0 { lo * lo / hi } else { 0.0 },
    }
}

/// The grid of the strokes' ends and middles (3^k points for k joints), or of their
/// ends alone (2^k) where 3^k exceeds `most`, or nothing where 2^k does too. A stroke
/// that reaches its axis' range end stops `INSET` of the range short of it: there
/// the fit warns that the axis may behave differently.
const INSET: f64 = 0.015;

pub fn stroke_grid(strokes: &[(f64, f64)], ranges: &[(f64, f64)], most: usize) -> Vec<Vec<f64>> {
    let k = strokes.len() as u32;
    let strokes: Vec<(f64, f64)> = strokes
        .iter()
        .zip(ranges)
        .map(|(&(lo, hi), &(a, b))| (lo.max(a + INSET * (b - a)), hi.min(b - INSET * (b - a))))
        .collect();
    let fits = |l: usize| l.checked_pow(k).is_some_and(|n| n <= most);
    // more levels do not help: with 4 or 5, compound5's 60 poses came out the same
    let Some(levels) = [3, 2].into_iter().find(|&l| fits(l)) else { return Vec::new() };
    crate::stats::grid(&strokes, levels)
}

pub use crate::stats::halton;

#[cfg(test)]
mod tests;
