//! URDF out: a machine with its parameter values as a URDF robot, for ROS. Every link
//! type is a product of elementary moves (a D-H link `Rz(theta) Tz(d) Tx(a) Rx(alpha)`,
//! a URDF joint its origin `T(xyz) Rz(yaw) Ry(pitch) Rx(roll)` and its motion, ...).
//! Walking them in order, the fixed ones are gathered into one transform, and a move a
//! joint drives ends it: that transform, the move's own constant part included, is the
//! joint's origin, the move's axis its axis. What a URDF cannot say is refused with
//! its reason: a joint that drives two moves, a scale on a joint (URDF has none), a
//! joint-dependent term (compliance, a sag).
//!
//! The links are named after the machine's links (`measurement` is the frame the
//! poses were measured in), the joints after the machine's joints, and a last fixed
//! joint carries the tool point. Lengths in m, angles in rad; `xyz` and `rpy` are
//! written to the last bit, so the robot's forward kinematics is the machine's.

use super::{JointKind, LinkKind, Machine, Motion};
use nalgebra::{Matrix3, Matrix4, Rotation3, Unit, Vector3};

/// One elementary move of a link: about or along a unit axis, by a field.
#[derive(Clone, Copy)]
enum Move {
    Turn([f64; 3]),
    Slide([f64; 3]),
}

const X: [f64; 3] = [1.0, 0.0, 0.0];
const Y: [f64; 3] = [0.0, 1.0, 0.0];
const Z: [f64; 3] = [0.0, 0.0, 1.0];

/// The moves of a link type with the index of the field each is by, in the order of
/// the transform.
fn moves(kind: &LinkKind) -> Vec<(Move, usize)> {
    use Move::{Slide, Turn};
    match kind {
        LinkKind::Dh { .. } => vec![(Turn(Z), 0), (Slide(Z), 1), (Slide(X), 2), (Turn(X), 3)],
        LinkKind::Hm { .. } => vec![(Slide(Z), 0), (Turn(X), 1), (Turn(Y), 2)],
        LinkKind::Mdh { .. } => vec![(Turn(X), 0), (Slide(X), 1), (Turn(Z), 2), (Slide(Z), 3)],
        LinkKind::Frame { .. } => {
            vec![(Slide(X), 0), (Slide(Y), 1), (Slide(Z), 2), (Turn(X), 3), (Turn(Y), 4), (Turn(Z), 5)]
        }
        LinkKind::Urdf { axis, motion, .. } => {
            let mut v = vec![(Slide(X), 0), (Slide(Y), 1), (Slide(Z), 2), (Turn(Z), 5), (Turn(Y), 4), (Turn(X), 3)];
            match motion {
                Motion::Revolute => v.push((Turn(*axis), 6)),
                Motion::Prismatic => v.push((Slide(*axis), 6)),
                Motion::Fixed => {}
            }
            v
        }
    }
}

/// The homogeneous transform of a move by `value` (mm, or rad).
fn transform(m: Move, value: f64) -> Matrix4<f64> {
    match m {
        Move::Turn(a) => Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(a)), value).to_homogeneous(),
        Move::Slide(a) => Matrix4::new_translation(&(Vector3::from(a) * value)),
    }
}

/// A joint of the URDF: its origin (from the parent link's frame), its motion.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJointOut {
    pub name: String,
    pub parent: String,
    pub child: String,
    /// The origin, lengths in mm.
    pub origin: Matrix4<f64>,
    /// None for a fixed joint; else the machine joint, prismatic or not, and the axis.
    pub motion: Option<(usize, bool, [f64; 3])>,
}

/// The chain of `machine` at the parameter values `params` as URDF joints, or why a
/// URDF cannot express it.
pub fn joints(machine: &Machine, params: &[f64]) -> Result<Vec<UrdfJointOut>, String> {
    let mut out = Vec::new();
    let mut carry = Matrix4::identity();
    let mut parent = "measurement".to_string();
    let mut driven = vec![false; machine.joints.len()];
    for link in &machine.links {
        let fields: Vec<&super::Field> = link.fields().map(|(_, f)| f).collect();
        for (mv, fi) in moves(&link.kind) {
            let field = fields[fi];
            let angle = link.kind.is_angle(fi);
            let unit = if angle { std::f64::consts::PI / 180.0 } else { 1.0 };
            if !field.smooth.is_empty() {
                return Err(format!(
                    "link {}: a term that is a function of the joints (compliance, a sag) has no URDF equivalent: export a machine without it",
                    link.name
                ));
            }
            carry *= transform(mv, field.static_value(params) * unit);
            let Some(&(j, c)) = field.joints.first() else { continue };
            if field.joints.len() > 1 || driven[j] {
                return Err(format!(
                    "link {}: joint {} drives more than one move (or two joints one): a URDF joint is one turn or slide",
                    link.name, machine.joints[j].name
                ));
            }
            driven[j] = true;
            let prismatic = machine.joints[j].kind == JointKind::Prismatic;
            if prismatic == matches!(mv, Move::Turn(_)) {
                return Err(format!(
                    "link {}: joint {} ({}) drives a {}: URDF cannot say that",
                    link.name,
                    machine.joints[j].name,
                    if prismatic { "linear" } else { "rotary" },
                    if prismatic { "turn" } else { "slide" }
                ));
            }
            if (c.abs() - 1.0).abs() > 1e-12 {
                return Err(format!(
                    "link {}: joint {} enters with the factor {c}: URDF has no joint scale (calibrate it in the drive, or write the machine with a factor 1)",
                    link.name, machine.joints[j].name
                ));
            }
            let axis = match mv {
                Move::Turn(a) | Move::Slide(a) => {
                    let a = Vector3::from(a).normalize() * c.signum();
                    [a.x, a.y, a.z]
                }
            };
            out.push(UrdfJointOut {
                name: machine.joints[j].name.clone(),
                parent: std::mem::replace(&mut parent, link.name.clone()),
                child: link.name.clone(),
                origin: carry,
                motion: Some((j, prismatic, axis)),
            });
            carry = Matrix4::identity();
        }
        if matches!(link.kind, LinkKind::Frame { .. }) || std::ptr::eq(link, machine.links.last().unwrap()) {
            // a base or a tool: a fixed joint of its own, so that the robot's links stay
            // where its maker put them
            if carry != Matrix4::identity() || out.is_empty() {
                let child = if out.last().is_some_and(|j| j.child == link.name) {
                    format!("{}_end", link.name)
                } else {
                    link.name.clone()
                };
                out.push(UrdfJointOut {
                    name: format!("{child}_fixed"),
                    parent: std::mem::replace(&mut parent, child.clone()),
                    child,
                    origin: carry,
                    motion: None,
                });
            }
            carry = Matrix4::identity();
        }
    }
    let mut names = std::collections::BTreeSet::from(["measurement".to_string()]);
    for j in &out {
        if !names.insert(j.child.clone()) {
            return Err(format!("two URDF links would be named {}: rename a link of the machine", j.child));
        }
    }
    if let Some(j) = driven.iter().position(|d| !d) {
        return Err(format!("joint {} moves nothing in the chain: URDF would lose it", machine.joints[j].name));
    }
    Ok(out)
}

/// URDF's rpy of a rotation: R = Rz(yaw) Ry(pitch) Rx(roll), to rounding everywhere,
/// the gimbal lock (pitch at +-90 deg) included. Roll comes from R's last row; near
/// the lock it is poorly determined, but then only roll - yaw (or + yaw) matters to R,
/// so yaw and pitch are read from R Rx(-roll) = Rz(yaw) Ry(pitch), whose columns of
/// unit size carry them whole: whatever roll's rounding, the three give R back.
pub fn rpy(r: &Matrix3<f64>) -> [f64; 3] {
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let m = r * Rotation3::from_axis_angle(&Vector3::x_axis(), -roll).matrix();
    let yaw = (-m[(0, 1)]).atan2(m[(1, 1)]);
    let pitch = (-m[(2, 0)]).atan2(m[(2, 2)]);
    [roll, pitch, yaw]
}

/// The URDF text of `machine` at `params`, `header` a comment put first.
pub fn text(machine: &Machine, params: &[f64], header: &str) -> Result<String, String> {
    let joints = joints(machine, params)?;
    let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;");
    let mut s = String::from("<?xml version=\"1.0\"?>\n");
    s += &format!("<!--\n{}\n-->\n", header.replace("--", "- -"));
    s += &format!("<robot name=\"{}\">\n  <link name=\"measurement\"/>\n", esc(&machine.name));
    for j in &joints {
        let o = &j.origin;
        // + 0.0: a negative zero is written 0
        let xyz = [o[(0, 3)] / 1000.0 + 0.0, o[(1, 3)] / 1000.0 + 0.0, o[(2, 3)] / 1000.0 + 0.0];
        let r = rpy(&o.fixed_view::<3, 3>(0, 0).into_owned()).map(|v| v + 0.0);
        let kind = match j.motion {
            None => "fixed",
            Some((_, true, _)) => "prismatic",
            Some((_, false, _)) => "revolute",
        };
        s += &format!("  <link name=\"{}\"/>\n", esc(&j.child));
        s += &format!("  <joint name=\"{}\" type=\"{kind}\">\n", esc(&j.name));
        s += &format!("    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n", esc(&j.parent), esc(&j.child));
        s += &format!("    <origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>\n", xyz[0], xyz[1], xyz[2], r[0], r[1], r[2]);
        if let Some((q, prismatic, axis)) = j.motion {
            let scale = if prismatic { 1e-3 } else { std::f64::consts::PI / 180.0 };
            let (lo, hi) = machine.joints[q].range;
            s += &format!("    <axis xyz=\"{} {} {}\"/>\n", axis[0], axis[1], axis[2]);
            // meta knows the strokes, not the drives: effort and velocity are 0 here
            s += &format!(
                "    <limit lower=\"{}\" upper=\"{}\" effort=\"0\" velocity=\"0\"/>\n",
                lo * scale,
                hi * scale
            );
        }
        s += "  </joint>\n";
    }
    s += "</robot>\n";
    Ok(s)
}
