//! Per-axis compensation tables from the ISO 230-1 errors: each axis' positioning
//! error in its own sense and unit, and the tool's motion error that the axis' motion
//! alone causes, in the frame's x, y, z (what cross-compensation tables carry). And
//! the sign test that goes with every table: a few points where the correction is
//! large, with the change a measurement there must show.

use super::grid::AxisGrid;
use super::iso230::{Iso230, interpolate};
use crate::machine::Machine;
use crate::nc::{Block, Dialect};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// One axis' tables at its grid positions.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisTable {
    pub joint: usize,
    /// The controller's axis name (the machine's joint name).
    pub name: String,
    pub letter: char,
    pub linear: bool,
    pub positions: Vec<f64>,
    pub step: f64,
    pub covers_travel: bool,
    /// Actual minus commanded position of the axis, in its own sense and unit (mm or
    /// deg): the ISO 230-2 deviation, the sign of a SINUMERIK LEC value.
    pub positioning: Vec<f64>,
    /// The tool's motion error of this axis' motion against nominal (mm, the frame's
    /// x, y, z): the positioning along the axis itself, straightness and squareness
    /// across it. Zero for a rotary axis (its errors move the tool by the distance
    /// from its line: a table of its own position cannot carry them).
    pub motion: [Vec<f64>; 3],
}

impl AxisTable {
    /// The unit of the axis' positions and positioning values.
    pub fn unit(&self) -> &'static str {
        if self.linear { "mm" } else { "deg" }
    }
}

/// The tables of the axes in `grids`, from `iso` computed at those grids' positions.
pub fn axis_tables(iso: &Iso230, grids: &[AxisGrid]) -> Vec<AxisTable> {
    grids
        .iter()
        .filter_map(|g| {
            let k = iso.axes.iter().position(|a| a.joint == g.joint)?;
            let (a, ln, lc) = (&iso.axes[k], &iso.nominal_lines[k], &iso.lines[k]);
            let c = iso.table(g.joint)?;
            let value = |comp: usize, x: f64| interpolate(&c.positions, &c.values[comp], x);
            let mut positioning = Vec::new();
            let mut motion: [Vec<f64>; 3] = Default::default();
            for &x in &g.positions {
                let t = nalgebra::Vector3::new(value(0, x), value(1, x), value(2, x));
                let e = nalgebra::Vector3::new(value(3, x), value(4, x), value(5, x));
                if a.linear {
                    let d = (lc.direction - ln.direction) * x + t;
                    positioning.push(d.dot(&ln.direction));
                    for i in 0..3 {
                        motion[i].push(d[i]);
                    }
                } else {
                    positioning.push(x * (lc.direction.dot(&ln.direction) - 1.0) + e.dot(&ln.direction) / DEG);
                    for m in &mut motion {
                        m.push(0.0);
                    }
                }
            }
            Some(AxisTable {
                joint: g.joint,
                name: a.name.clone(),
                letter: a.letter,
                linear: a.linear,
                positions: g.positions.clone(),
                step: g.step,
                covers_travel: g.covers_travel,
                positioning,
                motion,
            })
        })
        .collect()
}

/// The component of `t`'s motion error along the linear axis `onto` (in that axis'
/// sense), from the nominal lines of `iso`.
pub fn along(iso: &Iso230, t: &AxisTable, onto: usize) -> Vec<f64> {
    let Some(k) = iso.axes.iter().position(|a| a.joint == onto) else { return vec![0.0; t.positions.len()] };
    let u = iso.nominal_lines[k].direction;
    (0..t.positions.len()).map(|i| t.motion[0][i] * u[0] + t.motion[1][i] * u[1] + t.motion[2][i] * u[2]).collect()
}

/// `x` with `decimals` digits, a value that rounds to zero written without its sign.
pub fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    if s.trim_start_matches(['-', '+']).chars().all(|c| c == '0' || c == '.') { s.replace('-', "") } else { s }
}

/// `x` as [`fixed`] with its sign always written (`+0.00000` for a zero).
pub fn signed(x: f64, decimals: usize) -> String {
    let s = fixed(x, decimals);
    if s.starts_with('-') { s } else { format!("+{s}") }
}

/// `values` as a format whose end values act beyond the table writes them: 0 at both
/// ends where the table does not cover the travel.
pub fn ends_zeroed(values: &[f64], covers_travel: bool) -> Vec<f64> {
    let n = values.len();
    values.iter().enumerate().map(|(i, v)| if !covers_travel && (i == 0 || i + 1 == n) { 0.0 } else { *v }).collect()
}

/// The largest absolute value of `v` at a position inside `range`, and its index.
fn largest(positions: &[f64], v: &[f64], range: (f64, f64)) -> (usize, f64) {
    let inside = |i: usize| positions[i] >= range.0 - 1e-9 && positions[i] <= range.1 + 1e-9;
    v.iter()
        .enumerate()
        .filter(|(i, _)| inside(*i))
        .fold((0, 0.0), |b, (i, x)| if x.abs() > b.1.abs() { (i, *x) } else { b })
}

/// Below this (mm or deg) a sign test cannot tell a sign: a tracker resolves about a
/// micrometre.
const RESOLVED: f64 = 1e-3;

/// One table of a sign test: what it is, the axis whose position indexes it, the
/// positions and values, and the sign of the move the control makes per unit value.
pub struct SignRow {
    pub what: String,
    pub joint: usize,
    pub positions: Vec<f64>,
    pub values: Vec<f64>,
    pub sign: f64,
}

/// A sign test: for each table, the machine at home but for that axis, at the table
/// position where `value` is largest; the comment says what a measurement there must
/// change by when the table is switched on (`correction` of the value, in the axis'
/// unit: the move the control adds).
pub fn sign_test(machine: &Machine, dialect: Dialect, name: &str, header: &str, tables: &[SignRow]) -> String {
    let mut blocks = vec![Block::Comment(
        "measure the tool at each point twice: with the compensation off, then on; the change must be the one named"
            .into(),
    )];
    let feed = 1000.0;
    for SignRow { what, joint, positions, values, sign: correction_sign } in tables {
        let unit = if machine.joints[*joint].kind == crate::machine::JointKind::Prismatic { "mm" } else { "deg" };
        let (i, v) = largest(positions, values, machine.joints[*joint].range);
        if v.abs() < RESOLVED {
            blocks.push(Block::Comment(format!(
                "{what}: the largest value in the travel is {v:+.6} {unit}, below what a measurement resolves: nothing to test"
            )));
            continue;
        }
        let words: Vec<(String, f64)> = machine
            .joints
            .iter()
            .enumerate()
            .map(|(j, jt)| {
                (jt.name.clone(), if j == *joint { positions[i] } else { 0.0_f64.clamp(jt.range.0, jt.range.1) })
            })
            .collect();
        blocks.push(Block::Comment(format!(
            "{what}: table value {v:+.6} {unit} at {} = {:.4}; with the table on, the compensated axis must move by \
             {:+.6} {unit}",
            machine.joints[*joint].name,
            positions[i],
            correction_sign * v
        )));
        blocks.push(Block::Move(words, feed));
        blocks.push(Block::Dwell(3.0));
    }
    crate::nc::program(dialect, name, header, &blocks)
}
