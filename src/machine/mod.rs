//! Machine definitions: a TOML file naming the joints, the parameters and the links
//! of a serial chain, so that another machine is a new file and not new code.
//!
//! Every link field is a linear expression of parameters, joint variables and numbers
//! (see [`expr`]); it is resolved here into indices and coefficients, with the unit of
//! each symbol checked against the unit of the field (angles in degrees, lengths in
//! millimetres).

pub mod builtin;
pub mod expr;
pub mod tracker_frame;

use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};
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
}

impl LinkKind {
    /// The link type's name in machine files.
    pub fn type_name(&self) -> &'static str {
        match self {
            LinkKind::Dh { .. } => "dh",
            LinkKind::Hm { .. } => "hm",
            LinkKind::Mdh { .. } => "mdh",
            LinkKind::Frame { .. } => "frame",
        }
    }

    /// Whether field `i` (in the order of [`Link::fields`]) is an angle.
    pub fn is_angle(&self, i: usize) -> bool {
        match self {
            LinkKind::Dh { .. } => i == 0 || i == 3,
            LinkKind::Hm { .. } => i == 1 || i == 2,
            LinkKind::Mdh { .. } => i == 0 || i == 2,
            LinkKind::Frame { .. } => i >= 3,
        }
    }
}

/// The most fields a link has (a frame's six).
pub const MAX_FIELDS: usize = 6;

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
    /// `identify = "auto"`: fix what the poses cannot determine (and say so) instead
    /// of refusing.
    pub auto_identify: bool,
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
}

// ---- the TOML schema -------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    machine: RawHeader,
    #[serde(default)]
    joint: Vec<RawJoint>,
    #[serde(default)]
    parameter: Vec<RawParameter>,
    #[serde(default)]
    link: Vec<RawLink>,
    sigma: Option<RawSigma>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeader {
    name: String,
    #[serde(default)]
    description: String,
    /// "listed" (default): the parameters marked `identify = true`; "auto": those,
    /// less what the identifiability analysis finds the poses cannot determine.
    identify: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    name: String,
    kind: String,
    range: [f64; 2],
    measure: Option<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParameter {
    name: String,
    unit: String,
    nominal: f64,
    #[serde(default)]
    identify: bool,
}

// Link fields are optional here so that a missing one is reported with the link's
// name instead of serde's bare "missing field".
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLink {
    name: Option<String>,
    #[serde(rename = "type")]
    kind: Option<String>,
    theta: Option<String>,
    d: Option<String>,
    a: Option<String>,
    alpha: Option<String>,
    beta: Option<String>,
    x: Option<String>,
    y: Option<String>,
    z: Option<String>,
    rx: Option<String>,
    ry: Option<String>,
    rz: Option<String>,
}

impl RawLink {
    /// The fields given, by name.
    fn given(&self) -> impl Iterator<Item = &'static str> + '_ {
        [
            ("theta", &self.theta),
            ("d", &self.d),
            ("a", &self.a),
            ("alpha", &self.alpha),
            ("beta", &self.beta),
            ("x", &self.x),
            ("y", &self.y),
            ("z", &self.z),
            ("rx", &self.rx),
            ("ry", &self.ry),
            ("rz", &self.rz),
        ]
        .into_iter()
        .filter(|(_, v)| v.is_some())
        .map(|(n, _)| n)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSigma {
    x: f64,
    y: f64,
    z: f64,
    i: f64,
    j: f64,
    k: f64,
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
        let p = path.to_path_buf();
        let raw: RawFile =
            toml::from_str(text).map_err(|e| MachineError::Syntax { path: p.clone(), message: e.to_string() })?;
        let def = |what: String, message: String| MachineError::Definition { path: p.clone(), what, message };

        let mut symbols: HashMap<String, Symbol> = HashMap::new();
        let mut joints = Vec::new();
        for (idx, j) in raw.joint.iter().enumerate() {
            let what = format!("joint \"{}\"", j.name);
            let kind = match j.kind.as_str() {
                "prismatic" => JointKind::Prismatic,
                "revolute" => JointKind::Revolute,
                other => {
                    return Err(def(
                        what,
                        format!("kind `{other}` is unknown: use \"prismatic\" (mm) or \"revolute\" (deg)"),
                    ));
                }
            };
            let range = (j.range[0], j.range[1]);
            if !(range.0.is_finite() && range.1.is_finite() && range.0 < range.1) {
                return Err(def(what, "range must be [min, max] with min < max".into()));
            }
            // a stroke of a kilometre, or of a thousand turns, is a typo, and poses drawn
            // in it overflow the kinematics
            let most = match kind {
                JointKind::Prismatic => MAX_STROKE_MM,
                JointKind::Revolute => MAX_TURN_DEG,
            };
            if range.0.abs() > most || range.1.abs() > most {
                return Err(def(
                    what,
                    format!(
                        "range [{}, {}] {} reaches beyond {most} {}: give the axis' real travel",
                        range.0,
                        range.1,
                        kind.unit().as_str(),
                        kind.unit().as_str()
                    ),
                ));
            }
            let measure = match j.measure {
                Some(m) => (m[0], m[1]),
                None => default_measure(range),
            };
            if !(measure.0 <= measure.1 && measure.0 >= range.0 && measure.1 <= range.1) {
                return Err(def(what, "measure must be a [min, max] inside range".into()));
            }
            if symbols.insert(j.name.clone(), Symbol::Joint(idx, kind.unit())).is_some() {
                return Err(def(what, "the name is defined twice".into()));
            }
            joints.push(Joint { name: j.name.clone(), kind, range, measure });
        }
        if joints.is_empty() {
            return Err(def("[[joint]]".into(), "a machine needs at least one joint".into()));
        }

        let mut params = Vec::new();
        for (idx, q) in raw.parameter.iter().enumerate() {
            let what = format!("parameter \"{}\"", q.name);
            let unit = parse_unit(&q.unit)
                .ok_or_else(|| def(what.clone(), format!("unit `{}` is unknown: use \"mm\" or \"deg\"", q.unit)))?;
            if !q.nominal.is_finite() {
                return Err(def(what, "nominal must be a finite number".into()));
            }
            if !is_identifier(&q.name) {
                return Err(def(what, "a name must be a letter followed by letters, digits or _".into()));
            }
            if symbols.insert(q.name.clone(), Symbol::Param(idx, unit)).is_some() {
                return Err(def(what, "the name is already used by a joint or another parameter".into()));
            }
            params.push(Parameter { name: q.name.clone(), unit, nominal: q.nominal, identify: q.identify });
        }

        let mut links = Vec::new();
        let mut joint_use: Vec<Option<String>> = vec![None; joints.len()];
        for (idx, l) in raw.link.iter().enumerate() {
            let name = l.name.clone().unwrap_or_else(|| format!("#{}", idx + 1));
            let ctx = FieldCtx { path: &p, link: &name, symbols: &symbols, params: &params, joints: &joints };
            let kind = match l.kind.as_deref() {
                Some(t @ ("dh" | "hm" | "mdh" | "frame")) => {
                    let (fields, form): (&[&str], &str) = match t {
                        "dh" => (&["theta", "d", "a", "alpha"], "Rot(z,theta) Trans(z,d) Trans(x,a) Rot(x,alpha)"),
                        "hm" => (&["d", "alpha", "beta"], "Trans(z,d) Rot(x,alpha) Rot(y,beta)"),
                        "mdh" => (&["alpha", "a", "theta", "d"], "Rot(x,alpha) Trans(x,a) Rot(z,theta) Trans(z,d)"),
                        _ => (&["x", "y", "z", "rx", "ry", "rz"], "Trans(x,y,z) Rot(x,rx) Rot(y,ry) Rot(z,rz)"),
                    };
                    if let Some(extra) = l.given().find(|f| !fields.contains(f)) {
                        return Err(ctx.err(
                            extra,
                            format!("a `{t}` link is {form}: it has only the fields {}", fields.join(", ")),
                        ));
                    }
                    let unit = |f: &str| {
                        if matches!(f, "theta" | "alpha" | "beta" | "rx" | "ry" | "rz") { Unit::Deg } else { Unit::Mm }
                    };
                    let src = |f: &str| match f {
                        "theta" => &l.theta,
                        "d" => &l.d,
                        "a" => &l.a,
                        "alpha" => &l.alpha,
                        "beta" => &l.beta,
                        "x" => &l.x,
                        "y" => &l.y,
                        "z" => &l.z,
                        "rx" => &l.rx,
                        "ry" => &l.ry,
                        _ => &l.rz,
                    };
                    let mut v = Vec::with_capacity(fields.len());
                    for f in fields {
                        v.push(ctx.field(f, src(f), unit(f))?);
                    }
                    let mut v = v.into_iter();
                    let mut next = || v.next().unwrap_or_default();
                    match t {
                        "dh" => LinkKind::Dh { theta: next(), d: next(), a: next(), alpha: next() },
                        "hm" => LinkKind::Hm { d: next(), alpha: next(), beta: next() },
                        "mdh" => LinkKind::Mdh { alpha: next(), a: next(), theta: next(), d: next() },
                        _ => LinkKind::Frame { x: next(), y: next(), z: next(), rx: next(), ry: next(), rz: next() },
                    }
                }
                Some(other) => {
                    return Err(
                        ctx.err("type", format!("`{other}` is unknown: use \"dh\", \"mdh\", \"hm\" or \"frame\""))
                    );
                }
                None => return Err(ctx.err("type", "missing: add type = \"dh\", \"mdh\", \"hm\" or \"frame\"".into())),
            };
            let link = Link { name: name.clone(), kind };
            for (field, f) in link.fields() {
                for &(j, _) in &f.joints {
                    if let Some(prev) = &joint_use[j] {
                        return Err(ctx.err(
                            field,
                            format!(
                                "joint {} is used twice (already in link \"{prev}\"): each joint drives exactly one field",
                                joints[j].name
                            ),
                        ));
                    }
                    joint_use[j] = Some(name.clone());
                }
            }
            links.push(link);
        }
        if links.is_empty() {
            return Err(def("[[link]]".into(), "a machine needs at least one link".into()));
        }
        // Joints are listed in chain order: check it against the order the links use them.
        let mut order: Vec<(usize, usize)> = Vec::new(); // (link index, joint index)
        for (j, used) in joint_use.iter().enumerate() {
            match used {
                None => {
                    return Err(def(
                        format!("joint \"{}\"", joints[j].name),
                        "no link uses it: reference it in one link field or remove it".into(),
                    ));
                }
                Some(link) => {
                    let li = links.iter().position(|l| &l.name == link).unwrap_or(usize::MAX);
                    order.push((li, j));
                }
            }
        }
        let mut by_chain = order.clone();
        by_chain.sort();
        if by_chain != order {
            let names: Vec<&str> = by_chain.iter().map(|&(_, j)| joints[j].name.as_str()).collect();
            return Err(def(
                "[[joint]]".into(),
                format!("joints must be listed in chain order; the links use them as {}", names.join(", ")),
            ));
        }

        let sigma = match raw.sigma {
            Some(s) => [s.x, s.y, s.z, s.i, s.j, s.k],
            None => DEFAULT_SIGMA,
        };
        if sigma.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(def("[sigma]".into(), "every sigma must be a positive number".into()));
        }

        let auto_identify = match raw.machine.identify.as_deref() {
            None | Some("listed") => false,
            Some("auto") => true,
            Some(other) => {
                return Err(def(
                    "[machine]".into(),
                    format!(
                        "identify = \"{other}\" is unknown: use \"listed\" (the parameters marked identify = true) or \"auto\""
                    ),
                ));
            }
        };
        Ok(Machine {
            auto_identify,
            name: raw.machine.name,
            description: raw.machine.description,
            source: p,
            joints,
            params,
            links,
            sigma,
            text: text.to_string(),
        })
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
            LinkKind::Dh { theta, d, a, alpha } => {
                ([("theta", theta), ("d", d), ("a", a), ("alpha", alpha), ("alpha", alpha), ("alpha", alpha)], 4)
            }
            LinkKind::Hm { d, alpha, beta } => {
                ([("d", d), ("alpha", alpha), ("beta", beta), ("beta", beta), ("beta", beta), ("beta", beta)], 3)
            }
            LinkKind::Mdh { alpha, a, theta, d } => {
                ([("alpha", alpha), ("a", a), ("theta", theta), ("d", d), ("d", d), ("d", d)], 4)
            }
            LinkKind::Frame { x, y, z, rx, ry, rz } => {
                ([("x", x), ("y", y), ("z", z), ("rx", rx), ("ry", ry), ("rz", rz)], 6)
            }
        };
        all.into_iter().take(n)
    }
}

/// Half of the range, about zero when zero lies inside (the paper's "half stroke"),
/// else about the middle.
fn default_measure(range: (f64, f64)) -> (f64, f64) {
    if range.0 <= 0.0 && range.1 >= 0.0 {
        (range.0 * 0.5, range.1 * 0.5)
    } else {
        let mid = 0.5 * (range.0 + range.1);
        let q = 0.25 * (range.1 - range.0);
        (mid - q, mid + q)
    }
}

fn parse_unit(s: &str) -> Option<Unit> {
    match s {
        "mm" => Some(Unit::Mm),
        "deg" => Some(Unit::Deg),
        _ => None,
    }
}

/// An expression as messages quote it: the first 60 characters.
fn shorten(src: &str) -> String {
    match src.char_indices().nth(60) {
        Some((i, _)) => format!("{}...", &src[..i]),
        None => src.to_string(),
    }
}

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_alphabetic() || ch == '_') && c.all(|ch| ch.is_alphanumeric() || ch == '_')
}

#[derive(Clone, Copy)]
enum Symbol {
    Joint(usize, Unit),
    Param(usize, Unit),
}

struct FieldCtx<'a> {
    path: &'a Path,
    link: &'a str,
    symbols: &'a HashMap<String, Symbol>,
    params: &'a [Parameter],
    joints: &'a [Joint],
}

impl FieldCtx<'_> {
    fn err(&self, field: &str, message: String) -> MachineError {
        MachineError::Field {
            path: self.path.to_path_buf(),
            link: self.link.to_string(),
            field: field.to_string(),
            message,
        }
    }

    fn unknown(&self, name: &str, src: &str, sym: &str) -> MachineError {
        let mut known: Vec<&str> = self.joints.iter().map(|j| j.name.as_str()).collect();
        known.extend(self.params.iter().map(|p| p.name.as_str()));
        self.err(
            name,
            format!(
                "`{src}`: unknown symbol `{sym}`: define it as a [[parameter]] or [[joint]] (known: {})",
                known.join(" ")
            ),
        )
    }

    fn field(&self, name: &str, src: &Option<String>, unit: Unit) -> Result<Field, MachineError> {
        let src = src.as_deref().ok_or_else(|| {
            self.err(name, format!("missing: give {} as an expression, e.g. {name} = \"0\"", unit.what()))
        })?;
        let joint = |s: &str| match self.symbols.get(s) {
            Some(Symbol::Joint(j, _)) => Some(*j),
            _ => None,
        };
        let lin = expr::parse_linear(src, &joint).map_err(|m| self.err(name, format!("`{}`: {m}", shorten(src))))?;
        let mut field = Field { constant: lin.affine.constant, ..Field::default() };
        for (sym, f) in lin.smooth {
            // a coefficient that is a function of the joints has the unit of the
            // field over that function's: not checked
            let p = match sym {
                None => None,
                Some(sym) => match self.symbols.get(&sym) {
                    Some(&Symbol::Param(p, _)) => Some(p),
                    _ => return Err(self.unknown(name, src, &sym)),
                },
            };
            field.smooth.push((p, f));
        }
        for (sym, coef) in lin.affine.terms {
            match self.symbols.get(&sym) {
                None => return Err(self.unknown(name, src, &sym)),
                Some(&Symbol::Joint(j, u)) | Some(&Symbol::Param(j, u)) if u != unit => {
                    let (kind, sname) = match self.symbols[&sym] {
                        Symbol::Joint(..) => ("joint", &self.joints[j].name),
                        Symbol::Param(..) => ("parameter", &self.params[j].name),
                    };
                    return Err(self.err(
                        name,
                        format!(
                            "`{src}`: unit mismatch: {kind} {sname} is in {} but `{name}` is {}",
                            u.as_str(),
                            unit.what()
                        ),
                    ));
                }
                Some(&Symbol::Joint(j, _)) => field.joints.push((j, coef)),
                Some(&Symbol::Param(p, _)) => field.params.push((p, coef)),
            }
        }
        Ok(field)
    }
}

#[cfg(test)]
mod tests;
