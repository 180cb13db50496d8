//! URDF in: the chain of a robot description from a base link to a tip link, written
//! as a machine file of `urdf` links (one per moving joint, its origin in URDF's own
//! xyz + rpy), with a base frame and a tool point as parameters and, on request, a
//! joint offset per joint and the six placement errors of every joint origin.
//!
//! Only the `<link>` and `<joint>` elements directly under `<robot>` describe the
//! kinematics: `<transmission>` and `<ros2_control>` blocks hold joints of the same
//! names without parent or child, and are skipped. Fixed joints are folded into the
//! next moving joint's origin; those after the last moving joint become one fixed
//! link before the tool.

use super::MachineError;
use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};
use std::path::Path;

/// What the imported machine identifies beyond its base frame and tool point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Errors {
    /// The base frame (6) and the tool frame only (its point, 3, and its rotation, 3,
    /// which positions-only poses leave at nominal): a registration.
    None,
    /// And a zero offset per joint.
    Offsets,
    /// And the six placement errors (x y z roll pitch yaw) of every joint origin.
    Full,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    Fixed,
    Revolute,
    Continuous,
    Prismatic,
}

/// One `<joint>` of the description, in URDF's units (m, rad).
#[derive(Debug, Clone)]
pub struct UrdfJoint {
    pub name: String,
    pub kind: JointType,
    pub parent: String,
    pub child: String,
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
    /// The unit axis (moving joints).
    pub axis: [f64; 3],
    /// `<limit lower upper>`, when both are given.
    pub limits: Option<(f64, f64)>,
    /// The line of the element, for messages.
    pub line: u32,
    /// Why the joint cannot be modelled, should the chain pass through it (a mimic
    /// joint, an axis without direction).
    pub fault: Option<String>,
}

#[derive(Debug, Clone)]
pub struct Robot {
    pub name: String,
    pub joints: Vec<UrdfJoint>,
}

/// Parse a URDF document; `path` names it in messages.
pub fn parse(text: &str, path: &Path) -> Result<Robot, MachineError> {
    let err = |line: Option<u32>, message: String| MachineError::Urdf { path: path.to_path_buf(), line, message };
    let doc = roxmltree::Document::parse(text)
        .map_err(|e| err(Some(e.pos().row), format!("not valid XML ({e}): is this a URDF file?")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(err(
            None,
            format!("the root element is <{}>, not <robot>: not a URDF file", root.tag_name().name()),
        ));
    }
    let mut joints = Vec::new();
    for node in root.children().filter(|n| n.has_tag_name("joint")) {
        let line = doc.text_pos_at(node.range().start).row;
        joints.push(joint(node, line).map_err(|m| err(Some(line), m))?);
    }
    Ok(Robot { name: root.attribute("name").unwrap_or("robot").to_string(), joints })
}

fn joint(node: roxmltree::Node, line: u32) -> Result<UrdfJoint, String> {
    let name = node.attribute("name").ok_or("a <joint> without a name")?.to_string();
    let what = format!("joint \"{name}\"");
    let (kind, mut fault) = match node.attribute("type") {
        Some("fixed") => (JointType::Fixed, None),
        Some("revolute") => (JointType::Revolute, None),
        Some("continuous") => (JointType::Continuous, None),
        Some("prismatic") => (JointType::Prismatic, None),
        // a floating or planar joint elsewhere in the robot (a mobile base's odometry,
        // an object in the scene) is no reason to refuse the chain asked for: only a
        // chain through it is refused
        Some(t) => (
            JointType::Fixed,
            Some(format!(
                "{what}: type \"{t}\" is not a serial joint meta models (fixed, revolute, continuous, prismatic): choose a --base beyond it"
            )),
        ),
        None => return Err(format!("{what}: no type")),
    };
    let child_of = |tag: &str| node.children().find(|n| n.has_tag_name(tag));
    let link_of = |tag: &str| -> Result<String, String> {
        child_of(tag)
            .and_then(|n| n.attribute("link"))
            .map(str::to_string)
            .ok_or_else(|| format!("{what}: no <{tag} link=\"...\"/>"))
    };
    let origin = child_of("origin");
    let triple = |attr: &str, default: [f64; 3]| match origin.and_then(|o| o.attribute(attr)) {
        Some(s) => numbers(s).ok_or_else(|| format!("{what}: <origin {attr}=\"{s}\"> is not three numbers")),
        None => Ok(default),
    };
    let (xyz, rpy) = (triple("xyz", [0.0; 3])?, triple("rpy", [0.0; 3])?);
    let mut axis = [1.0, 0.0, 0.0];
    if kind != JointType::Fixed {
        if let Some(s) = child_of("axis").and_then(|a| a.attribute("xyz")) {
            let a = numbers(s).ok_or_else(|| format!("{what}: <axis xyz=\"{s}\"> is not three numbers"))?;
            let n = Vector3::from(a).norm();
            if n > 1e-12 {
                axis = [a[0] / n, a[1] / n, a[2] / n];
            } else {
                fault = Some(format!("{what}: <axis xyz=\"{s}\"> has no direction: give a non-zero axis"));
            }
        }
        if child_of("mimic").is_some() {
            fault = Some(format!(
                "{what}: a <mimic> joint follows another one; meta needs each joint measured: choose a --tip before it, or make it a fixed joint at its value"
            ));
        }
    }
    let limit = child_of("limit");
    let bound = |a: &str| limit.and_then(|l| l.attribute(a)).map(|s| s.trim().parse::<f64>());
    let limits = match (bound("lower"), bound("upper")) {
        (Some(Ok(lo)), Some(Ok(hi))) if lo.is_finite() && hi.is_finite() => Some((lo, hi)),
        (Some(Err(_)), _) | (_, Some(Err(_))) => return Err(format!("{what}: <limit> lower/upper is not a number")),
        _ => None,
    };
    Ok(UrdfJoint {
        name,
        kind,
        parent: link_of("parent")?,
        child: link_of("child")?,
        xyz,
        rpy,
        axis,
        limits,
        line,
        fault,
    })
}

fn numbers(s: &str) -> Option<[f64; 3]> {
    let v: Vec<f64> =
        s.split_whitespace().map(|t| t.parse::<f64>().ok().filter(|x| x.is_finite())).collect::<Option<_>>()?;
    v.try_into().ok()
}

impl Robot {
    /// The joints from `base` to `tip`, in chain order.
    pub fn chain(&self, base: &str, tip: &str) -> Result<Vec<&UrdfJoint>, String> {
        let links: std::collections::BTreeSet<&str> =
            self.joints.iter().flat_map(|j| [j.parent.as_str(), j.child.as_str()]).collect();
        for (role, l) in [("--base", base), ("--tip", tip)] {
            if !links.contains(l) {
                let known: Vec<&str> = links.iter().copied().collect();
                return Err(format!("{role} {l}: no such link in the robot (links: {})", known.join(" ")));
            }
        }
        let mut out = Vec::new();
        let mut at = tip;
        while at != base {
            let parents: Vec<&UrdfJoint> = self.joints.iter().filter(|j| j.child == at).collect();
            match parents.as_slice() {
                [] => {
                    return Err(format!(
                        "link {base} is not an ancestor of {tip}: {at} has no parent joint; give --base a link on the way from the root to {tip}"
                    ));
                }
                [j] => out.push(*j),
                _ => return Err(format!("link {at} is the child of {} joints; a URDF is a tree", parents.len())),
            }
            at = out.last().map(|j| j.parent.as_str()).unwrap_or(base);
            if out.len() > self.joints.len() {
                return Err(format!("the joints above {tip} form a loop"));
            }
        }
        out.reverse();
        if let Some(j) = out.iter().find(|j| j.fault.is_some()) {
            return Err(format!("line {}: {}", j.line, j.fault.clone().unwrap_or_default()));
        }
        if !out.iter().any(|j| j.kind != JointType::Fixed) {
            return Err(format!("no joint moves between {base} and {tip}: choose a tip beyond a moving joint"));
        }
        Ok(out)
    }
}

/// An origin's transform `Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll)` (m, rad).
fn origin(xyz: [f64; 3], rpy: [f64; 3]) -> Matrix4<f64> {
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), rpy[2])
        * Rotation3::from_axis_angle(&Vector3::y_axis(), rpy[1])
        * Rotation3::from_axis_angle(&Vector3::x_axis(), rpy[0]);
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(r.matrix());
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&Vector3::from(xyz));
    m
}

/// The xyz and rpy of a transform, as URDF writes them (the inverse of [`origin`]).
fn xyz_rpy(m: &Matrix4<f64>) -> ([f64; 3], [f64; 3]) {
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    ([m[(0, 3)], m[(1, 3)], m[(2, 3)]], super::urdf_out::rpy(&r))
}

/// One link of the machine: a moving joint with the fixed ones before it folded in, or
/// the fixed joints after the last moving one.
struct Step<'a> {
    joint: Option<&'a UrdfJoint>,
    names: Vec<&'a str>,
    xyz: [f64; 3],
    rpy: [f64; 3],
}

fn steps<'a>(chain: &[&'a UrdfJoint]) -> Vec<Step<'a>> {
    let mut out = Vec::new();
    let mut pending: Option<(Matrix4<f64>, Vec<&str>)> = None;
    for j in chain {
        let own = origin(j.xyz, j.rpy);
        let (m, mut names) = match pending.take() {
            Some((p, names)) => (p * own, names),
            None => (own, Vec::new()),
        };
        names.push(&j.name);
        if j.kind == JointType::Fixed {
            pending = Some((m, names));
            continue;
        }
        // keep the file's numbers where nothing was folded in
        let (xyz, rpy) = if names.len() == 1 { (j.xyz, j.rpy) } else { xyz_rpy(&m) };
        out.push(Step { joint: Some(j), names, xyz, rpy });
    }
    if let Some((m, names)) = pending {
        let (xyz, rpy) = xyz_rpy(&m);
        out.push(Step { joint: None, names, xyz, rpy });
    }
    out
}

/// A number as the machine file writes it: the shortest decimal within 1e-14 of it
/// relative, so that a metre converted to millimetres reads 89.76, not 89.76000000000001.
fn num(v: f64) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    for digits in 0..=17 {
        let s = format!("{v:.digits$}");
        if let Ok(back) = s.parse::<f64>()
            && (back - v).abs() <= 1e-14 * v.abs().max(1e-300)
        {
            return s;
        }
    }
    format!("{v}")
}

/// A name usable as a machine-file symbol: letters, digits and `_`.
fn symbol(name: &str) -> String {
    let mut s: String = name.chars().map(|c| if c.is_alphanumeric() { c } else { '_' }).collect();
    if !s.starts_with(|c: char| c.is_alphabetic() || c == '_') {
        s.insert(0, 'j');
    }
    s
}

/// The machine file of the chain `base` -> `tip` of `robot`.
pub fn machine_text(robot: &Robot, base: &str, tip: &str, errors: Errors, source: &str) -> Result<String, String> {
    let chain = robot.chain(base, tip)?;
    let steps = steps(&chain);
    let mut used = std::collections::BTreeSet::new();
    let mut out = String::new();
    let moving: Vec<&Step> = steps.iter().filter(|s| s.joint.is_some()).collect();
    out += &header(robot, base, tip, errors, source, moving.len());
    let mut params = String::new();
    let mut links = String::new();
    let mut joints = String::new();
    frame_params(&mut params, "base", "the measurement frame to the robot's base link");
    links += &frame_link("base", base);
    for step in &steps {
        let stem = match step.joint {
            Some(j) => symbol(j.name.strip_suffix("_joint").unwrap_or(&j.name)),
            None => symbol(&format!("{tip}_fixed")),
        };
        if !used.insert(stem.clone()) {
            return Err(format!("two joints make the same parameter name {stem}: rename one in the URDF"));
        }
        if let Some(j) = step.joint {
            joints += &joint_entry(j)?;
        }
        links += &urdf_link(step, &stem, errors, &mut params);
    }
    frame_params(&mut params, "tool", "the tip link to the measured point (the rotation: a 6-DoF probe's)");
    links += &frame_link("tool", tip);
    out += &joints;
    out += &params;
    out += &links;
    out += SIGMA;
    Ok(out)
}

/// A robot's sigmas are the same along every axis (the paper's per-axis ones are a
/// machine tool's): the defaults' means, 0.05 mm and 0.3 mrad. A fit is the same for
/// any common factor of them (only their ratio weighs positions against orientations).
const SIGMA: &str = "# the measurement's standard deviations: x y z (mm), i j k (rad, of a measured\n\
# orientation); only their ratio matters to the fit and the model chosen\n\
[sigma]\nx = 0.05\ny = 0.05\nz = 0.05\ni = 0.0003\nj = 0.0003\nk = 0.0003\n";

fn header(robot: &Robot, base: &str, tip: &str, errors: Errors, source: &str, n: usize) -> String {
    let what = match errors {
        Errors::None => "the base frame and the tool point",
        Errors::Offsets => "the base frame, the tool point and a joint offset per joint",
        Errors::Full => "the base frame, the tool point, joint offsets and the placement errors of every joint origin",
    };
    format!(
        "# Imported from the URDF {source} (robot \"{}\"), chain {base} -> {tip}: {n} moving joints.\n\
         # Written by `meta machines import`: each `urdf` link is one URDF joint, its origin in\n\
         # URDF's xyz (here mm) and rpy (here deg, R = Rz(yaw) Ry(pitch) Rx(roll)), then its\n\
         # motion about or along its axis. Fixed joints are folded into the next origin.\n\
         # Parameters: {what}.\n\n\
         [machine]\nname = \"{}\"\ndescription = \"{} ({base} -> {tip}), imported from URDF\"\n\
         # the model chosen by its cross-validated prediction error\nidentify = \"auto\"\n\n",
        robot.name,
        symbol(&robot.name),
        robot.name
    )
}

fn joint_entry(j: &UrdfJoint) -> Result<String, String> {
    let (kind, scale) = match j.kind {
        JointType::Prismatic => ("prismatic", 1000.0),
        _ => ("revolute", 180.0 / std::f64::consts::PI),
    };
    let range = match (j.kind, j.limits) {
        (JointType::Continuous, _) => (-360.0, 360.0),
        (_, Some((lo, hi))) if lo < hi => (lo * scale, hi * scale),
        (_, Some((lo, hi))) => {
            return Err(format!(
                "joint {} (line {}): <limit lower=\"{lo}\" upper=\"{hi}\">: lower must be below upper",
                j.name, j.line
            ));
        }
        (_, None) => {
            return Err(format!("joint {} (line {}): a {kind} joint needs <limit lower upper>", j.name, j.line));
        }
    };
    Ok(format!(
        "[[joint]]\nname = \"{}\"\nkind = \"{kind}\"\nrange = [{}, {}]\nmeasure = [{}, {}]\n\n",
        symbol(&j.name),
        num(range.0),
        num(range.1),
        num(range.0),
        num(range.1)
    ))
}

fn frame_params(out: &mut String, stem: &str, what: &str) {
    *out += &format!("# {stem}: {what}\n");
    for (p, unit) in [("x", "mm"), ("y", "mm"), ("z", "mm"), ("rx", "deg"), ("ry", "deg"), ("rz", "deg")] {
        *out += &param(&format!("{stem}_{p}"), unit);
    }
}

fn param(name: &str, unit: &str) -> String {
    format!("[[parameter]]\nname = \"{name}\"\nunit = \"{unit}\"\nnominal = 0.0\nidentify = true\n\n")
}

fn frame_link(stem: &str, at: &str) -> String {
    let mut s = format!("[[link]]\nname = \"{stem}\"\ntype = \"frame\"\n# at {at}\n");
    for p in ["x", "y", "z", "rx", "ry", "rz"] {
        s += &format!("{p} = \"{stem}_{p}\"\n");
    }
    s + "\n"
}

fn urdf_link(step: &Step, stem: &str, errors: Errors, params: &mut String) -> String {
    let mut s = format!("[[link]]\nname = \"{stem}\"\ntype = \"urdf\"\n");
    if step.names.len() > 1 {
        s += &format!("# the origins of {} folded into one\n", step.names.join(", "));
    }
    let placement = errors == Errors::Full && step.joint.is_some();
    let values = [
        ("x", step.xyz[0] * 1000.0, "dx", "mm"),
        ("y", step.xyz[1] * 1000.0, "dy", "mm"),
        ("z", step.xyz[2] * 1000.0, "dz", "mm"),
        ("roll", step.rpy[0].to_degrees(), "droll", "deg"),
        ("pitch", step.rpy[1].to_degrees(), "dpitch", "deg"),
        ("yaw", step.rpy[2].to_degrees(), "dyaw", "deg"),
    ];
    for (field, v, err, unit) in values {
        if placement {
            let p = format!("{stem}_{err}");
            *params += &param(&p, unit);
            s += &format!("{field} = \"{} + {p}\"\n", num(v));
        } else {
            s += &format!("{field} = \"{}\"\n", num(v));
        }
    }
    match step.joint {
        None => s += "motion = \"fixed\"\n",
        Some(j) => {
            let motion = if j.kind == JointType::Prismatic { "prismatic" } else { "revolute" };
            s += &format!(
                "motion = \"{motion}\"\naxis = [{}, {}, {}]\n",
                num(j.axis[0]),
                num(j.axis[1]),
                num(j.axis[2])
            );
            if errors == Errors::None {
                s += &format!("q = \"{}\"\n", symbol(&j.name));
            } else {
                let p = format!("{stem}_offset");
                *params += &param(&p, if j.kind == JointType::Prismatic { "mm" } else { "deg" });
                s += &format!("q = \"{} + {p}\"\n", symbol(&j.name));
            }
        }
    }
    s + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_origin_and_its_xyz_rpy_are_inverse() {
        for rpy in [
            [0.3, -1.2, 2.5],
            [std::f64::consts::FRAC_PI_2, 0.0, -std::f64::consts::FRAC_PI_2],
            [-2.0679, -0.0, -1.91989],
            [0.1, 1.4, -3.0],
        ] {
            let m = origin([0.1, -0.2, 0.3], rpy);
            let (xyz, back) = xyz_rpy(&m);
            let again = origin(xyz, back);
            assert!((m - again).abs().max() < 1e-14, "{rpy:?} -> {back:?}");
        }
    }

    #[test]
    fn numbers_are_written_short_and_exact() {
        assert_eq!(num(0.08976 * 1000.0), "89.76");
        assert_eq!(num(-0.0), "0");
        let v = 1.2345678f64.to_degrees();
        assert!((num(v).parse::<f64>().unwrap() - v).abs() <= 1e-14 * v);
    }
}
