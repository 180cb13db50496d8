//! `identify = "auto"`: the model chosen by its prediction. What the model cannot
//! separate (an exact null direction of the Jacobian) is held first. The rest is put
//! in the order of QR with column pivoting on the Jacobian with unit-norm columns (the
//! frame's parameters first: every candidate registers the base and the tool), and
//! each prefix of that order is a candidate model. Each is scored by 10-fold
//! cross-validation on the identify poses: fitted on 9 folds, it predicts the
//! held-out poses, scored by their weighted squared residuals per residual. The model
//! taken is the smallest whose mean score is within one standard error of the best's,
//! the standard error of the difference of the two fold by fold (the folds are the
//! same for every candidate, so the spread they share cancels): a parameter that does
//! not predict better than that is noise.
//!
//! Multiplying every sigma by one factor multiplies every score by its square and
//! leaves the pivoting (unit-norm columns) unchanged: the choice does not depend on
//! the scale of the sigmas, only on their ratios.

use super::{PoseIn, Settings, observations, resample};
use crate::identify::{self, IdentifyError, Observation, Problem};
use crate::machine::Machine;
use rayon::prelude::*;

/// The selection's own folds (fewer where there are fewer identify poses), whatever
/// the fit's `--folds`: the choice of the model does not change with the folds of the
/// validation reported. Ten rather than five because a fold's model is fitted on
/// 9/10 of the poses instead of 4/5, so the larger models are less penalised for the
/// poses they were not given: on the first 40 random chains of
/// `tests/model_selection.rs`, 35 within 5 % of the oracle against 32 with five (543
/// of its 600), and on the TIAGo Pro 20.43 / 17.34 mm against 20.97 / 17.99
/// (docs/validation.md).
pub const SELECTION_FOLDS: usize = 10;

pub use crate::dataset::fit_json::{Candidate, ModelSelection};

/// The free set of the selection's model, and the selection.
pub fn select(
    machine: &Machine,
    poses: &[PoseIn],
    settings: &Settings,
) -> Result<(Vec<usize>, ModelSelection), IdentifyError> {
    let ident = observations(poses, false);
    let start = settings.start.clone().unwrap_or_else(|| machine.nominal());
    let keep = frame_names(machine);
    // one pivoting orders every free parameter; past the rank of the Jacobian (its
    // exact null directions) they are held, at the start
    let (order, dependent) = pivot_order(machine, &ident, &settings.free, settings, &start, &keep)?;
    let held_structural: Vec<String> = dependent.iter().map(|&i| machine.params[i].name.clone()).collect();
    let first = order.iter().take_while(|&&i| keep.contains(&machine.params[i].name)).count().max(1);
    let folds = SELECTION_FOLDS.min(ident.len()).max(2);
    let fold = resample::fold_assignment(ident.len(), folds, settings.seed);
    let sizes: Vec<usize> = (first..=order.len()).collect();
    let jobs: Vec<(usize, usize)> = sizes.iter().flat_map(|&s| (0..folds).map(move |f| (s, f))).collect();
    let scores: Vec<(f64, f64)> = jobs
        .par_iter()
        .map(|&(size, f)| fold_score(machine, &ident, &fold, f, &order[..size], settings, &start))
        .collect();
    let per_fold = |c: usize| -> Vec<f64> { scores[c * folds..(c + 1) * folds].iter().map(|x| x.0).collect() };
    let mut candidates: Vec<Candidate> = sizes
        .iter()
        .enumerate()
        .map(|(c, &size)| {
            let (score, se) = mean_se(&per_fold(c));
            let rms: Vec<f64> = scores[c * folds..(c + 1) * folds].iter().map(|x| x.1).collect();
            let added = (size > first).then(|| machine.params[order[size - 1]].name.clone());
            Candidate { size, added, score, se, se_to_best: f64::NAN, position_rms: mean_se(&rms).0 }
        })
        .collect();
    if let Some(b) = candidates
        .iter()
        .enumerate()
        .filter(|(_, c)| c.score.is_finite())
        .min_by(|a, b| a.1.score.total_cmp(&b.1.score))
        .map(|(i, _)| i)
    {
        let best_scores = per_fold(b);
        for (c, cand) in candidates.iter_mut().enumerate() {
            let d: Vec<f64> = per_fold(c).iter().zip(&best_scores).map(|(x, y)| x - y).collect();
            cand.se_to_best = mean_se(&d).1;
        }
    }
    let (best, chosen) = choose(&candidates);
    let names = |idx: &[usize]| idx.iter().map(|&i| machine.params[i].name.clone()).collect::<Vec<_>>();
    let mut chosen_free = order[..chosen].to_vec();
    chosen_free.sort_unstable();
    let selection = ModelSelection {
        folds,
        order: names(&order),
        candidates,
        chosen,
        best,
        held_structural,
        held_by_prediction: names(&order[chosen..]),
    };
    Ok((chosen_free, selection))
}

/// The base and tool frames' parameters (those only `frame` links use): every
/// candidate has them.
fn frame_names(machine: &Machine) -> Vec<String> {
    let mut keep = crate::machine::tracker_frame::added_parameters(machine);
    keep.extend(machine.frame_parameters().into_iter().map(|i| machine.params[i].name.clone()));
    keep
}

/// `free` in the order of QR with column pivoting on the unit-norm columns of the
/// weighted Jacobian at `start`, the parameters named in `keep` first; and apart,
/// those the model cannot separate from the ones before them.
fn pivot_order(
    machine: &Machine,
    ident: &[Observation],
    free: &[usize],
    settings: &Settings,
    start: &[f64],
    keep: &[String],
) -> Result<(Vec<usize>, Vec<usize>), IdentifyError> {
    let problem = Problem::new(machine, ident, free.to_vec(), settings.sigma)?;
    let jw = problem.linearise(start).jw();
    let keep: Vec<bool> = free.iter().map(|&i| keep.contains(&machine.params[i].name)).collect();
    let tolerance = settings.lm.identifiability.structural_rel.sqrt();
    let (order, dependent) = greedy_pivots(&jw, &keep, tolerance);
    Ok((order.into_iter().map(|c| free[c]).collect(), dependent.into_iter().map(|c| free[c]).collect()))
}

/// The column order of QR with column pivoting (modified Gram-Schmidt on unit-norm
/// columns, the largest remaining norm next), the columns of `first` before the
/// others. Norms within a relative 1e-9 of the largest are a tie, taken in column
/// order: the order is then the same for sigmas of any common scale, whose rounding
/// would otherwise decide between columns the poses cannot tell apart. A column whose
/// remaining norm is below `tolerance` when it is taken lies in the span of those
/// before it: it goes to the second list.
fn greedy_pivots(jw: &nalgebra::DMatrix<f64>, first: &[bool], tolerance: f64) -> (Vec<usize>, Vec<usize>) {
    let m = jw.ncols();
    let biggest = jw.column_iter().map(|c| c.norm()).fold(0.0, f64::max);
    let mut cols: Vec<nalgebra::DVector<f64>> = jw
        .column_iter()
        .map(|c| {
            let n = c.norm();
            if n > 1e-10 * biggest { c / n } else { c * 0.0 }
        })
        .collect();
    let mut order = Vec::with_capacity(m);
    let mut dependent = Vec::new();
    let mut left: Vec<usize> = (0..m).collect();
    while !left.is_empty() {
        let group: Vec<usize> = match left.iter().copied().filter(|&c| first[c]).collect::<Vec<_>>() {
            g if !g.is_empty() => g,
            _ => left.clone(),
        };
        let top = group.iter().map(|&c| cols[c].norm_squared()).fold(0.0, f64::max);
        let pick = group.iter().copied().find(|&c| cols[c].norm_squared() >= top * (1.0 - 1e-9)).unwrap_or(group[0]);
        left.retain(|&c| c != pick);
        let n = cols[pick].norm();
        if n < tolerance {
            dependent.push(pick);
            continue;
        }
        order.push(pick);
        let q = &cols[pick] / n;
        for &c in &left {
            let d = q.dot(&cols[c]);
            cols[c] -= &q * d;
        }
    }
    (order, dependent)
}

/// Fold `f`'s held-out score of the model `free`: (weighted squared residual per
/// residual, position RMS in mm). A fit that fails scores infinity.
fn fold_score(
    machine: &Machine,
    ident: &[Observation],
    fold: &[usize],
    f: usize,
    free: &[usize],
    settings: &Settings,
    start: &[f64],
) -> (f64, f64) {
    let pick = |test: bool| -> Vec<Observation> {
        ident.iter().zip(fold).filter(|(_, g)| (**g == f) == test).map(|(o, _)| o.clone()).collect()
    };
    let (train, test) = (pick(false), pick(true));
    let mut sorted = free.to_vec();
    sorted.sort_unstable();
    let Ok(problem) = Problem::new(machine, &train, sorted, settings.sigma) else {
        return (f64::INFINITY, f64::INFINITY);
    };
    let fit = identify::solve(&problem, start, &settings.lm);
    if !fit.params.iter().all(|v| v.is_finite()) || test.is_empty() {
        return (f64::INFINITY, f64::INFINITY);
    }
    // predictions: a fold may hold fewer residuals than the candidate has parameters
    // (every fold of 30 poses for a model of 18 or more)
    let Ok(test_problem) = Problem::for_prediction(machine, &test, problem.free.clone(), settings.sigma) else {
        return (f64::INFINITY, f64::INFINITY);
    };
    let lin = test_problem.linearise(&fit.params);
    let score = lin.rw.norm_squared() / lin.rw.len().max(1) as f64;
    let r = identify::residuals(machine, &fit.params, &test);
    (score, super::reverify::position_rms(&r))
}

fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, (var / n).sqrt())
}

/// (best size, chosen size): the smallest candidate whose score is within one
/// standard error of the best's, the standard error of their difference fold by fold.
fn choose(candidates: &[Candidate]) -> (usize, usize) {
    let Some(best) = candidates.iter().filter(|c| c.score.is_finite()).min_by(|a, b| a.score.total_cmp(&b.score))
    else {
        return candidates.last().map_or((0, 0), |c| (c.size, c.size));
    };
    let chosen = candidates.iter().find(|c| c.score - best.score <= c.se_to_best).map_or(best.size, |c| c.size);
    (best.size, chosen)
}
