//! Can these poses determine these parameters? Answered before fitting, from the
//! singular values of the sigma-weighted Jacobian (parameters in their own units,
//! degrees and millimetres) at the start values.
//!
//! A direction v (a unit combination of parameters) with singular value s has a
//! standard deviation 1/s: the poses cannot tell parameter vectors apart along it.
//! - structurally undetermined: s is zero to rounding (`s < structural_rel * s_max`),
//!   the model itself cannot separate those parameters;
//! - practically undetermined: 1/s exceeds `practical_std` (mm or deg), so any value
//!   along it would be noise.
//!
//! The cure proposed is a set of parameters to hold fixed: QR with column pivoting
//! on the Jacobian with unit-norm columns orders the parameters from the most to the
//! least independent; the last ones (as many as there are undetermined directions)
//! are proposed, and the proposal is checked by analysing the reduced set again.

use super::Problem;
use nalgebra::DMatrix;
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct IdentifiabilityOptions {
    /// A singular value below this fraction of the largest is an exact null direction.
    pub structural_rel: f64,
    /// A direction whose standard deviation exceeds this (mm or deg) is practically
    /// undetermined.
    pub practical_std: f64,
}

impl Default for IdentifiabilityOptions {
    fn default() -> Self {
        IdentifiabilityOptions { structural_rel: 1e-9, practical_std: 1.0 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DirectionKind {
    Structural,
    Practical,
}

/// An undetermined direction, with the parameters that make it up.
#[derive(Debug, Clone, Serialize)]
pub struct Direction {
    pub kind: DirectionKind,
    pub singular_value: f64,
    /// Standard deviation along the direction, 1/s (infinite when s is 0).
    pub std: f64,
    /// (parameter, component of the unit direction), largest first, |component| > 0.05.
    pub components: Vec<(String, f64)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Identifiability {
    pub names: Vec<String>,
    pub poses: usize,
    /// Descending.
    pub singular_values: Vec<f64>,
    pub condition_number: f64,
    pub undetermined: Vec<Direction>,
    /// Parameters to hold fixed so that the rest is determined (empty when it is).
    pub proposed_fix: Vec<String>,
    /// Whether fixing `proposed_fix` was checked to leave a determined set.
    pub proposal_checked: bool,
    pub options: IdentifiabilityOptions,
}

impl Identifiability {
    pub fn is_identifiable(&self) -> bool {
        self.undetermined.is_empty()
    }

    /// The message a refused fit prints: what cannot be determined and how to fix it.
    pub fn refusal(&self) -> String {
        let mut s = format!(
            "these {} poses cannot determine the {} free parameters ({} undetermined direction{}, condition number {:.3e}):\n",
            self.poses,
            self.names.len(),
            self.undetermined.len(),
            if self.undetermined.len() == 1 { "" } else { "s" },
            self.condition_number
        );
        for d in &self.undetermined {
            let what = match d.kind {
                DirectionKind::Structural => "exactly undetermined (the model cannot separate them)".to_string(),
                DirectionKind::Practical => format!(
                    "practically undetermined (singular value {:.3}, std {:.3} along it)",
                    d.singular_value, d.std
                ),
            };
            let comps: Vec<String> = d.components.iter().map(|(n, c)| format!("{c:+.2} {n}")).collect();
            s.push_str(&format!("  - {what}: {}\n", comps.join(", ")));
        }
        if self.proposed_fix.is_empty() {
            s.push_str("no set of parameters to fix was found: add poses over longer strokes");
        } else {
            s.push_str(&format!(
                "fix {}: set `identify = false` for {} in the machine file (they stay at their nominal values), \
                 or pass `--fix {}`",
                self.proposed_fix.join(", "),
                if self.proposed_fix.len() == 1 { "it" } else { "them" },
                self.proposed_fix.join(",")
            ));
            if !self.proposal_checked {
                s.push_str(" (not enough on its own: analyse again after fixing them)");
            }
        }
        s
    }
}

/// Singular values (descending) and right singular vectors (columns, same order).
fn svd_sorted(jw: &DMatrix<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let m = jw.ncols();
    // The SVD of J itself, not the eigenvalues of J'J: those square the condition
    // number and lose the small singular values this analysis is about.
    let svd = jw.clone().svd(false, true);
    let vt = svd.v_t.unwrap_or_else(|| DMatrix::identity(m, m));
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let s: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let v = DMatrix::from_fn(m, order.len(), |r, c| vt[(order[c], r)]);
    (s, v)
}

fn analyse_jw(jw: &DMatrix<f64>, names: &[String], poses: usize, opts: &IdentifiabilityOptions) -> Identifiability {
    let (s, v) = svd_sorted(jw);
    let smax = s.first().copied().unwrap_or(0.0);
    let smin = s.last().copied().unwrap_or(0.0);
    let mut undetermined = Vec::new();
    for (i, &si) in s.iter().enumerate() {
        let kind = if !(si > opts.structural_rel * smax) {
            DirectionKind::Structural
        } else if 1.0 / si > opts.practical_std {
            DirectionKind::Practical
        } else {
            continue;
        };
        let mut comps: Vec<(String, f64)> =
            (0..names.len()).map(|r| (names[r].clone(), v[(r, i)])).filter(|(_, c)| c.abs() > 0.05).collect();
        comps.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        // a direction's sign is arbitrary: make the largest component positive
        if comps.first().is_some_and(|c| c.1 < 0.0) {
            comps.iter_mut().for_each(|c| c.1 = -c.1);
        }
        undetermined.push(Direction {
            kind,
            singular_value: si,
            std: if si > 0.0 { 1.0 / si } else { f64::INFINITY },
            components: comps,
        });
    }
    Identifiability {
        names: names.to_vec(),
        poses,
        condition_number: if smin > 0.0 { smax / smin } else { f64::INFINITY },
        singular_values: s,
        undetermined,
        proposed_fix: Vec::new(),
        proposal_checked: false,
        options: opts.clone(),
    }
}

/// Column order of QR with column pivoting on `jw` with unit-norm columns:
/// most independent first.
fn pivot_order(jw: &DMatrix<f64>, keep: &[bool]) -> Vec<usize> {
    let mut scaled = jw.clone();
    // a column of rounding only (a parameter the measurement cannot see, e.g. a tool
    // rotation with positions only: its u x (p - c) cancels to ulps of p) is zero, not
    // a unit column of noise that the pivoting would put first
    let biggest = jw.column_iter().map(|c| c.norm()).fold(0.0, f64::max);
    for mut c in scaled.column_iter_mut() {
        let norm = c.norm();
        if norm > 1e-10 * biggest {
            c /= norm;
        } else {
            c.fill(0.0);
        }
    }
    // the columns to keep count a hundredfold: the pivoting takes them before any
    // other column that is not 100 times more independent, so the others are left over
    for (mut c, &k) in scaled.column_iter_mut().zip(keep) {
        if k {
            c *= 100.0;
        }
    }
    let m = scaled.ncols();
    let qr = scaled.col_piv_qr();
    // Apply the pivoting to a row of column indices to read the order off.
    let mut idx = DMatrix::from_fn(1, m, |_, c| c as f64);
    qr.p().permute_columns(&mut idx);
    idx.iter().map(|&v| v as usize).collect()
}

fn select_columns(jw: &DMatrix<f64>, keep: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(jw.nrows(), keep.len(), |r, c| jw[(r, keep[c])])
}

/// Analyse the problem's free parameters at `params`.
pub fn analyse(problem: &Problem, params: &[f64], opts: &IdentifiabilityOptions) -> Identifiability {
    analyse_keeping(problem, params, opts, &[])
}

/// [`analyse`], its proposal holding the others before the parameters named in
/// `keep` where either would do: a base frame added to carry the tracker's coordinates
/// stays free, and what it makes redundant is the chain's own parameters, held at
/// their nominal values. (Held base parameters would sit at each session's registered
/// start, which moves with the session's noise: the chain's parameters would absorb
/// that, night after night, beyond their std.)
pub fn analyse_keeping(
    problem: &Problem,
    params: &[f64],
    opts: &IdentifiabilityOptions,
    keep: &[String],
) -> Identifiability {
    let lin = problem.linearise(params);
    let names = problem.names();
    let keep: Vec<bool> = names.iter().map(|n| keep.contains(n)).collect();
    analyse_matrix_keeping(&lin.jw(), &names, problem.obs.len(), opts, &keep)
}

/// Analyse a weighted Jacobian directly (columns named by `names`).
pub fn analyse_matrix(
    jw: &DMatrix<f64>,
    names: &[String],
    poses: usize,
    opts: &IdentifiabilityOptions,
) -> Identifiability {
    analyse_matrix_keeping(jw, names, poses, opts, &vec![false; names.len()])
}

fn analyse_matrix_keeping(
    jw: &DMatrix<f64>,
    names: &[String],
    poses: usize,
    opts: &IdentifiabilityOptions,
    keep: &[bool],
) -> Identifiability {
    let mut report = analyse_jw(jw, names, poses, opts);
    if report.is_identifiable() {
        return report;
    }
    let order = pivot_order(jw, keep);
    let m = names.len();
    // Propose the last k pivots; grow k until the rest is determined.
    for k in report.undetermined.len()..m {
        let keep: Vec<usize> = {
            let mut keep = order[..m - k].to_vec();
            keep.sort();
            keep
        };
        let sub_names: Vec<String> = keep.iter().map(|&c| names[c].clone()).collect();
        let sub = analyse_jw(&select_columns(jw, &keep), &sub_names, poses, opts);
        if sub.is_identifiable() {
            let mut fix: Vec<usize> = order[m - k..].to_vec();
            fix.sort();
            report.proposed_fix = fix.iter().map(|&c| names[c].clone()).collect();
            report.proposal_checked = true;
            return report;
        }
    }
    report
}
