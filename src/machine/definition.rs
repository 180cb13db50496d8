//! The machine file read: its TOML schema and the checks that make a [`Machine`] of
//! it, in the order of the file (joints, parameters, links, the chain, the sigmas).
//! Every refusal names the file, the joint, parameter or link and the field, and
//! says what to change.

use super::*;
use serde::Deserialize;
use std::collections::HashMap;

/// Parse a machine definition; `path` is only used in messages.
pub(super) fn read(text: &str, path: &Path) -> Result<Machine, MachineError> {
    let raw: RawFile =
        toml::from_str(text).map_err(|e| MachineError::Syntax { path: path.to_path_buf(), message: e.to_string() })?;
    let def = |what: String, message: String| MachineError::Definition { path: path.to_path_buf(), what, message };
    let mut symbols: HashMap<String, Symbol> = HashMap::new();
    let joints = read_joints(&raw.joint, &mut symbols, &def)?;
    let params = read_params(&raw.parameter, &mut symbols, &def)?;
    let mut links = Vec::new();
    let mut joint_use: Vec<Option<String>> = vec![None; joints.len()];
    for (idx, l) in raw.link.iter().enumerate() {
        let name = l.name.clone().unwrap_or_else(|| format!("#{}", idx + 1));
        let ctx = FieldCtx { path, link: &name, symbols: &symbols, params: &params, joints: &joints };
        let link = Link { name: name.clone(), kind: link_kind(l, &ctx)? };
        claim_joints(&link, &ctx, &mut joint_use)?;
        links.push(link);
    }
    if links.is_empty() {
        return Err(def("[[link]]".into(), "a machine needs at least one link".into()));
    }
    check_chain_order(&joints, &links, &joint_use, &def)?;
    let sigma = match raw.sigma {
        Some(s) => [s.x, s.y, s.z, s.i, s.j, s.k],
        None => DEFAULT_SIGMA,
    };
    if sigma.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(def("[sigma]".into(), "every sigma must be a positive number".into()));
    }
    Ok(Machine {
        identify: raw.machine.identify,
        name: raw.machine.name,
        description: raw.machine.description,
        source: path.to_path_buf(),
        joints,
        params,
        links,
        sigma,
        text: text.to_string(),
    })
}

type Def<'a> = dyn Fn(String, String) -> MachineError + 'a;

/// The joints, each a symbol of its unit: kind, range within reach, measure inside it.
fn read_joints(raw: &[RawJoint], symbols: &mut HashMap<String, Symbol>, def: &Def) -> Result<Vec<Joint>, MachineError> {
    let mut joints = Vec::new();
    for (idx, j) in raw.iter().enumerate() {
        let what = format!("joint \"{}\"", j.name);
        let kind = match j.kind {
            RawJointKind::Prismatic => JointKind::Prismatic,
            RawJointKind::Revolute => JointKind::Revolute,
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
            let unit = kind.unit().as_str();
            return Err(def(
                what,
                format!(
                    "range [{}, {}] {unit} reaches beyond {most} {unit}: give the axis' real travel",
                    range.0, range.1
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
    Ok(joints)
}

/// The parameters, each a symbol of its unit, named apart from the joints.
fn read_params(
    raw: &[RawParameter],
    symbols: &mut HashMap<String, Symbol>,
    def: &Def,
) -> Result<Vec<Parameter>, MachineError> {
    let mut params = Vec::new();
    for (idx, q) in raw.iter().enumerate() {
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
    Ok(params)
}

/// A link's transform: its type's fields, each resolved, and no field of another type.
fn link_kind(l: &RawLink, ctx: &FieldCtx) -> Result<LinkKind, MachineError> {
    let t = l
        .kind
        .ok_or_else(|| ctx.err("type", "missing: add type = \"dh\", \"mdh\", \"hm\", \"frame\" or \"urdf\"".into()))?;
    if t == LinkType::Urdf {
        return urdf_link(l, ctx);
    }
    if let Some(extra) = [("axis", l.axis.is_some()), ("motion", l.motion.is_some())].iter().find(|f| f.1) {
        return Err(ctx.err(extra.0, format!("only a `urdf` link has `{}`", extra.0)));
    }
    let (fields, form) = t.form();
    if let Some(extra) = l.given().find(|f| !fields.contains(f)) {
        return Err(
            ctx.err(extra, format!("a `{}` link is {form}: it has only the fields {}", t.name(), fields.join(", ")))
        );
    }
    let unit =
        |f: &str| if matches!(f, "theta" | "alpha" | "beta" | "rx" | "ry" | "rz") { Unit::Deg } else { Unit::Mm };
    let mut v = Vec::with_capacity(fields.len());
    for f in fields {
        v.push(ctx.field(f, l.source(f), unit(f))?);
    }
    let mut v = v.into_iter();
    let mut next = || v.next().unwrap_or_default();
    Ok(match t {
        LinkType::Dh => LinkKind::Dh { theta: next(), d: next(), a: next(), alpha: next() },
        LinkType::Hm => LinkKind::Hm { d: next(), alpha: next(), beta: next() },
        LinkType::Mdh => LinkKind::Mdh { alpha: next(), a: next(), theta: next(), d: next() },
        LinkType::Frame => LinkKind::Frame { x: next(), y: next(), z: next(), rx: next(), ry: next(), rz: next() },
        LinkType::Urdf => unreachable!("read by urdf_link"),
    })
}

/// A `urdf` link: an origin whose missing fields are zero (as in URDF), a unit axis and
/// the motion `q`, which a fixed link has not.
fn urdf_link(l: &RawLink, ctx: &FieldCtx) -> Result<LinkKind, MachineError> {
    let (fields, form) = LinkType::Urdf.form();
    if let Some(extra) = l.given().find(|f| !fields.contains(f)) {
        return Err(ctx.err(extra, format!("a `urdf` link is {form}: it has only the fields {}", fields.join(", "))));
    }
    let motion = match l.motion {
        None => return Err(ctx.err("motion", "missing: add motion = \"revolute\", \"prismatic\" or \"fixed\"".into())),
        Some(RawMotion::Fixed) => Motion::Fixed,
        Some(RawMotion::Revolute) => Motion::Revolute,
        Some(RawMotion::Prismatic) => Motion::Prismatic,
    };
    let zero = Some("0".to_string());
    let mut origin = Vec::with_capacity(6);
    for f in ["x", "y", "z", "roll", "pitch", "yaw"] {
        let unit = if matches!(f, "roll" | "pitch" | "yaw") { Unit::Deg } else { Unit::Mm };
        let src = l.source(f);
        origin.push(ctx.field(f, if src.is_some() { src } else { &zero }, unit)?);
    }
    let (q, axis) = match motion {
        Motion::Fixed => {
            if let Some(extra) = [("q", l.q.is_some()), ("axis", l.axis.is_some())].iter().find(|f| f.1) {
                return Err(ctx.err(extra.0, format!("a fixed `urdf` link does not move: remove `{}`", extra.0)));
            }
            (Field::default(), [0.0, 0.0, 1.0])
        }
        Motion::Revolute | Motion::Prismatic => {
            let unit = if motion == Motion::Revolute { Unit::Deg } else { Unit::Mm };
            let q = ctx.field("q", &l.q, unit)?;
            let a = l
                .axis
                .ok_or_else(|| ctx.err("axis", "missing: give the joint's axis, e.g. axis = [0, 0, 1]".into()))?;
            let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if !(norm.is_finite() && norm > 1e-9) {
                return Err(
                    ctx.err("axis", format!("{a:?} is not a direction: give a non-zero vector, e.g. [0, 0, 1]"))
                );
            }
            (q, [a[0] / norm, a[1] / norm, a[2] / norm])
        }
    };
    let mut o = origin.into_iter();
    let mut next = || o.next().unwrap_or_default();
    Ok(LinkKind::Urdf { x: next(), y: next(), z: next(), roll: next(), pitch: next(), yaw: next(), q, axis, motion })
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum RawMotion {
    Fixed,
    Revolute,
    Prismatic,
}

/// Each joint drives exactly one field: mark the joints `link` uses as its.
fn claim_joints(link: &Link, ctx: &FieldCtx, joint_use: &mut [Option<String>]) -> Result<(), MachineError> {
    for (field, f) in link.fields() {
        for &(j, _) in &f.joints {
            if let Some(prev) = &joint_use[j] {
                return Err(ctx.err(
                    field,
                    format!(
                        "joint {} is used twice (already in link \"{prev}\"): each joint drives exactly one field",
                        ctx.joints[j].name
                    ),
                ));
            }
            joint_use[j] = Some(link.name.clone());
        }
    }
    Ok(())
}

/// Joints are listed in chain order: check it against the order the links use them.
fn check_chain_order(
    joints: &[Joint],
    links: &[Link],
    joint_use: &[Option<String>],
    def: &Def,
) -> Result<(), MachineError> {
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
    Ok(())
}

// ---- the TOML schema -------------------------------------------------------------
#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum RawJointKind {
    Prismatic,
    Revolute,
}

/// A link's `type`: the transform its fields make.
#[derive(Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum LinkType {
    Dh,
    Hm,
    Mdh,
    Frame,
    Urdf,
}

impl LinkType {
    /// The fields of the type in the transform's order, and the transform.
    fn form(self) -> (&'static [&'static str], &'static str) {
        match self {
            LinkType::Dh => (&["theta", "d", "a", "alpha"], "Rot(z,theta) Trans(z,d) Trans(x,a) Rot(x,alpha)"),
            LinkType::Hm => (&["d", "alpha", "beta"], "Trans(z,d) Rot(x,alpha) Rot(y,beta)"),
            LinkType::Mdh => (&["alpha", "a", "theta", "d"], "Rot(x,alpha) Trans(x,a) Rot(z,theta) Trans(z,d)"),
            LinkType::Frame => (&["x", "y", "z", "rx", "ry", "rz"], "Trans(x,y,z) Rot(x,rx) Rot(y,ry) Rot(z,rz)"),
            LinkType::Urdf => (
                &["x", "y", "z", "roll", "pitch", "yaw", "q"],
                "Trans(x,y,z) Rot(z,yaw) Rot(y,pitch) Rot(x,roll), then a turn or slide q about or along axis",
            ),
        }
    }

    fn name(self) -> &'static str {
        match self {
            LinkType::Dh => "dh",
            LinkType::Hm => "hm",
            LinkType::Mdh => "mdh",
            LinkType::Frame => "frame",
            LinkType::Urdf => "urdf",
        }
    }
}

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
    #[serde(default)]
    identify: Selection,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    name: String,
    kind: RawJointKind,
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
    kind: Option<LinkType>,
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
    roll: Option<String>,
    pitch: Option<String>,
    yaw: Option<String>,
    q: Option<String>,
    axis: Option<[f64; 3]>,
    motion: Option<RawMotion>,
}

impl RawLink {
    /// The expression given for field `f`.
    fn source(&self, f: &str) -> &Option<String> {
        match f {
            "theta" => &self.theta,
            "d" => &self.d,
            "a" => &self.a,
            "alpha" => &self.alpha,
            "beta" => &self.beta,
            "x" => &self.x,
            "y" => &self.y,
            "z" => &self.z,
            "rx" => &self.rx,
            "ry" => &self.ry,
            "roll" => &self.roll,
            "pitch" => &self.pitch,
            "yaw" => &self.yaw,
            "q" => &self.q,
            _ => &self.rz,
        }
    }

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
            ("roll", &self.roll),
            ("pitch", &self.pitch),
            ("yaw", &self.yaw),
            ("q", &self.q),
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
