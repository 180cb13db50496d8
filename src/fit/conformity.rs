//! Conformity with a tolerance under ISO 14253-1: the corrected model's position
//! error at each verify pose, with the expanded uncertainty (k = 2) of that measured
//! error, against the limit. Conformity is proven only when every pose's error plus
//! its U is inside the limit; non-conformity when one pose's error minus its U is
//! outside; otherwise it is not proven. U counts against whoever claims, so a machine
//! that truly fails is accepted at most as often as a measured error falls 2 u below
//! its truth (2.3 % for a normal error: `accuracy::tests`).
//!
//! The measured error's uncertainty is the measurement's: the point's covariance (the
//! tracker's MPE and the SMR, or the machine file's sigmas) and the common scale
//! errors (expansion, refraction). The corrected model is a known function, the thing
//! judged, not an input.

use crate::accuracy::{Decision, Tolerance, decide};
use crate::dataset::uncertainty_json::{Conformity, FigureDecision, PoseCheck};
use nalgebra::{Matrix3, Vector3};

/// One verify pose: its name, the corrected model's error (measured - predicted, mm,
/// base axes) and that error's covariance (mm²).
#[derive(Debug, Clone)]
pub struct PoseError {
    pub pose: String,
    pub error: Vector3<f64>,
    pub cov: Matrix3<f64>,
}

/// The decisions for `tol` over `poses` (at least one).
pub fn judge(tol: &Tolerance, poses: &[PoseError]) -> Conformity {
    let mut figures = Vec::new();
    if let Some(limit) = tol.volumetric_mm {
        figures.push(figure("volumetric", limit, poses, |p| {
            let v = p.error.norm();
            // the distance's uncertainty along the error (any direction at zero error)
            let dir = p.error.try_normalize(1e-15).unwrap_or_else(Vector3::x);
            vec![(v, (dir.transpose() * p.cov * dir)[0].max(0.0).sqrt())]
        }));
    }
    if let Some(limit) = tol.axis_mm {
        figures.push(figure("axis", limit, poses, |p| {
            (0..3).map(|k| (p.error[k].abs(), p.cov[(k, k)].max(0.0).sqrt())).collect()
        }));
    }
    let decision = overall(figures.iter().map(|f| f.decision));
    Conformity {
        rule: "ISO 14253-1: conforms when every verify pose's error + U (k = 2) is within the limit; does not conform when one pose's error - U exceeds it; else not proven".into(),
        figures,
        decision,
    }
}

/// The machine's decision: a proven failure over an unproven one over conformity.
pub fn overall(ds: impl Iterator<Item = Decision>) -> Decision {
    ds.fold(Decision::Conforms, |a, d| match (a, d) {
        (Decision::DoesNotConform, _) | (_, Decision::DoesNotConform) => Decision::DoesNotConform,
        (Decision::NotProven, _) | (_, Decision::NotProven) => Decision::NotProven,
        _ => Decision::Conforms,
    })
}

/// How many of `ds` conform, are not proven, do not conform.
pub fn tally(ds: impl Iterator<Item = Decision>) -> [usize; 3] {
    let mut c = [0; 3];
    for d in ds {
        c[match d {
            Decision::Conforms => 0,
            Decision::NotProven => 1,
            Decision::DoesNotConform => 2,
        }] += 1;
    }
    c
}

/// One figure: each pose's checks `(value, u)` decided against `limit`.
fn figure(
    name: &str,
    limit: f64,
    poses: &[PoseError],
    checks: impl Fn(&PoseError) -> Vec<(f64, f64)>,
) -> FigureDecision {
    // (pose, value, U, decision) of every check
    let all: Vec<(usize, f64, f64, Decision)> = poses
        .iter()
        .enumerate()
        .flat_map(|(i, p)| checks(p).into_iter().map(move |(v, u)| (i, v, 2.0 * u, decide(v, 2.0 * u, limit))))
        .collect();
    let decision = overall(all.iter().map(|c| c.3));
    let counts = tally((0..poses.len()).map(|i| overall(all.iter().filter(|c| c.0 == i).map(|c| c.3))));
    // the deciding check: the largest value + U, or for a failure the largest value - U
    let key =
        |c: &&(usize, f64, f64, Decision)| if decision == Decision::DoesNotConform { c.1 - c.2 } else { c.1 + c.2 };
    let deciding = all.iter().max_by(|a, b| key(a).total_cmp(&key(b)));
    let checks = (0..poses.len())
        .filter_map(|i| {
            let worst = all.iter().filter(|c| c.0 == i).max_by(|a, b| (a.1 + a.2).total_cmp(&(b.1 + b.2)))?;
            Some(PoseCheck { pose: poses[i].pose.clone(), value_mm: worst.1, expanded_mm: worst.2 })
        })
        .collect();
    FigureDecision {
        figure: name.into(),
        limit_mm: limit,
        value_mm: all.iter().map(|c| c.1).fold(0.0, f64::max),
        expanded_mm: deciding.map_or(f64::NAN, |c| c.2),
        pose: deciding.map_or_else(String::new, |c| poses[c.0].pose.clone()),
        decision,
        poses: counts,
        checks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(name: &str, e: [f64; 3], u: f64) -> PoseError {
        PoseError { pose: name.into(), error: Vector3::from(e), cov: Matrix3::identity() * u * u }
    }

    #[test]
    fn every_pose_must_conform_and_one_proven_failure_fails_the_machine() {
        let tol = Tolerance { volumetric_mm: Some(0.05), ..Default::default() };
        // 0.03 + 2 x 0.005 = 0.04 <= 0.05: conforms
        let ok = [pose("a", [0.03, 0.0, 0.0], 0.005), pose("b", [0.0, 0.02, 0.0], 0.005)];
        let c = judge(&tol, &ok);
        assert_eq!(c.decision, Decision::Conforms);
        assert_eq!(c.figures[0].poses, [2, 0, 0]);
        assert!((c.figures[0].value_mm - 0.03).abs() < 1e-15 && c.figures[0].pose == "a");
        // 0.045 + 0.01 > 0.05 > 0.045 - 0.01: not proven, and it decides
        let unsure = [ok[0].clone(), pose("c", [0.0, 0.0, 0.045], 0.005)];
        let c = judge(&tol, &unsure);
        assert_eq!((c.decision, c.figures[0].pose.as_str()), (Decision::NotProven, "c"));
        // 0.07 - 0.01 > 0.05: a proven failure, whatever the others
        let bad = [unsure[0].clone(), unsure[1].clone(), pose("d", [0.07, 0.0, 0.0], 0.005)];
        let c = judge(&tol, &bad);
        assert_eq!(
            (c.decision, c.figures[0].pose.as_str(), c.figures[0].poses),
            (Decision::DoesNotConform, "d", [1, 1, 1])
        );
        assert!((c.figures[0].expanded_mm - 0.01).abs() < 1e-15);
    }

    #[test]
    fn the_volumetric_figure_takes_the_uncertainty_along_the_error_and_the_axis_figure_each_axis() {
        // a covariance long in z: an error along x sees only the x part
        let p = PoseError {
            pose: "p".into(),
            error: Vector3::new(0.04, 0.0, 0.0),
            cov: Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, 1e-2)),
        };
        let c = judge(&Tolerance { volumetric_mm: Some(0.043), axis_mm: Some(0.043), ..Default::default() }, &[p]);
        // volumetric: 0.04 + 2 x 0.001 = 0.042 <= 0.043; axis: z's 0 + 2 x 0.1 > 0.043
        assert_eq!(c.figures[0].decision, Decision::Conforms);
        assert_eq!(c.figures[1].decision, Decision::NotProven);
        assert_eq!(c.decision, Decision::NotProven);
    }
}
