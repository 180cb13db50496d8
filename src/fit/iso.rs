//! The standards' accuracy figures of a session's test poses (known by their names,
//! [`TestPose`]): ISO 9283's AP and RP at the cube poses P1-P5 over their cycles, and
//! ISO 230-2's A, E, R, M and B of each linear axis from its bidirectional runs. Both
//! before and after the calibration: a pose's residual is the measured position less
//! the model's, so the nominal model's residual is the machine's error as the
//! controller commands it today, the calibrated model's what remains once
//! compensated.

use super::PoseIn;
use crate::accuracy::{self, TestPose};
use crate::dataset::iso_json::{Iso230Axis, Iso9283Json, Iso9283Pose};
use crate::machine::{JointKind, Machine};
use nalgebra::Vector3;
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
    let mut cube: BTreeMap<u8, Vec<Pair>> = BTreeMap::new();
    // axis -> target -> (up, down) -> runs of (before, after) deviations
    type Runs = BTreeMap<u32, (Vec<(u32, Vector3<f64>, Vector3<f64>)>, Vec<(u32, Vector3<f64>, Vector3<f64>)>)>;
    let mut runs: BTreeMap<String, Runs> = BTreeMap::new();
    for ((p, b), a) in poses.iter().zip(before).zip(after).filter(|((p, _), _)| p.verify) {
        let (rb, ra) = (residual(p, b), residual(p, a));
        match TestPose::parse(&p.pose) {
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
