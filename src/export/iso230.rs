//! A machine tool's errors in ISO 230-1's names, from its identified model, through
//! the axis lines (never from raw D-H differences, which parallel axes make
//! ill-conditioned).
//!
//! The chain's transform factors exactly into the joints' motions in the measurement
//! frame: with `T0` the transform at home (every joint at 0) and `D_j(x) = T(x e_j)
//! T0^-1` the motion of joint `j` alone, `T(q) = D_1(q_1) ... D_n(q_n) T0` for every
//! chain whose links each follow one joint. Each motion is then split into the ideal
//! motion along or about the joint's axis line at home, `S_j(x)` (a translation by `x`
//! along the line, or a turn by `x` about it), and what is left, the error motion
//! `E_j(x) = D_j(x) S_j(x)^-1`:
//! - **location errors** (constants): the calibrated axis line against the nominal
//!   one. A linear axis' direction gives two orientation errors (`EB0X`, `EC0X` for
//!   X; the squareness of Y to X is `EC0Y - EC0X`). A rotary axis' line gives two
//!   tilts (`EA0C`, `EB0C` for C) and two offsets where it crosses the plane through
//!   the nominal line's point nearest the tool, perpendicular to it (`EX0C`, `EY0C`).
//!   A rotary axis' zero error cannot be told apart from the location of what it
//!   carries, so it is in the location of the axes after it and of the tool.
//! - **component errors** (functions of the axis' own position): the error motion's
//!   translation (for a linear axis at the tool point at home, for a rotary axis at
//!   its axis point) and its rotation vector, in the frame's x, y, z: `EXX EYX EZX
//!   EAX EBX ECX` for X, `EXC .. ECC` for C. A rigid model has none but a scale; the
//!   terms that are expressions in the joints (a pitch error, a sag) are here.
//! - **the tool** at home: its point against nominal (`P0X P0Y P0Z`, ISG's names) and
//!   its axis (`N0X N0Y N0Z`, the change of the unit vector).
//!
//! Errors are of the tool relative to the measurement frame, actual minus nominal; an
//! axis that carries the workpiece is in the chain like any other, so its motion error
//! is already the tool's relative error. A term that follows two joints at once (a
//! compliance under the weight of several links) does not factor so: [`Iso230::
//! cross_axis_mm`] measures what the factors miss.

use crate::kinematics::{Chain, so3};
use crate::machine::{JointKind, Machine};
use nalgebra::{Matrix3, Matrix4, Vector3};

/// The frame axes' letters: the direction of a linear axis, the axis of a rotary one.
const LINEAR: [char; 3] = ['X', 'Y', 'Z'];
const ROTARY: [char; 3] = ['A', 'B', 'C'];
/// Direction names of the component errors, in the order of [`ComponentTable::values`].
pub const COMPONENTS: [char; 6] = ['X', 'Y', 'Z', 'A', 'B', 'C'];

/// A joint as ISO 230-1 names it.
#[derive(Debug, Clone, PartialEq)]
pub struct IsoAxis {
    pub joint: usize,
    /// The machine's name for the joint (the controller's axis name).
    pub name: String,
    /// X, Y, Z (linear) or A, B, C (rotary): the frame axis it moves along or about.
    pub letter: char,
    pub linear: bool,
    /// +1 when a positive joint value moves along (or turns right-handed about) the
    /// frame axis, -1 when against it.
    pub sense: f64,
}

/// An axis line: its unit direction (in the joint's positive sense) and, for a rotary
/// axis, a point on it (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub direction: Vector3<f64>,
    pub point: Vector3<f64>,
}

/// A location error: a constant, in mm or rad.
#[derive(Debug, Clone, PartialEq)]
pub struct Located {
    pub name: String,
    /// The joint it belongs to (None: the tool).
    pub axis: Option<usize>,
    pub value: f64,
    pub unit: &'static str,
}

/// The six component errors of one axis at its grid positions.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentTable {
    pub axis: IsoAxis,
    /// Joint positions (mm or deg), increasing.
    pub positions: Vec<f64>,
    /// `values[k][i]`: component `COMPONENTS[k]` at `positions[i]`; mm for X, Y, Z,
    /// rad for A, B, C.
    pub values: [Vec<f64>; 6],
}

impl ComponentTable {
    /// The ISO name of component `k`: `E` + direction + the axis' letter.
    pub fn name(&self, k: usize) -> String {
        format!("E{}{}", COMPONENTS[k], self.axis.letter)
    }
}

/// The machine's errors in ISO 230-1's terms.
#[derive(Debug, Clone)]
pub struct Iso230 {
    pub axes: Vec<IsoAxis>,
    /// Nominal and calibrated axis lines at home, per axis.
    pub nominal_lines: Vec<Line>,
    pub lines: Vec<Line>,
    pub location: Vec<Located>,
    pub components: Vec<ComponentTable>,
    /// The tool point at home, nominal and calibrated (mm).
    pub tool_nominal: Vector3<f64>,
    pub tool: Vector3<f64>,
    /// The largest tool-position difference, over a spread of configurations, between
    /// the chain and the product of its axes' motions: what follows two joints at once.
    pub cross_axis_mm: f64,
}

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Name the joints of `machine` after the frame axes their nominal lines follow, or
/// say why ISO 230-1 cannot name them (a robot's joints are not along the frame).
pub fn axes(machine: &Machine) -> Result<Vec<IsoAxis>, String> {
    let nominal = machine.nominal();
    let chain = Chain::new(machine, &nominal);
    let home = Home::new(&chain, machine.joints.len());
    let mut out: Vec<IsoAxis> = Vec::new();
    for (j, joint) in machine.joints.iter().enumerate() {
        let linear = joint.kind == JointKind::Prismatic;
        let line = home.line(j, linear);
        let (i, c) =
            (0..3).map(|i| (i, line.direction[i])).max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).unwrap_or((0, 0.0));
        let letter = if linear { LINEAR[i] } else { ROTARY[i] };
        // 1 deg: a nominal model is drawn square; a joint further off is not an axis
        // of a machine tool's frame
        if c.abs() < 1f64.to_radians().cos() {
            return Err(format!(
                "joint {} moves along ({:.3}, {:.3}, {:.3}), not along a frame axis: ISO 230-1 names the axes \
                 of a machine tool (for a robot, export urdf or ur-calibration)",
                joint.name, line.direction[0], line.direction[1], line.direction[2]
            ));
        }
        if let Some(other) = out.iter().find(|a| a.letter == letter) {
            return Err(format!(
                "joints {} and {} are both the {letter} axis: ISO 230-1 names one axis per direction (for a robot, \
                 export urdf or ur-calibration)",
                machine.joints[other.joint].name, joint.name
            ));
        }
        out.push(IsoAxis { joint: j, name: joint.name.clone(), letter, linear, sense: c.signum() });
    }
    Ok(out)
}

/// The chain at home and the motions of its joints.
struct Home<'a> {
    chain: &'a Chain<'a>,
    n: usize,
    t0_inv: Matrix4<f64>,
    t0: Matrix4<f64>,
}

impl<'a> Home<'a> {
    fn new(chain: &'a Chain<'a>, n: usize) -> Home<'a> {
        let t0 = chain.transform(&vec![0.0; n]);
        let t0_inv = t0.try_inverse().unwrap_or_else(Matrix4::identity);
        Home { chain, n, t0_inv, t0 }
    }

    /// `D_j(x)`: the motion joint `j` alone gives the tool, in the measurement frame.
    fn motion(&self, j: usize, x: f64) -> Matrix4<f64> {
        let mut q = vec![0.0; self.n];
        q[j] = x;
        self.chain.transform(&q) * self.t0_inv
    }

    /// The joint's axis line at home: the twist `dD_j/dx` at 0, by central differences
    /// of steps 0.2 and 0.1 (mm or deg) extrapolated (Richardson): the error is of the
    /// fourth order in the step, and rounding is divided by a step 100 times that of a
    /// plain difference of the same accuracy.
    fn line(&self, j: usize, linear: bool) -> Line {
        let central = |h: f64| (self.motion(j, h) - self.motion(j, -h)) / (2.0 * h);
        let d = (central(0.1) * 4.0 - central(0.2)) / 3.0;
        let w = Vector3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)]) * 0.5;
        let v = Vector3::new(d[(0, 3)], d[(1, 3)], d[(2, 3)]);
        if linear {
            // the velocity of the tool point, which an angular rate at home (a pitch
            // error's slope) adds to
            let tool = self.t0.fixed_view::<3, 1>(0, 3).into_owned();
            return Line { direction: (v + w.cross(&tool)).normalize(), point: tool };
        }
        // v = -w x p for a point p on the axis: the point nearest the origin
        Line { direction: w.normalize(), point: w.cross(&v) / w.norm_squared() }
    }
}

/// The ideal motion along or about `line` by `x` (mm or deg).
fn ideal(line: &Line, linear: bool, x: f64) -> Matrix4<f64> {
    if linear {
        return Matrix4::new_translation(&(line.direction * x));
    }
    let r = so3::exp(&(line.direction * (x * DEG)));
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&(line.point - r * line.point));
    m
}

fn point_of(m: &Matrix4<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    m.fixed_view::<3, 3>(0, 0) * p + m.fixed_view::<3, 1>(0, 3)
}

fn rotation_of(m: &Matrix4<f64>) -> Matrix3<f64> {
    m.fixed_view::<3, 3>(0, 0).into_owned()
}

/// The small rotation that turns `from` into `to` (unit vectors), as a rotation vector.
fn turn(from: &Vector3<f64>, to: &Vector3<f64>) -> Vector3<f64> {
    let c = from.cross(to);
    let s = c.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    c * (s.atan2(from.dot(to)) / s)
}

/// The ISO 230-1 errors of `machine` at `params` against `nominal` (the machine's
/// nominal, or that with the base frame as identified), each axis' component errors at
/// `positions[axis]` (joint units, increasing).
pub fn errors(machine: &Machine, nominal: &[f64], params: &[f64], positions: &[Vec<f64>]) -> Result<Iso230, String> {
    let axes = axes(machine)?;
    let (nchain, cchain) = (Chain::new(machine, nominal), Chain::new(machine, params));
    let n = machine.joints.len();
    let (nh, ch) = (Home::new(&nchain, n), Home::new(&cchain, n));
    let tool_nominal = nh.t0.fixed_view::<3, 1>(0, 3).into_owned();
    let tool = ch.t0.fixed_view::<3, 1>(0, 3).into_owned();
    let mut location = Vec::new();
    let mut components = Vec::new();
    let (mut nominal_lines, mut lines) = (Vec::new(), Vec::new());
    for a in &axes {
        let (ln, lc) = (nh.line(a.joint, a.linear), ch.line(a.joint, a.linear));
        let near = if a.linear { tool_nominal } else { nearest_on(&ln, &tool_nominal) };
        let ln = Line { point: near, ..ln };
        let lc = if a.linear { Line { point: tool, ..lc } } else { Line { point: crossing(&lc, &ln), ..lc } };
        location.extend(located(a, &ln, &lc));
        let at = positions.get(a.joint).cloned().unwrap_or_default();
        components.push(component_table(&ch, a, &lc, at));
        nominal_lines.push(ln);
        lines.push(lc);
    }
    let n_tool = nh.t0.fixed_view::<3, 1>(0, 2).into_owned();
    let c_tool = ch.t0.fixed_view::<3, 1>(0, 2).into_owned();
    for (i, c) in LINEAR.iter().enumerate() {
        location.push(Located { name: format!("P0{c}"), axis: None, value: tool[i] - tool_nominal[i], unit: "mm" });
    }
    for (i, c) in LINEAR.iter().enumerate() {
        location.push(Located { name: format!("N0{c}"), axis: None, value: c_tool[i] - n_tool[i], unit: "1" });
    }
    let cross_axis_mm = cross_axis(machine, &ch);
    Ok(Iso230 { axes, nominal_lines, lines, location, components, tool_nominal, tool, cross_axis_mm })
}

/// The point of `line` nearest `p`.
fn nearest_on(line: &Line, p: &Vector3<f64>) -> Vector3<f64> {
    line.point + line.direction * (p - line.point).dot(&line.direction)
}

/// Where `line` crosses the plane through `reference.point` perpendicular to
/// `reference.direction` (the lines are within a degree: they do cross it).
fn crossing(line: &Line, reference: &Line) -> Vector3<f64> {
    let t = (reference.point - line.point).dot(&reference.direction) / line.direction.dot(&reference.direction);
    line.point + line.direction * t
}

/// The location errors of one axis: orientation about the two other frame axes, and
/// for a rotary axis the offsets along them.
fn located(a: &IsoAxis, nominal: &Line, line: &Line) -> Vec<Located> {
    let i = LINEAR.iter().position(|c| *c == a.letter).or_else(|| ROTARY.iter().position(|c| *c == a.letter));
    let i = i.unwrap_or(0);
    let tilt = turn(&nominal.direction, &line.direction);
    let offset = line.point - nominal.point;
    let mut out = Vec::new();
    for k in (0..3).filter(|k| *k != i) {
        if !a.linear {
            out.push(Located {
                name: format!("E{}0{}", LINEAR[k], a.letter),
                axis: Some(a.joint),
                value: offset[k],
                unit: "mm",
            });
        }
    }
    for k in (0..3).filter(|k| *k != i) {
        out.push(Located {
            name: format!("E{}0{}", ROTARY[k], a.letter),
            axis: Some(a.joint),
            value: tilt[k],
            unit: "rad",
        });
    }
    out
}

/// The component errors of axis `a` at `positions`: the error motion `D S^-1`, its
/// translation at the line's point and its rotation vector.
fn component_table(home: &Home, a: &IsoAxis, line: &Line, positions: Vec<f64>) -> ComponentTable {
    let mut values: [Vec<f64>; 6] = Default::default();
    for &x in &positions {
        let e = home.motion(a.joint, x) * ideal(line, a.linear, x).try_inverse().unwrap_or_else(Matrix4::identity);
        // the error at where the ideal motion put the reference point
        let moved = point_of(&ideal(line, a.linear, x), &line.point);
        let t = point_of(&e, &moved) - moved;
        let r = so3::log(&rotation_of(&e));
        for k in 0..3 {
            values[k].push(t[k]);
            values[k + 3].push(r[k]);
        }
    }
    ComponentTable { axis: a.clone(), positions, values }
}

impl Iso230 {
    /// The tool point at `q` rebuilt from the errors alone: the nominal and calibrated
    /// lines, the component tables interpolated linearly (held at their ends), the
    /// tool at home. Equal to the chain's forward kinematics, for a chain whose links
    /// each follow one joint, to the tables' interpolation error.
    pub fn tool_at(&self, q: &[f64]) -> Vector3<f64> {
        let mut p = self.tool;
        for (k, a) in self.axes.iter().enumerate().rev() {
            let x = q[a.joint];
            let line = &self.lines[k];
            let s = ideal(line, a.linear, x);
            let table = &self.components[k];
            let v: Vec<f64> = (0..6).map(|c| interpolate(&table.positions, &table.values[c], x)).collect();
            let r = so3::exp(&Vector3::new(v[3], v[4], v[5]));
            let pivot = point_of(&s, &line.point);
            p = pivot + r * (point_of(&s, &p) - pivot) + Vector3::new(v[0], v[1], v[2]);
        }
        p
    }

    /// The location error `name` (0 when the machine has no such axis).
    pub fn location(&self, name: &str) -> f64 {
        self.location.iter().find(|l| l.name == name).map_or(0.0, |l| l.value)
    }

    /// Axis `joint`'s table.
    pub fn table(&self, joint: usize) -> Option<&ComponentTable> {
        self.components.iter().find(|t| t.axis.joint == joint)
    }
}

/// Linear interpolation in increasing `xs`, the end values held beyond them (0 for an
/// empty table).
pub fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.len() {
        0 => 0.0,
        1 => ys[0],
        n => {
            if x <= xs[0] {
                return ys[0];
            }
            if x >= xs[n - 1] {
                return ys[n - 1];
            }
            let i = xs.partition_point(|v| *v <= x).clamp(1, n - 1);
            let t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
            ys[i - 1] + t * (ys[i] - ys[i - 1])
        }
    }
}

/// The largest difference between the chain's tool point and the product of its
/// joints' motions over a deterministic spread of configurations (the corners and
/// centre of the strokes and 64 points of a Halton set in them).
fn cross_axis(machine: &Machine, home: &Home) -> f64 {
    let tool = home.t0.fixed_view::<3, 1>(0, 3).into_owned();
    let mut worst: f64 = 0.0;
    for k in 0..64usize {
        let q: Vec<f64> = machine
            .joints
            .iter()
            .enumerate()
            .map(|(j, joint)| {
                let u = halton(k + 1, PRIMES[j % PRIMES.len()]);
                joint.range.0 + u * (joint.range.1 - joint.range.0)
            })
            .collect();
        let mut m = Matrix4::identity();
        for (j, x) in q.iter().enumerate() {
            m *= home.motion(j, *x);
        }
        let direct = home.chain.transform(&q).fixed_view::<3, 1>(0, 3).into_owned();
        worst = worst.max((point_of(&m, &tool) - direct).norm());
    }
    worst
}

const PRIMES: [usize; 10] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29];

fn halton(mut i: usize, b: usize) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}
