//! `meta compensate`: corrected axis commands from the identified model. For each
//! target (a desired TCP pose, or a nominal command read as "where the nominal model
//! says it goes"), the identified model's inverse kinematics from the nominal
//! solution; joint ranges checked, never clamped.

/// The inverse kinematics lives with the chain (the planner of test poses uses it too).
pub use crate::kinematics::ik;
pub mod stage;
pub mod targets;

use crate::kinematics::{Chain, Pose};
use crate::machine::{JointKind, Machine};
use rayon::prelude::*;

#[derive(Debug, Clone, PartialEq)]
pub enum Targets {
    /// Desired poses `[x y z i j k]` in the base frame.
    Poses(Vec<Pose>),
    /// Nominal commands, joint values in chain order.
    Commands(Vec<Vec<f64>>),
}

impl Targets {
    pub fn len(&self) -> usize {
        match self {
            Targets::Poses(p) => p.len(),
            Targets::Commands(c) => c.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    Ok,
    /// The corrected command leaves an axis' range (the values are still reported).
    OutOfRange(String),
    /// No solution; the reason.
    Unreachable(String),
}

impl Status {
    pub fn as_str(&self) -> String {
        match self {
            Status::Ok => "ok".into(),
            Status::OutOfRange(why) => format!("out of range: {why}"),
            Status::Unreachable(why) => why.clone(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Compensated {
    pub target: Pose,
    /// The nominal command: given, or the nominal model's inverse kinematics.
    pub nominal: Vec<f64>,
    /// The identified model's command for the same target (NaN when unreachable).
    pub corrected: Vec<f64>,
    /// Remaining model error of the corrected command (mm, rad).
    pub position_error_mm: f64,
    pub axis_error_rad: f64,
    pub status: Status,
}

fn out_of_range(machine: &Machine, q: &[f64]) -> Option<String> {
    machine.joints.iter().zip(q).find(|(j, v)| **v < j.range.0 - 1e-9 || **v > j.range.1 + 1e-9).map(|(j, v)| {
        let unit = if j.kind == JointKind::Prismatic { "mm" } else { "deg" };
        format!("{} = {v:.4} {unit} outside {}..{}", j.name, j.range.0, j.range.1)
    })
}

fn compensate_one(
    machine: &Machine,
    nominal: &Chain,
    identified: &Chain,
    target: Result<Pose, Vec<f64>>,
    opts: &ik::IkOptions,
) -> Compensated {
    let nan = vec![f64::NAN; machine.joints.len()];
    // the target pose and the nominal command that reaches it
    let (target, q_nom) = match target {
        Err(q) => (nominal.pose(&q), Ok(q)),
        Ok(t) => {
            let start = vec![0.0; machine.joints.len()];
            (t, ik::solve(nominal, &t, &start, opts).map(|s| s.q))
        }
    };
    let fail = |nominal: Vec<f64>, status: Status| Compensated {
        target,
        nominal,
        corrected: nan.clone(),
        position_error_mm: f64::NAN,
        axis_error_rad: f64::NAN,
        status,
    };
    let q_nom = match q_nom {
        Ok(q) => q,
        Err(e) => return fail(nan.clone(), Status::Unreachable(format!("nominal model: {e}"))),
    };
    match ik::solve(identified, &target, &q_nom, opts) {
        Err(e) => fail(q_nom, Status::Unreachable(e.to_string())),
        Ok(s) => {
            let status = match out_of_range(machine, &s.q) {
                Some(why) => Status::OutOfRange(why),
                None => Status::Ok,
            };
            Compensated {
                target,
                nominal: q_nom,
                corrected: s.q,
                position_error_mm: s.position_error_mm,
                axis_error_rad: s.axis_error_rad,
                status,
            }
        }
    }
}

/// Compensate every target, in parallel, results in target order.
pub fn compensate(
    machine: &Machine,
    nominal: &[f64],
    identified: &[f64],
    targets: &Targets,
    opts: &ik::IkOptions,
) -> Vec<Compensated> {
    let items: Vec<Result<Pose, Vec<f64>>> = match targets {
        Targets::Poses(p) => p.iter().map(|t| Ok(*t)).collect(),
        Targets::Commands(c) => c.iter().map(|q| Err(q.clone())).collect(),
    };
    items
        .into_par_iter()
        .with_min_len(256)
        .map_init(
            || (Chain::new(machine, nominal), Chain::new(machine, identified)),
            |(n, i), t| {
                if let Err(q) = &t
                    && (q.len() != machine.joints.len() || q.iter().any(|v| !v.is_finite()))
                {
                    return Compensated {
                        target: [f64::NAN; 6],
                        nominal: q.clone(),
                        corrected: vec![f64::NAN; machine.joints.len()],
                        position_error_mm: f64::NAN,
                        axis_error_rad: f64::NAN,
                        status: Status::Unreachable("invalid: a command value is missing or not a number".into()),
                    };
                }
                compensate_one(machine, n, i, t, opts)
            },
        )
        .collect()
}

/// A regular grid of `n` values per axis over `ranges` (the measured workspace).
pub fn grid(ranges: &[(f64, f64)], n: usize) -> Vec<Vec<f64>> {
    let n = n.max(1);
    let axis = |&(lo, hi): &(f64, f64)| -> Vec<f64> {
        if n == 1 || hi <= lo {
            vec![0.5 * (lo + hi)]
        } else {
            (0..n).map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64).collect()
        }
    };
    let values: Vec<Vec<f64>> = ranges.iter().map(axis).collect();
    let mut out = vec![Vec::new()];
    for v in &values {
        out = out.into_iter().flat_map(|p| v.iter().map(move |x| [p.clone(), vec![*x]].concat())).collect();
    }
    out
}

#[cfg(test)]
mod tests;
