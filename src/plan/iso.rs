//! The poses a standard's test measures, named as [`TestPose`] knows them.
//!
//! - **ISO 9283** (a robot's pose accuracy and repeatability): a cube in the measured
//!   part of the workspace, centred on the TCP of a configuration near the nominal
//!   TCPs' centroid (the nearest about which the largest cube is reached); the test plane is
//!   the diagonal one through the cube's edges C1-C2 and C7-C8; P1 is the centre and
//!   P2-P5 lie on the plane's diagonals, a tenth of a diagonal in from the corners.
//!   The tool keeps the axis it has at that configuration. Each
//!   cycle visits P1 to P5 in order (the standard: 30 cycles). The joints come from
//!   the nominal model's inverse kinematics: the poses the controller is commanded.
//! - **ISO 230-2** (an NC axis' positioning): targets spread over the axis' measured
//!   stroke with irregular spacing (so that a periodic error shows), the other axes
//!   at the middle of theirs; each run approaches every target going up, then every
//!   one going down (the standard: 5 runs, at least 5 targets per metre and 5 in all).

use crate::accuracy::TestPose;
use crate::kinematics::{Chain, ik};
use crate::machine::{JointKind, Machine};
use nalgebra::Vector3;
use rand::Rng;

/// Where the cube search starts: this share of the TCPs' smallest extent.
const CUBE_START: f64 = 0.5;
/// The cube shrinks by this factor until all five poses are reachable in the strokes.
const CUBE_SHRINK: f64 = 0.8;
const CUBE_TRIES: usize = 12;
/// The configurations nearest the TCPs' centroid whose TCP is tried as the cube's centre.
const CUBE_CENTRES: usize = 30;

/// ISO 9283's poses for `cycles` cycles of the machine at `params` (its nominal)
/// within `strokes` (per joint).
pub fn iso9283(
    machine: &Machine,
    params: &[f64],
    strokes: &[(f64, f64)],
    cycles: usize,
) -> Result<Vec<(String, Vec<f64>)>, String> {
    if machine.joints.len() < ik::MIN_JOINTS {
        return Err(format!(
            "ISO 9283 poses are set by position and tool axis: the inverse kinematics needs {} joints or more, {} has {}",
            ik::MIN_JOINTS,
            machine.name,
            machine.joints.len()
        ));
    }
    if cycles < 2 {
        return Err("ISO 9283 needs at least 2 cycles (the standard: 30)".into());
    }
    let chain = Chain::new(machine, params);
    let samples = crate::stats::halton(strokes, 500, 0);
    let tcps: Vec<Vector3<f64>> = samples.iter().map(|q| Vector3::from_row_slice(&chain.pose(q)[..3])).collect();
    let centroid = tcps.iter().sum::<Vector3<f64>>() / tcps.len() as f64;
    // the cube about a configuration's TCP, the configurations nearest the centroid
    // first (a robot's centroid may lie where no pose reaches: near its base)
    let mut near: Vec<usize> = (0..tcps.len()).collect();
    near.sort_by(|&a, &b| (tcps[a] - centroid).norm().total_cmp(&(tcps[b] - centroid).norm()));
    near.truncate(CUBE_CENTRES);
    if near.is_empty() {
        return Err("no configurations in the strokes".into());
    }
    let extent = (0..3)
        .map(|k| {
            let (lo, hi) = tcps.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[k]), h.max(p[k])));
            hi - lo
        })
        .fold(f64::INFINITY, f64::min);
    let mut side = CUBE_START * extent;
    for _ in 0..CUBE_TRIES {
        let found = near.iter().find_map(|&k| {
            let start = &samples[k];
            let axis = Vector3::from_row_slice(&chain.pose(start)[3..6]);
            cube_poses(&chain, &tcps[k], &axis, side, start, strokes)
        });
        if let Some(qs) = found {
            let mut out = Vec::with_capacity(5 * cycles);
            for cycle in 1..=cycles as u32 {
                for (k, q) in qs.iter().enumerate() {
                    out.push((TestPose::Iso9283 { pose: k as u8 + 1, cycle }.name(), q.clone()));
                }
            }
            return Ok(out);
        }
        side *= CUBE_SHRINK;
    }
    Err(format!(
        "no ISO 9283 cube of {:.1} mm or more is reachable with the tool axis held, inside the strokes: widen them (--stroke)",
        side / CUBE_SHRINK
    ))
}

/// The joints of P1-P5 of a cube of `side` about `centre`, None where one of them is
/// not reached inside the strokes.
fn cube_poses(
    chain: &Chain,
    centre: &Vector3<f64>,
    axis: &Vector3<f64>,
    side: f64,
    start: &[f64],
    strokes: &[(f64, f64)],
) -> Option<Vec<Vec<f64>>> {
    let h = 0.5 * side;
    // the plane through C1 (-,-,-), C2 (+,-,-), C7 (+,+,+), C8 (-,+,+); 0.8 of each
    // half-diagonal out from the centre is a tenth of the diagonal in from its corner
    let corners = [[-h, -h, -h], [h, -h, -h], [h, h, h], [-h, h, h]];
    let mut points = vec![*centre];
    points.extend(corners.iter().map(|c| centre + Vector3::from(*c) * 0.8));
    let opts = ik::IkOptions::default();
    points
        .iter()
        .map(|p| {
            let target = [p.x, p.y, p.z, axis.x, axis.y, axis.z];
            let s = ik::solve(chain, &target, start, &opts).ok()?;
            let inside = s.q.iter().zip(strokes).all(|(v, (lo, hi))| *v >= lo - 1e-9 && *v <= hi + 1e-9);
            (inside && s.position_error_mm < 1e-6).then(|| s.q.iter().map(|v| (v * 1e4).round() / 1e4).collect())
        })
        .collect()
}

/// ISO 230-2's poses of the linear axis `axis`: `targets` targets over its stroke
/// (None: 5 per metre, at least 5), `runs` bidirectional runs, spacing drawn from `seed`.
pub fn iso230(
    machine: &Machine,
    axis: &str,
    strokes: &[(f64, f64)],
    targets: Option<usize>,
    runs: usize,
    seed: u64,
) -> Result<Vec<(String, Vec<f64>)>, String> {
    let j = machine.joint_index(axis).ok_or_else(|| {
        let names: Vec<&str> = machine.joints.iter().map(|j| j.name.as_str()).collect();
        format!("--iso230-2 {axis}: {} has no such axis (its axes: {})", machine.name, names.join(", "))
    })?;
    if machine.joints[j].kind != JointKind::Prismatic {
        return Err(format!(
            "--iso230-2 {axis}: a rotary axis' positioning needs its angle measured (an angle encoder or a polygon), not a tracker's points"
        ));
    }
    if runs < 2 {
        return Err("ISO 230-2 needs at least 2 runs each way (the standard: 5)".into());
    }
    let (lo, hi) = strokes[j];
    let length = hi - lo;
    let m = targets.unwrap_or_else(|| ((5.0 * length / 1000.0).ceil() as usize).max(5));
    if m < 2 || !(length > 0.0) {
        return Err(format!("--iso230-2 {axis}: at least 2 targets over a stroke longer than 0"));
    }
    // evenly spread, each moved by up to a fifth of the spacing, inside 5 % margins
    let (a, b) = (lo + 0.05 * length, hi - 0.05 * length);
    let step = (b - a) / (m - 1) as f64;
    let mut rng = crate::rng::stream(seed, crate::rng::streams::POSES);
    let positions: Vec<f64> = (0..m)
        .map(|i| {
            let jitter = if i == 0 || i == m - 1 { 0.0 } else { rng.random_range(-0.2..0.2) * step };
            ((a + step * i as f64 + jitter) * 1e3).round() / 1e3
        })
        .collect();
    let rest: Vec<f64> = strokes.iter().map(|(l, h)| ((0.5 * (l + h)) * 1e4).round() / 1e4).collect();
    let at = |x: f64| {
        let mut q = rest.clone();
        q[j] = x;
        q
    };
    let mut out = Vec::with_capacity(2 * m * runs);
    for run in 1..=runs as u32 {
        for (i, x) in positions.iter().enumerate() {
            out.push((TestPose::Iso230 { axis: axis.into(), target: i as u32 + 1, up: true, run }.name(), at(*x)));
        }
        for (i, x) in positions.iter().enumerate().rev() {
            out.push((TestPose::Iso230 { axis: axis.into(), target: i as u32 + 1, up: false, run }.name(), at(*x)));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cube_poses_reach_the_cube_with_the_tool_axis_held() {
        let m = crate::machine::builtin::builtin("compound5").unwrap().unwrap();
        let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
        let p = m.nominal();
        let poses = iso9283(&m, &p, &strokes, 3).unwrap();
        assert_eq!(poses.len(), 15);
        assert_eq!(poses[0].0, "P1-c01");
        assert_eq!(poses[14].0, "P5-c03");
        let chain = Chain::new(&m, &p);
        let at = |k: usize| Vector3::from_row_slice(&chain.pose(&poses[k].1)[..3]);
        // P2-P5 about P1: on one plane, symmetric, at 0.8 of the cube's half-diagonals
        let d: Vec<Vector3<f64>> = (1..5).map(|k| at(k) - at(0)).collect();
        assert!((d[0] + d[2]).norm() < 1e-3 && (d[1] + d[3]).norm() < 1e-3, "{d:?}");
        let n = d[0].cross(&d[1]);
        assert!(n.dot(&d[2]).abs() < 1e-3 * n.norm() && n.dot(&d[3]).abs() < 1e-3 * n.norm());
        let axis0 = Vector3::from_row_slice(&chain.pose(&poses[0].1)[3..6]);
        for (_, q) in &poses {
            let axis = Vector3::from_row_slice(&chain.pose(q)[3..6]);
            assert!((axis - axis0).norm() < 1e-6);
        }
    }

    #[test]
    fn a_robot_s_cube_is_found_off_its_centroid() {
        // the UR10's TCPs surround its base: their centroid is near it, where no pose
        // reaches with a held tool axis; a configuration's TCP nearby serves
        let m = crate::machine::builtin::builtin("ur10").unwrap().unwrap();
        let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
        let poses = iso9283(&m, &m.nominal(), &strokes, 2).unwrap();
        let chain = Chain::new(&m, &m.nominal());
        let at = |k: usize| Vector3::from_row_slice(&chain.pose(&poses[k].1)[..3]);
        // P2 and P4 are opposite corners' points: 0.8 of the cube's space diagonal apart
        let side = (at(1) - at(3)).norm() / (0.8 * 3f64.sqrt());
        assert!(side > 100.0, "a cube of {side:.1} mm");
    }

    #[test]
    fn iso_230_runs_go_up_then_down_at_the_same_targets() {
        let m = crate::machine::builtin::builtin("compound5").unwrap().unwrap();
        let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
        let poses = iso230(&m, "X", &strokes, Some(6), 5, 1).unwrap();
        assert_eq!(poses.len(), 60);
        let j = m.joint_index("X").unwrap();
        let up: Vec<f64> = poses[..6].iter().map(|p| p.1[j]).collect();
        let down: Vec<f64> = poses[6..12].iter().map(|p| p.1[j]).rev().collect();
        assert_eq!(up, down);
        assert!(up.windows(2).all(|w| w[1] > w[0]), "{up:?}");
        assert_eq!(poses[6].0, "X-t06-down-r1");
        assert!(iso230(&m, "A", &strokes, None, 5, 1).unwrap_err().contains("rotary"));
        assert!(iso230(&m, "Q", &strokes, None, 5, 1).unwrap_err().contains("no such axis"));
    }
}
