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

pub mod sequence;

use crate::identify::{Observation, Problem};
use crate::machine::{Machine, Sigma};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// What a plan minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// The largest predicted std over its target.
    Minimax,
    /// -log det of the information (D-optimal).
    D,
    /// The trace of the relative covariance (A-optimal).
    A,
}

/// The candidates measured exactly by the nominal model: what their Jacobians and
/// their identifiability are taken at.
fn nominal_observations(machine: &Machine, nominal: &[f64], qs: &[Vec<f64>]) -> Vec<Observation> {
    let chain = crate::kinematics::Chain::new(machine, nominal);
    qs.iter().map(|q| Observation { q: q.clone(), y: chain.pose(q), std: None, rot: None, axes: None }).collect()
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

/// `identify = "auto"` for a plan: the free parameters less what the identifiability
/// analysis of the candidates proposes to hold (as the fit does), and those held.
pub fn auto_free(machine: &Machine, free: &[usize], sigma: Sigma, qs: &[Vec<f64>]) -> (Vec<usize>, Vec<String>) {
    let nominal = machine.nominal();
    let obs = nominal_observations(machine, &nominal, qs);
    let (mut free, mut held) = (free.to_vec(), Vec::new());
    for _ in 0..machine.params.len() {
        let Ok(problem) = Problem::new(machine, &obs, free.clone(), sigma) else { break };
        let ident = crate::identify::identifiability::analyse(&problem, &nominal, &Default::default());
        if ident.is_identifiable() || ident.proposed_fix.is_empty() {
            break;
        }
        free.retain(|&i| !ident.proposed_fix.contains(&machine.params[i].name));
        held.extend(ident.proposed_fix);
    }
    (free, held)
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
    }
}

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
    let scale = blocks.iter().map(|b| b.norm_squared()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let mut p = DMatrix::identity(m, m) / (1e-6 * scale);
    let mut taken = vec![false; blocks.len()];
    let mut chosen = Vec::with_capacity(n);
    // the greedy start is D-optimal whatever the criterion (the largest log det gain):
    // minimax greedily from nothing chases one parameter at a time into a corner the
    // exchanges cannot leave
    for _ in 0..n {
        let (i, q, _) = best_addition(&p, blocks, &taken, target, Criterion::D)?;
        taken[i] = true;
        chosen.push(i);
        p = q;
    }
    let exact =
        |chosen: &[usize]| -> Option<DMatrix<f64>> { information(blocks, chosen).cholesky().map(|c| c.inverse()) };
    let mut p = exact(&chosen)?;
    let mut best = score(&p, target, criterion);
    let mut exchanges = 0;
    for _ in 0..passes {
        let mut improved = false;
        for slot in 0..chosen.len() {
            let out = chosen[slot];
            let Some(without) = update(&p, &blocks[out], -1.0) else { continue };
            taken[out] = false;
            match best_addition(&without, blocks, &taken, target, criterion) {
                Some((i, q, s)) if s < best * (1.0 - 1e-9) && i != out => {
                    taken[i] = true;
                    chosen[slot] = i;
                    p = q;
                    best = s;
                    exchanges += 1;
                    improved = true;
                }
                _ => taken[out] = true,
            }
        }
        // the updates drift by rounding: start each pass from the exact inverse
        p = exact(&chosen)?;
        best = score(&p, target, criterion);
        if !improved {
            break;
        }
    }
    Some(Plan { chosen, score: best, exchanges })
}

/// Observability indices of an information matrix (weighted, the parameters scaled
/// to unit columns so that mm and deg compare): the condition number, Borm and Menq's
/// O1 (the geometric mean of the singular values over sqrt(poses)), O3 (the smallest
/// singular value) and Nahvi and Hollerbach's O4 (smallest^2 / largest).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Indices {
    pub condition_number: f64,
    pub o1: f64,
    pub o3: f64,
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

/// `n` points of the Halton sequence (bases 2, 3, 5, ...) scaled into `strokes`,
/// skipping the first `skip` (a seed's offset).
pub fn halton(strokes: &[(f64, f64)], n: usize, skip: usize) -> Vec<Vec<f64>> {
    const PRIMES: [u64; 12] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37];
    let radical = |mut i: u64, b: u64| {
        let (mut f, mut r) = (1.0, 0.0);
        while i > 0 {
            f /= b as f64;
            r += f * (i % b) as f64;
            i /= b;
        }
        r
    };
    (0..n)
        .map(|k| {
            strokes
                .iter()
                .enumerate()
                .map(|(d, &(lo, hi))| lo + (hi - lo) * radical((k + skip + 1) as u64, PRIMES[d % PRIMES.len()]))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests;
