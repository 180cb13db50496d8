//! Machine definitions: a TOML file naming the joints, the parameters and the links
//! of a serial chain, so that another machine is a new file and not new code.
//!
//! Every link field is a linear expression of parameters, joint variables and numbers
//! (see [`expr`]); it is resolved here into indices and coefficients, with the unit of
//! each symbol checked against the unit of the field (angles in degrees, lengths in
//! millimetres).

pub mod builtin;
mod definition;
pub mod expr;
pub mod tracker_frame;
pub mod urdf;
pub mod urdf_out;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Unit of a parameter, a joint or a link field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    Mm,
    Deg,
}

impl Unit {
    pub fn as_str(self) -> &'static str {
        match self {
            Unit::Mm => "mm",
            Unit::Deg => "deg",
        }
    }
    fn what(self) -> &'static str {
        match self {
            Unit::Mm => "a length (mm)",
            Unit::Deg => "an angle (deg)",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Prismatic,
    Revolute,
}

impl JointKind {
    pub fn unit(self) -> Unit {
        match self {
            JointKind::Prismatic => Unit::Mm,
            JointKind::Revolute => Unit::Deg,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Full stroke (min, max) in mm or deg.
    pub range: (f64, f64),
    /// Stroke used for calibration poses (default: half the range about zero).
    pub measure: (f64, f64),
}

impl Joint {
    /// `n` (at least 2) evenly spaced positions over the full range, both ends included.
    pub fn spaced(&self, n: usize) -> Vec<f64> {
        let (lo, hi) = self.range;
        let n = n.max(2);
        (0..n).map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64).collect()
    }
}

#[derive(Debug, Clone)]
pub struct Parameter {
    pub name: String,
    pub unit: Unit,
    pub nominal: f64,
    pub identify: bool,
}

/// A resolved field, in the unit of the field: linear in the parameters, any smooth
/// function of the joints:
/// `constant + sum(coef * param) + sum(coef * joint) + sum(f(q) * param) + sum(f(q))`.
#[derive(Debug, Clone, Default)]
pub struct Field {
    pub constant: f64,
    pub params: Vec<(usize, f64)>,
    pub joints: Vec<(usize, f64)>,
    /// Terms whose coefficient is a function of the joints: (parameter, f), or
    /// (None, f) for a function of the joints alone.
    pub smooth: Vec<(Option<usize>, expr::Node)>,
}

impl Field {
    pub fn value(&self, params: &[f64], joints: &[f64]) -> f64 {
        let mut v = self.static_value(params);
        for &(j, c) in &self.joints {
            v += c * joints[j];
        }
        for (p, f) in &self.smooth {
            v += f.eval(joints) * p.map_or(1.0, |p| params[p]);
        }
        v
    }

    /// The value without the joint terms (the part a pose does not change).
    pub fn static_value(&self, params: &[f64]) -> f64 {
        let mut v = self.constant;
        for &(p, c) in &self.params {
            v += c * params[p];
        }
        v
    }

    /// Every joint the field reads, in its affine part or in a function.
    pub fn joints_read(&self) -> Vec<usize> {
        let mut out: Vec<usize> = self.joints.iter().map(|j| j.0).collect();
        for (_, f) in &self.smooth {
            f.joints(&mut out);
        }
        out.sort();
        out.dedup();
        out
    }
}

/// The transform of one link.
#[derive(Debug, Clone)]
pub enum LinkKind {
    /// Standard D-H: `Rot(z,theta) Trans(z,d) Trans(x,a) Rot(x,alpha)`.
    Dh { theta: Field, d: Field, a: Field, alpha: Field },
    /// Hayati-Mirmirani: `Trans(z,d) Rot(x,alpha) Rot(y,beta)`.
    Hm { d: Field, alpha: Field, beta: Field },
    /// Modified D-H (Craig): `Rot(x,alpha) Trans(x,a) Rot(z,theta) Trans(z,d)`.
    Mdh { alpha: Field, a: Field, theta: Field, d: Field },
    /// A fixed 6-DoF transform (a base or a tool):
    /// `Trans(x,y,z) Rot(x,rx) Rot(y,ry) Rot(z,rz)` (intrinsic XYZ).
    Frame { x: Field, y: Field, z: Field, rx: Field, ry: Field, rz: Field },
    /// A URDF joint, one link: its origin `Trans(x,y,z) Rz(yaw) Ry(pitch) Rx(roll)`
    /// (rpy as URDF writes it: roll about the fixed x, then pitch, then yaw), then its
    /// motion: a turn by `q` about the unit `axis` (of the frame after the origin), a
    /// slide by `q` along it, or none.
    Urdf {
        x: Field,
        y: Field,
        z: Field,
        roll: Field,
        pitch: Field,
        yaw: Field,
        q: Field,
        axis: [f64; 3],
        motion: Motion,
    },
}

/// How a `urdf` link moves after its origin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    Fixed,
    Revolute,
    Prismatic,
}

impl LinkKind {
    /// The link type's name in machine files.
    pub fn type_name(&self) -> &'static str {
        match self {
            LinkKind::Dh { .. } => "dh",
            LinkKind::Hm { .. } => "hm",
            LinkKind::Mdh { .. } => "mdh",
            LinkKind::Frame { .. } => "frame",
            LinkKind::Urdf { .. } => "urdf",
        }
    }

    /// Whether field `i` (in the order of [`Link::fields`]) is an angle.
    pub fn is_angle(&self, i: usize) -> bool {
        match self {
            LinkKind::Dh { .. } => i == 0 || i == 3,
            LinkKind::Hm { .. } => i == 1 || i == 2,
            LinkKind::Mdh { .. } => i == 0 || i == 2,
            LinkKind::Frame { .. } => i >= 3,
            LinkKind::Urdf { motion, .. } => (3..6).contains(&i) || (i == 6 && *motion == Motion::Revolute),
        }
    }
}

/// The most fields a link has (a URDF joint's seven).
pub const MAX_FIELDS: usize = 7;

#[derive(Debug, Clone)]
pub struct Link {
    pub name: String,
    pub kind: LinkKind,
}

/// Measurement standard deviations per pose component `[x y z i j k]`
/// (mm, and rad for the unit tool-axis components).
pub type Sigma = [f64; 6];

#[derive(Debug, Clone)]
pub struct Machine {
    pub name: String,
    pub description: String,
    pub source: PathBuf,
    pub joints: Vec<Joint>,
    pub params: Vec<Parameter>,
    pub links: Vec<Link>,
    pub sigma: Sigma,
    /// The definition's text, as read: what a dataset copies and hashes.
    pub text: String,
    /// Which parameters a fit identifies.
    pub identify: Selection,
}

/// A machine file's `identify`: which of its parameters a fit identifies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Selection {
    /// The parameters marked `identify = true`; a set the poses cannot determine is
    /// refused.
    #[default]
    Listed,
    /// Those, less what the identifiability analysis finds the poses cannot determine
    /// (exactly, or with a std above 1 mm or 1 deg), said in a warning.
    Structural,
    /// Those, less what the model cannot separate, and of the rest the smallest nested
    /// model (in pivoted-QR order) whose cross-validated prediction error is within one
    /// standard error of the best.
    Auto,
}

impl Selection {
    /// Whether parameters the poses cannot determine are held instead of refused.
    pub fn holds(self) -> bool {
        self != Selection::Listed
    }
}

/// A machine file that cannot be used. The message names the file, the link or
/// parameter and the field, and says what to change.
#[derive(Debug, thiserror::Error)]
pub enum MachineError {
    #[error("cannot read machine file {path}: {reason}")]
    Io { path: PathBuf, reason: String },
    /// The file is not UTF-8 (the reason names it and says to save it as UTF-8).
    #[error("{reason}")]
    Encoding { reason: String },
    #[error("{path}: not a valid machine definition: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("{path}: link \"{link}\", field `{field}`: {message}")]
    Field { path: PathBuf, link: String, field: String, message: String },
    #[error("{path}: {what}: {message}")]
    Definition { path: PathBuf, what: String, message: String },
    /// A URDF file that cannot be imported; `line` where one element is at fault.
    #[error("{path}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Urdf { path: PathBuf, line: Option<u32>, message: String },
}

impl crate::error::Classified for MachineError {
    fn kind(&self) -> crate::error::Kind {
        use crate::error::Kind;
        match self {
            // a machine file that cannot be read is one the user names wrong
            MachineError::Io { .. } => Kind::Data,
            MachineError::Encoding { .. }
            | MachineError::Syntax { .. }
            | MachineError::Field { .. }
            | MachineError::Definition { .. }
            | MachineError::Urdf { .. } => Kind::Data,
        }
    }
}

/// The farthest a prismatic joint's range may reach (mm): a kilometre.
pub const MAX_STROKE_MM: f64 = 1e6;
/// The farthest a revolute joint's range may reach (deg): a thousand turns.
pub const MAX_TURN_DEG: f64 = 360_000.0;

/// The paper's sigmas, used when a machine file gives none.
pub const DEFAULT_SIGMA: Sigma = [0.03, 0.07, 0.05, 0.0003, 0.0005, 0.0001];

impl Machine {
    /// Read and check a machine file.
    pub fn load(path: &Path) -> Result<Machine, MachineError> {
        let bytes = std::fs::read(path)
            .map_err(|e| MachineError::Io { path: path.to_path_buf(), reason: crate::error::io_reason(&e) })?;
        let text = crate::text::decode(bytes, &path.display().to_string())
            .map_err(|reason| MachineError::Encoding { reason })?;
        Machine::from_toml(&text, path)
    }

    /// Parse a machine definition; `path` is only used in messages.
    pub fn from_toml(text: &str, path: &Path) -> Result<Machine, MachineError> {
        definition::read(text, path)
    }

    /// blake3 of the definition's text: the machine's identity in datasets.
    pub fn hash(&self) -> String {
        blake3::hash(self.text.as_bytes()).to_hex().to_string()
    }

    /// Joints whose trajectories define the base frame: the first two prismatic
    /// joints in chain order (for compound5: Y, then X).
    pub fn line_joints(&self) -> Vec<usize> {
        (0..self.joints.len()).filter(|&j| self.joints[j].kind == JointKind::Prismatic).take(2).collect()
    }

    /// The order of the joint columns in tables: linear axes, then rotary, each by
    /// name (X, Y, Z, A, B), as a CNC lists them.
    pub fn axis_column_order(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.joints.len()).collect();
        idx.sort_by_key(|&j| (self.joints[j].kind == JointKind::Revolute, self.joints[j].name.clone()));
        idx
    }

    pub fn nominal(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.nominal).collect()
    }

    /// Indices (into `params`) of the parameters marked `identify = true`.
    pub fn identified(&self) -> Vec<usize> {
        (0..self.params.len()).filter(|&i| self.params[i].identify).collect()
    }

    pub fn param_index(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Index of the joint that comes first in the chain.
    pub fn first_joint(&self) -> usize {
        0
    }

    /// Parameters that only `frame` links use: a base or tool registration, not the
    /// chain's geometry.
    pub fn frame_parameters(&self) -> Vec<usize> {
        let mut in_frame = vec![false; self.params.len()];
        let mut elsewhere = vec![false; self.params.len()];
        for l in &self.links {
            let frame = matches!(l.kind, LinkKind::Frame { .. });
            for (_, f) in l.fields() {
                let used = f.params.iter().map(|p| p.0).chain(f.smooth.iter().filter_map(|s| s.0));
                for p in used {
                    if frame { in_frame[p] = true } else { elsewhere[p] = true }
                }
            }
        }
        (0..self.params.len()).filter(|&i| in_frame[i] && !elsewhere[i]).collect()
    }

    /// Parameter indices from names, with a message naming the unknown ones.
    pub fn param_indices(&self, names: &[String]) -> Result<Vec<usize>, String> {
        let mut out = Vec::new();
        for n in names {
            match self.param_index(n) {
                Some(i) => out.push(i),
                None => {
                    let known: Vec<&str> = self.params.iter().map(|p| p.name.as_str()).collect();
                    return Err(format!("machine {} has no parameter `{n}` (it has {})", self.name, known.join(", ")));
                }
            }
        }
        Ok(out)
    }

    /// Full parameter vector from the nominal values with some replaced by name,
    /// e.g. from a truth file.
    pub fn values_from(&self, values: &BTreeMap<String, f64>) -> Result<Vec<f64>, String> {
        let mut v = self.nominal();
        for (name, &x) in values {
            let i = self.param_indices(std::slice::from_ref(name))?[0];
            if !x.is_finite() {
                return Err(format!("parameter `{name}` = {x} is not a finite number"));
            }
            v[i] = x;
        }
        Ok(v)
    }
}

impl Link {
    /// The fields of this link with their names, in the order of the transform.
    pub fn fields(&self) -> impl Iterator<Item = (&'static str, &Field)> {
        self.kind.fields()
    }
}

impl LinkKind {
    /// The fields of this link type with their names, in the order of the transform.
    pub fn fields(&self) -> impl Iterator<Item = (&'static str, &Field)> {
        let (all, n): ([(&'static str, &Field); MAX_FIELDS], usize) = match self {
            LinkKind::Dh { theta, d, a, alpha } => (
                [
                    ("theta", theta),
                    ("d", d),
                    ("a", a),
                    ("alpha", alpha),
                    ("alpha", alpha),
                    ("alpha", alpha),
                    ("alpha", alpha),
                ],
                4,
            ),
            LinkKind::Hm { d, alpha, beta } => (
                [
                    ("d", d),
                    ("alpha", alpha),
                    ("beta", beta),
                    ("beta", beta),
                    ("beta", beta),
                    ("beta", beta),
                    ("beta", beta),
                ],
                3,
            ),
            LinkKind::Mdh { alpha, a, theta, d } => {
                ([("alpha", alpha), ("a", a), ("theta", theta), ("d", d), ("d", d), ("d", d), ("d", d)], 4)
            }
            LinkKind::Frame { x, y, z, rx, ry, rz } => {
                ([("x", x), ("y", y), ("z", z), ("rx", rx), ("ry", ry), ("rz", rz), ("rz", rz)], 6)
            }
            LinkKind::Urdf { x, y, z, roll, pitch, yaw, q, .. } => {
                ([("x", x), ("y", y), ("z", z), ("roll", roll), ("pitch", pitch), ("yaw", yaw), ("q", q)], 7)
            }
        };
        all.into_iter().take(n)
    }
}

#[cfg(test)]
mod tests;
