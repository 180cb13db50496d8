//! The corrected model's TCP uncertainty over the workspace: the parameters' combined
//! covariance carried to the TCP at configurations that fill the strokes (a grid for
//! up to three joints, else a Halton sequence: a robot's reachable set sampled), each
//! with its position, its standard uncertainty per base axis and its expanded
//! uncertainty (k = 2) along the worst direction.

use super::tcp_uncertainty::{expanded_worst, position_covariance};
use crate::kinematics::Chain;
use crate::machine::Machine;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Points of the map: a grid of this many levels per joint up to three joints, else
/// this many Halton points.
const GRID_LEVELS: usize = 11;
const HALTON_POINTS: usize = 1000;

/// One point of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPoint {
    pub q: Vec<f64>,
    /// The corrected model's TCP (mm, base frame).
    pub position: [f64; 3],
    /// Standard uncertainty along each base axis (mm).
    pub u: [f64; 3],
    /// Expanded uncertainty (k = 2) along the worst direction (mm).
    pub expanded_worst: f64,
}

/// The configurations of the map, and how they were chosen. The joints' full ranges
/// (the strokes a controller may command).
pub fn configurations(machine: &Machine) -> (Vec<Vec<f64>>, String) {
    let strokes: Vec<(f64, f64)> = machine.joints.iter().map(|j| j.range).collect();
    let n = strokes.len();
    if n <= 3 {
        let qs = crate::stats::grid(&strokes, GRID_LEVELS);
        (qs, format!("a grid of {GRID_LEVELS} positions per joint over the full ranges"))
    } else {
        let qs = crate::stats::halton(&strokes, HALTON_POINTS, 0);
        (qs, format!("{HALTON_POINTS} Halton points over the joints' full ranges"))
    }
}

/// The map at `qs` for the parameters `params` whose free ones `free` have the
/// covariance `cov`.
pub fn map(machine: &Machine, params: &[f64], free: &[usize], cov: &DMatrix<f64>, qs: &[Vec<f64>]) -> Vec<MapPoint> {
    let chain = Chain::new(machine, params);
    qs.par_iter()
        .map(|q| {
            let v = position_covariance(machine, params, free, cov, q);
            let p = chain.pose(q);
            MapPoint {
                q: q.clone(),
                position: [p[0], p[1], p[2]],
                u: std::array::from_fn(|k| v[(k, k)].max(0.0).sqrt()),
                expanded_worst: expanded_worst(&v, 2.0),
            }
        })
        .collect()
}

/// The point of largest U (the first of equals).
pub fn worst(points: &[MapPoint]) -> Option<&MapPoint> {
    points.iter().reduce(|a, b| if b.expanded_worst > a.expanded_worst { b } else { a })
}
