//! The standards' accuracy figures of a session's test poses (known by their names,
//! [`TestPose`]): ISO 9283's AP and RP at the cube poses P1-P5 over their cycles, and
//! ISO 230-2's A, E, R, M and B of each linear axis from its bidirectional runs. Both
//! before and after the calibration: a pose's residual is the measured position less
//! the model's, so the nominal model's residual is the machine's error as the
//! controller commands it today, the calibrated model's what remains once
//! compensated.

use super::PoseIn;
use super::conformity::PoseError;
use crate::accuracy::{self, TestPose, Tolerance};
use crate::dataset::iso_json::{Iso230Axis, Iso9283Json, Iso9283Orientation, Iso9283Pose};
use crate::dataset::uncertainty_json::{FigureDecision, PoseCheck};
use crate::machine::{JointKind, Machine};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use std::collections::BTreeMap;

/// The figures, and what could not be computed (for the warnings).
#[derive(Debug, Clone, Default)]
pub struct IsoFigures {
    pub iso9283: Option<Iso9283Json>,
    pub iso230_2: Vec<Iso230Axis>,
    pub notes: Vec<String>,
}

/// A test pose's position residuals (base axes) under the nominal and the calibrated model.
type Pair = (Vector3<f64>, Vector3<f64>);

/// A verify pose's position residual in the base axes: before and after.
fn residual(p: &PoseIn, r: &[f64; 6]) -> Vector3<f64> {
    let e = Vector3::new(r[0], r[1], r[2]);
    p.obs.axes.map_or(e, |a| a.transpose() * e)
}

/// The figures of the test poses among `poses`, whose residuals under the nominal
/// and the calibrated model are `before` and `after` (one per pose).
pub fn figures(machine: &Machine, poses: &[PoseIn], before: &[[f64; 6]], after: &[[f64; 6]]) -> IsoFigures {
    let items = poses
        .iter()
        .zip(before)
        .zip(after)
        .filter(|((p, _), _)| p.verify)
        .map(|((p, b), a)| (p.pose.as_str(), (residual(p, b), residual(p, a))));
    let mut out = of_residuals(machine, items);
    if let Some(s) = &mut out.iso9283 {
        orientation(poses, before, after, s);
    }
    out
}

/// ISO 9283's orientation figures of each cube pose, from the residuals' rows 3..6,
/// where the session measures orientation or the tool axis.
fn orientation(poses: &[PoseIn], before: &[[f64; 6]], after: &[[f64; 6]], s: &mut Iso9283Json) {
    let angular = |p: &PoseIn, r: &[f64; 6]| {
        let v = Vector3::new(r[3], r[4], r[5]);
        // a tool axis' deviation in the base axes; a rotation's stays in the tool frame
        if p.obs.rot.is_none() { p.obs.axes.map_or(v, |a| a.transpose() * v) } else { v }
    };
    for fig in &mut s.poses {
        let (b, a): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) = poses
            .iter()
            .zip(before.iter().zip(after))
            .filter(|(p, _)| {
                p.verify
                    && matches!(TestPose::parse(&p.pose), Some(TestPose::Iso9283 { pose, .. }) if format!("P{pose}") == fig.pose)
            })
            .map(|(p, (rb, ra))| (angular(p, rb), angular(p, ra)))
            .unzip();
        // nothing measured (NaN rows: a table of positions)
        if a.len() < 2
            || a.iter().all(|v| v.norm() == 0.0)
            || a.iter().chain(&b).any(|v| !v.iter().all(|x| x.is_finite()))
        {
            continue;
        }
        let mean = |v: &[Vector3<f64>]| v.iter().sum::<Vector3<f64>>() / v.len() as f64;
        let (mb, ma) = (mean(&b), mean(&a));
        let s3: [f64; 3] = std::array::from_fn(|k| {
            let var = a.iter().map(|v| (v[k] - ma[k]).powi(2)).sum::<f64>() / (a.len() - 1) as f64;
            3.0 * var.sqrt()
        });
        fig.orientation = Some(Iso9283Orientation { ap_before_rad: mb.into(), ap_after_rad: ma.into(), rp_rad: s3 });
    }
}

/// Axis -> target -> (runs up, runs down), each run (its number, its residuals).
type Runs = BTreeMap<String, BTreeMap<u32, (Vec<Run>, Vec<Run>)>>;

/// The figures of the test poses among `items` (name, residuals before and after).
fn of_residuals<'a>(machine: &Machine, items: impl Iterator<Item = (&'a str, Pair)>) -> IsoFigures {
    let mut cube: BTreeMap<u8, Vec<Pair>> = BTreeMap::new();
    let mut runs: Runs = BTreeMap::new();
    for (name, (rb, ra)) in items {
        match TestPose::parse(name) {
            Some(TestPose::Iso9283 { pose, .. }) => cube.entry(pose).or_default().push((rb, ra)),
            Some(TestPose::Iso230 { axis, target, up, run }) => {
                let t = runs.entry(axis).or_default().entry(target).or_default();
                if up { &mut t.0 } else { &mut t.1 }.push((run, rb, ra));
            }
            None => {}
        }
    }
    let mut out = IsoFigures::default();
    if !cube.is_empty() {
        out.iso9283 = iso9283(&cube, &mut out.notes);
    }
    for (axis, targets) in runs {
        match iso230(machine, &axis, targets) {
            Ok(a) => out.iso230_2.push(a),
            Err(e) => out.notes.push(format!("ISO 230-2 of axis {}: {e}", crate::text::shown(&axis))),
        }
    }
    out
}

fn iso9283(cube: &BTreeMap<u8, Vec<Pair>>, notes: &mut Vec<String>) -> Option<Iso9283Json> {
    let mut poses = Vec::new();
    for (&k, cycles) in cube {
        let at = |f: &dyn Fn(&Pair) -> Vector3<f64>| -> Vec<[f64; 3]> { cycles.iter().map(|c| f(c).into()).collect() };
        // the residuals are attained less commanded: commanded at 0
        match (accuracy::pose([0.0; 3], &at(&|c| c.0)), accuracy::pose([0.0; 3], &at(&|c| c.1))) {
            (Ok(b), Ok(a)) => poses.push(Iso9283Pose {
                pose: format!("P{k}"),
                cycles: cycles.len(),
                ap_before_mm: b.ap,
                ap_after_mm: a.ap,
                ap_xyz_after_mm: a.ap_xyz,
                rp_mm: a.rp,
                orientation: None,
            }),
            (Err(e), _) | (_, Err(e)) => notes.push(format!("ISO 9283 at P{k}: {e}")),
        }
    }
    let missing: Vec<String> = (1..=5u8).filter(|k| !cube.contains_key(k)).map(|k| format!("P{k}")).collect();
    if !missing.is_empty() {
        notes.push(format!("ISO 9283: no cycles at {} (the standard measures P1-P5)", missing.join(", ")));
    }
    if poses.is_empty() {
        return None;
    }
    let max = |f: &dyn Fn(&Iso9283Pose) -> f64| poses.iter().map(f).fold(0.0, f64::max);
    Some(Iso9283Json {
        ap_before_mm: max(&|p| p.ap_before_mm),
        ap_after_mm: max(&|p| p.ap_after_mm),
        rp_mm: max(&|p| p.rp_mm),
        poses,
    })
}

type Run = (u32, Vector3<f64>, Vector3<f64>);

fn iso230(machine: &Machine, axis: &str, targets: BTreeMap<u32, (Vec<Run>, Vec<Run>)>) -> Result<Iso230Axis, String> {
    let joint = machine.joint_index(axis).ok_or_else(|| format!("the machine has no joint {axis}"))?;
    if machine.joints[joint].kind != JointKind::Prismatic {
        return Err(
            "a rotary axis' positioning needs its angle measured; a tracker's points give a linear axis' only".into()
        );
    }
    let u = crate::kinematics::joint_direction(machine, joint);
    // deviations per target, runs in their order
    let along = |runs: &[Run], after: bool| -> Vec<f64> {
        let mut r = runs.to_vec();
        r.sort_by_key(|x| x.0);
        r.iter().map(|x| if after { x.2 } else { x.1 }.dot(&u)).collect()
    };
    let side = |up: bool, after: bool| -> Vec<Vec<f64>> {
        targets.values().map(|(a, b)| along(if up { a } else { b }, after)).collect()
    };
    let before = accuracy::positioning(&side(true, false), &side(false, false))?;
    let after = accuracy::positioning(&side(true, true), &side(false, true))?;
    let runs = targets.values().map(|(a, b)| a.len().min(b.len())).min().unwrap_or(0);
    Ok(Iso230Axis {
        axis: axis.to_string(),
        unit: "mm".into(),
        targets: targets.len(),
        runs,
        before: before.figures,
        after: after.figures,
    })
}

/// Draws of the measurement behind a toleranced figure: the figure's U (k = 2) is the
/// half-width of its draws' 95.45 % interval, each draw the test poses' residuals
/// moved by their measurement's error (JCGM 101: the figures are maxima, ranges and
/// distances, not linear in the points).
const FIGURE_DRAWS: usize = 2000;

/// The decisions of the standards' figures `tol` sets, on the verify poses' errors
/// after calibration with their covariances (`errors`, base axes). An error where the
/// session has no test poses for a toleranced figure.
pub fn judge_figures(
    tol: &Tolerance,
    machine: &Machine,
    errors: &[PoseError],
    seed: u64,
) -> Result<Vec<FigureDecision>, String> {
    let of = |shift: &dyn Fn(usize) -> Vector3<f64>| {
        let items = errors.iter().enumerate().map(|(i, e)| {
            let r = e.error + shift(i);
            (e.pose.as_str(), (r, r))
        });
        of_residuals(machine, items)
    };
    let measured = of(&|_| Vector3::zeros());
    let roots: Vec<Matrix3<f64>> =
        errors.iter().map(|e| e.cov.cholesky().map_or_else(Matrix3::zeros, |c| c.l())).collect();
    let draws: Vec<IsoFigures> = (0..FIGURE_DRAWS)
        .map(|d| {
            let mut rng = crate::rng::stream(seed, crate::rng::streams::FIGURE_DRAWS + d as u64);
            let z: Vec<Vector3<f64>> =
                (0..errors.len()).map(|_| Vector3::from_fn(|_, _| rng.sample(rand_distr::StandardNormal))).collect();
            of(&|i| roots[i] * z[i])
        })
        .collect();
    let mut out = Vec::new();
    // the largest over the poses, and each pose's
    type PerPose = fn(&Iso9283Pose) -> f64;
    let largest =
        |f: &IsoFigures, get: PerPose| f.iso9283.as_ref().map(|s| s.poses.iter().map(get).fold(0.0, f64::max));
    for (limit, name, get) in [
        (tol.iso9283_ap_mm, "ISO 9283 AP", (|p: &Iso9283Pose| p.ap_after_mm) as PerPose),
        (tol.iso9283_rp_mm, "ISO 9283 RP", |p: &Iso9283Pose| p.rp_mm),
    ] {
        let Some(limit) = limit else { continue };
        let value = largest(&measured, get).ok_or_else(|| {
            format!("a tolerance on {name} needs the session's ISO 9283 test poses (meta plan --iso9283)")
        })?;
        let drawn: Vec<f64> = draws.iter().filter_map(|f| largest(f, get)).collect();
        let at =
            measured.iso9283.as_ref().and_then(|s| s.poses.iter().find(|p| get(p) == value)).map(|p| p.pose.clone());
        out.push(decision(name, limit, value, &drawn, at.unwrap_or_default(), vec![]));
    }
    if let Some(limit) = tol.iso230_a_mm {
        if measured.iso230_2.is_empty() {
            return Err(
                "a tolerance on ISO 230-2 A needs the session's ISO 230-2 runs (meta plan --iso230-2 AXIS)".into()
            );
        }
        let mut checks = Vec::new();
        let mut per_axis = Vec::new();
        for a in &measured.iso230_2 {
            let drawn: Vec<f64> =
                draws.iter().filter_map(|f| f.iso230_2.iter().find(|x| x.axis == a.axis).map(|x| x.after.a)).collect();
            let d = decision("ISO 230-2 A", limit, a.after.a, &drawn, a.axis.clone(), vec![]);
            checks.push(PoseCheck { pose: a.axis.clone(), value_mm: d.value_mm, expanded_mm: d.expanded_mm });
            per_axis.push(d);
        }
        let decided = super::conformity::overall(per_axis.iter().map(|d| d.decision));
        let deciding = per_axis
            .iter()
            .max_by(|a, b| (a.value_mm + a.expanded_mm).total_cmp(&(b.value_mm + b.expanded_mm)))
            .cloned();
        if let Some(mut d) = deciding {
            d.decision = decided;
            d.poses = super::conformity::tally(per_axis.iter().map(|x| x.decision));
            d.checks = checks;
            out.push(d);
        }
    }
    Ok(out)
}

/// One figure's decision, its U from its draws.
fn decision(name: &str, limit: f64, value: f64, drawn: &[f64], at: String, checks: Vec<PoseCheck>) -> FigureDecision {
    let mut v = drawn.to_vec();
    v.sort_by(f64::total_cmp);
    let u = if v.len() >= 2 {
        let (low, high) = super::monte_carlo::interval(&v);
        0.5 * (high - low)
    } else {
        f64::NAN
    };
    let d = accuracy::decide(value, u, limit);
    FigureDecision {
        figure: name.into(),
        limit_mm: limit,
        value_mm: value,
        expanded_mm: u,
        pose: at,
        decision: d,
        poses: super::conformity::tally(std::iter::once(d)),
        checks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accuracy::Decision;

    /// Poses P1-P5 of `cycles` cycles, P1's errors `offset` (the others' 0) plus a
    /// scatter of `spread` (deterministic), each measured with the covariance `cov`.
    fn cube(offset: Vector3<f64>, spread: f64, cycles: u32, cov: Matrix3<f64>) -> Vec<PoseError> {
        let mut rng = crate::rng::stream(9, 0);
        (1..=cycles)
            .flat_map(|c| (1..=5u8).map(move |k| (k, c)))
            .map(|(pose, cycle)| PoseError {
                pose: TestPose::Iso9283 { pose, cycle }.name(),
                error: if pose == 1 { offset } else { Vector3::zeros() }
                    + Vector3::from_fn(|_, _| spread * rng.sample::<f64, _>(rand_distr::StandardNormal)),
                cov,
            })
            .collect()
    }

    #[test]
    fn the_u_of_a_far_barycentre_is_its_mean_s_and_the_decision_follows() {
        let m = crate::machine::builtin::builtin("compound5").unwrap().unwrap();
        // P1's AP far above the noise and the others': the largest AP is P1's, linear
        // in its barycentre, whose u along the offset (x) is sigma_x / sqrt(30):
        // U = 2 x 0.03 / sqrt(30) = 0.01095 mm (were the five alike, the largest of
        // five would spread 0.67 times as much)
        let cov = Matrix3::from_diagonal(&Vector3::new(0.03f64.powi(2), 0.07f64.powi(2), 0.05f64.powi(2)));
        let errors = cube(Vector3::new(0.2, 0.0, 0.0), 0.01, 30, cov);
        let tol = Tolerance { iso9283_ap_mm: Some(0.25), ..Default::default() };
        let d = &judge_figures(&tol, &m, &errors, 1).unwrap()[0];
        let expected = 2.0 * 0.03 / 30f64.sqrt();
        // 2000 draws fix the interval's half-width to about 3 %
        assert!((d.expanded_mm - expected).abs() < 0.1 * expected, "U {} against {expected}", d.expanded_mm);
        assert_eq!(d.decision, Decision::Conforms, "{d:?}");
        let tight = Tolerance { iso9283_ap_mm: Some(0.1), ..Default::default() };
        assert_eq!(judge_figures(&tight, &m, &errors, 1).unwrap()[0].decision, Decision::DoesNotConform);
        let at = Tolerance { iso9283_ap_mm: Some(d.value_mm), ..Default::default() };
        assert_eq!(judge_figures(&at, &m, &errors, 1).unwrap()[0].decision, Decision::NotProven);
        // no test poses for a toleranced figure: said
        let none = judge_figures(&Tolerance { iso230_a_mm: Some(0.1), ..Default::default() }, &m, &errors, 1);
        assert!(none.unwrap_err().contains("--iso230-2"));
    }
}
