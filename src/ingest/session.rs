//! One session: SA exports and the axis log, paired by name, into a base frame and
//! measured poses. Pose-level problems reject the pose with its reason and the rest
//! goes on; problems that leave no usable frame stop the ingest.

use super::axes::{self, AxisLog, AxisRow, Set};
use super::frame::{self, BaseFrame, Construction};
use super::sa::{self, RawPoint};
use crate::machine::Machine;
use nalgebra::Vector3;
use rand::seq::SliceRandom;
use std::collections::{BTreeMap, HashMap};

/// Point names that give each point its role (formats.md defaults; a pipeline or a
/// `dataset.toml` may override them).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Roles {
    pub origin: String,
    pub tip: String,
    pub retracted: String,
    /// Joint name -> group (or name prefix) of its line.
    pub lines: BTreeMap<String, String>,
}

impl Default for Roles {
    fn default() -> Self {
        Roles { origin: "O".into(), tip: "P".into(), retracted: "P'".into(), lines: BTreeMap::new() }
    }
}

impl Roles {
    /// The group of joint `name`'s line: as configured, else `L<name>`.
    pub fn line_group(&self, joint: &str) -> String {
        self.lines.get(joint).cloned().unwrap_or_else(|| format!("L{joint}"))
    }
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IngestOptions {
    pub construction: Construction,
    pub roles: Roles,
    /// Largest allowed |measured - commanded| retraction (mm).
    pub retract_tolerance_mm: f64,
    /// Seed of the identify/verify split when the axis log has no set.
    pub seed: u64,
    /// Share of verification poses in that split.
    pub verify_fraction: f64,
    /// File name of the axis log inside the session folder.
    pub axes_file: String,
}

impl Default for IngestOptions {
    fn default() -> Self {
        IngestOptions {
            construction: Construction::FirstJoint,
            roles: Roles::default(),
            retract_tolerance_mm: 1.0,
            seed: 0,
            verify_fraction: 1.0 / 6.0,
            axes_file: "axes.csv".into(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Origin,
    Line(usize),
    Tip,
    Retracted,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Origin => "origin",
            Role::Line(_) => "line",
            Role::Tip => "tip",
            Role::Retracted => "retracted",
        }
    }
}

/// Every raw point, as `points.parquet` holds it.
#[derive(Debug, Clone)]
pub struct PointRow {
    pub source: String,
    pub line: usize,
    pub collection: Option<String>,
    pub group: Option<String>,
    pub name: String,
    pub role: Option<Role>,
    pub tracker: [f64; 3],
    pub base: [f64; 3],
}

/// One accepted pose, as `poses.parquet` holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRow {
    pub pose: String,
    pub set: Set,
    /// Joint values in chain order (mm, deg).
    pub q: Vec<f64>,
    pub xyz: [f64; 3],
    pub ijk: [f64; 3],
    pub retract_measured: f64,
    pub retract_commanded: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Reject {
    pub source: String,
    pub line: Option<usize>,
    pub name: String,
    pub reason: String,
}

#[derive(Debug, Clone)]
pub struct Ingested {
    pub poses: Vec<PoseRow>,
    pub points: Vec<PointRow>,
    pub rejects: Vec<Reject>,
    pub frame: BaseFrame,
    pub unit: String,
    pub warnings: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error(transparent)]
    Sa(#[from] sa::SaError),
    #[error(transparent)]
    Axes(#[from] axes::AxisLogError),
    #[error("{0}")]
    Session(String),
}

fn fatal(msg: String) -> IngestError {
    IngestError::Session(msg)
}

struct Located {
    source: String,
    point: RawPoint,
    role: Option<Role>,
    /// Pose id or point name used to find the axis-log row.
    key: String,
}

/// SA's renames of clashing points: `017*`, `017-2`.
fn renamed_base(name: &str) -> Option<&str> {
    if let Some(b) = name.strip_suffix('*') {
        return Some(b.trim_end_matches('*'));
    }
    let (b, n) = name.rsplit_once('-')?;
    (!n.is_empty() && n.chars().all(|c| c.is_ascii_digit()) && !b.is_empty()).then_some(b)
}

fn classify(p: &RawPoint, roles: &Roles, line_groups: &[(usize, String)]) -> Result<(Role, String), String> {
    match p.group.as_deref() {
        Some(g) => {
            if g == roles.tip {
                Ok((Role::Tip, p.name.clone()))
            } else if g == roles.retracted {
                Ok((Role::Retracted, p.name.clone()))
            } else if let Some((j, _)) = line_groups.iter().find(|(_, lg)| lg == g) {
                Ok((Role::Line(*j), p.name.clone()))
            } else if g == roles.origin || p.name == roles.origin {
                Ok((Role::Origin, p.name.clone()))
            } else {
                let lines: Vec<&str> = line_groups.iter().map(|(_, g)| g.as_str()).collect();
                Err(format!(
                    "group `{g}` has no role (origin {}, lines {}, tips {}, retracted tips {}): rename it, or map it in [roles] of dataset.toml",
                    roles.origin,
                    lines.join(" "),
                    roles.tip,
                    roles.retracted
                ))
            }
        }
        None => {
            let n = p.name.as_str();
            if n == roles.origin {
                Ok((Role::Origin, n.to_string()))
            } else if let Some((j, _)) = line_groups.iter().find(|(_, lg)| n.starts_with(lg.as_str())) {
                Ok((Role::Line(*j), n.to_string()))
            } else if let Some(id) = n.strip_suffix('\'') {
                Ok((Role::Retracted, id.to_string()))
            } else {
                Ok((Role::Tip, n.to_string()))
            }
        }
    }
}

/// Ingest parsed inputs. `sa_files` are (file name, contents); `axes` likewise.
pub fn ingest(
    sa_files: &[(String, Vec<u8>)],
    axes_file: (&str, &[u8]),
    machine: &Machine,
    opts: &IngestOptions,
) -> Result<Ingested, IngestError> {
    let mut rejects = Vec::new();
    let mut warnings = Vec::new();
    if sa_files.is_empty() {
        return Err(fatal("no SA export (*.txt or *.csv besides the axis log) in the session folder".into()));
    }

    // 1. the exports, in one length unit
    let mut parsed = Vec::new();
    for (name, bytes) in sa_files {
        let f = sa::parse_bytes(bytes, name)?;
        warnings.extend(f.warnings.iter().cloned());
        parsed.push((name.clone(), f));
    }
    let units: Vec<(&str, &str)> = parsed.iter().map(|(n, f)| (n.as_str(), f.unit.name)).collect();
    if let Some((other, u)) = units.iter().find(|(_, u)| *u != units[0].1) {
        return Err(fatal(format!(
            "{} is in {} but {other} is in {u}: export every file of a session in the same unit",
            units[0].0, units[0].1
        )));
    }
    let unit = units[0].1.to_string();

    let line_joints = crate::simulate::line_joints(machine);
    if line_joints.len() < 2 {
        return Err(fatal(format!(
            "machine {} has fewer than two prismatic joints: the base frame needs two axis lines",
            machine.name
        )));
    }
    let line_groups: Vec<(usize, String)> =
        line_joints.iter().map(|&j| (j, opts.roles.line_group(&machine.joints[j].name))).collect();

    // 2. every point with its role
    let mut located = Vec::new();
    for (source, f) in parsed {
        for b in f.bad_lines {
            rejects.push(Reject {
                source: source.clone(),
                line: Some(b.line),
                name: b.name.unwrap_or_default(),
                reason: b.reason,
            });
        }
        for p in f.points {
            match classify(&p, &opts.roles, &line_groups) {
                Ok((role, key)) => located.push(Located { source: source.clone(), point: p, role: Some(role), key }),
                Err(reason) => {
                    rejects.push(Reject { source: source.clone(), line: Some(p.line), name: p.name.clone(), reason });
                    let key = p.name.clone();
                    located.push(Located { source: source.clone(), point: p, role: None, key });
                }
            }
        }
    }

    // 3. duplicates, SA's renames included: never a silent overwrite
    let mut by_key: BTreeMap<(u8, usize, String), Vec<usize>> = BTreeMap::new();
    let role_code = |r: Role| match r {
        Role::Origin => (0u8, 0usize),
        Role::Line(j) => (1, j),
        Role::Tip => (2, 0),
        Role::Retracted => (3, 0),
    };
    for (i, l) in located.iter().enumerate() {
        if let Some(r) = l.role {
            let (c, j) = role_code(r);
            by_key.entry((c, j, l.key.clone())).or_default().push(i);
        }
    }
    let keys: Vec<(u8, usize, String)> = by_key.keys().cloned().collect();
    for k in keys {
        if let Some(base) = renamed_base(&k.2) {
            let base_key = (k.0, k.1, base.to_string());
            if by_key.contains_key(&base_key) {
                let moved = by_key.remove(&k).unwrap_or_default();
                if let Some(v) = by_key.get_mut(&base_key) {
                    v.extend(moved);
                }
            }
        }
    }
    let mut bad_key: HashMap<(u8, usize, String), String> = HashMap::new();
    for (k, idx) in &by_key {
        if idx.len() > 1 {
            let wh: Vec<String> = idx
                .iter()
                .map(|&i| format!("{} line {} (`{}`)", located[i].source, located[i].point.line, located[i].point.name))
                .collect();
            bad_key.insert(
                k.clone(),
                format!("measured more than once: {}: keep one and delete or rename the others", wh.join(", ")),
            );
        }
    }

    // 4. the axis log
    let log: AxisLog = axes::parse(axes_file.1, axes_file.0, machine)?;
    warnings.extend(log.warnings.iter().cloned());
    for b in &log.bad_lines {
        rejects.push(Reject {
            source: axes_file.0.into(),
            line: Some(b.line),
            name: b.name.clone().unwrap_or_default(),
            reason: b.reason.clone(),
        });
    }
    let mut rows: HashMap<&str, Vec<&AxisRow>> = HashMap::new();
    for r in &log.rows {
        rows.entry(r.id.as_str()).or_default().push(r);
    }
    let row_of = |id: &str| -> Result<&AxisRow, String> {
        match rows.get(id).map(|v| v.as_slice()) {
            None | Some([]) => Err(format!("no row `{id}` in the axis log: add it or remove the point")),
            Some([r]) => Ok(r),
            Some(many) => Err(format!(
                "the axis log has {} rows `{id}` (lines {}): keep one",
                many.len(),
                many.iter().map(|r| r.line.to_string()).collect::<Vec<_>>().join(", ")
            )),
        }
    };

    // 5. origin
    let origins: Vec<usize> = (0..located.len()).filter(|&i| located[i].role == Some(Role::Origin)).collect();
    let origin_idx = match origins.as_slice() {
        [] => {
            return Err(fatal(format!(
                "no origin point `{}` in {}: measure the SMR at the tool tip with all axes at zero and name it {}",
                opts.roles.origin,
                sa_files.iter().map(|f| f.0.as_str()).collect::<Vec<_>>().join(", "),
                opts.roles.origin
            )));
        }
        [i] => *i,
        many => {
            let wh: Vec<String> =
                many.iter().map(|&i| format!("{} line {}", located[i].source, located[i].point.line)).collect();
            return Err(fatal(format!(
                "origin `{}` is measured more than once ({}): keep one",
                opts.roles.origin,
                wh.join(", ")
            )));
        }
    };
    match row_of(&located[origin_idx].key) {
        Ok(r) if r.q.iter().any(|v| v.abs() > 1e-9) => {
            return Err(fatal(format!(
                "{}, line {}: the origin `{}` must be measured with all axes at zero, the log has {:?}",
                axes_file.0, r.line, r.id, r.q
            )));
        }
        Ok(_) => {}
        Err(_) => {
            warnings.push(format!("no axis-log row for the origin `{}`: all axes at zero assumed", opts.roles.origin))
        }
    }
    let origin = Vector3::from(located[origin_idx].point.xyz);

    // 6. lines
    let mut fits = Vec::new();
    for &(j, ref group) in &line_groups {
        let jname = &machine.joints[j].name;
        let mut pts = Vec::new();
        let mut vals = Vec::new();
        for l in located.iter().filter(|l| l.role == Some(Role::Line(j))) {
            let reject = |reason: String| Reject {
                source: l.source.clone(),
                line: Some(l.point.line),
                name: l.point.name.clone(),
                reason,
            };
            let (c, jj) = role_code(Role::Line(j));
            if let Some(reason) = bad_key.get(&(c, jj, l.key.clone())) {
                rejects.push(reject(reason.clone()));
                continue;
            }
            match row_of(&l.key) {
                Err(reason) => rejects.push(reject(reason)),
                Ok(r) => {
                    let others: Vec<&str> = (0..machine.joints.len())
                        .filter(|&k| k != j && r.q[k].abs() > 1e-9)
                        .map(|k| machine.joints[k].name.as_str())
                        .collect();
                    if others.is_empty() {
                        pts.push(Vector3::from(l.point.xyz));
                        vals.push(r.q[j]);
                    } else {
                        rejects.push(reject(format!(
                            "line point of axis {jname}, but axis-log line {} moves {} too: a line point may move only its own axis",
                            r.line,
                            others.join(", ")
                        )));
                    }
                }
            }
        }
        let fit = frame::fit_line(jname, &pts, &vals).map_err(|e| {
            fatal(format!("{e} (group or prefix `{group}`): measure at least 3 points with {jname} moving alone"))
        })?;
        fits.push(fit);
    }
    let second = fits.pop().ok_or_else(|| fatal("missing line".into()))?;
    let first = fits.pop().ok_or_else(|| fatal("missing line".into()))?;
    let base = BaseFrame::build(
        origin,
        first,
        second,
        frame::model_direction(machine, line_joints[0]),
        frame::model_direction(machine, line_joints[1]),
        opts.construction,
    )
    .map_err(fatal)?;

    // 7. poses: a tip and its retracted tip, and one axis-log row
    let mut tips: BTreeMap<&str, usize> = BTreeMap::new();
    let mut rets: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, l) in located.iter().enumerate() {
        match l.role {
            Some(Role::Tip) => {
                tips.insert(l.key.as_str(), i);
            }
            Some(Role::Retracted) => {
                rets.insert(l.key.as_str(), i);
            }
            _ => {}
        }
    }
    let mut ids: Vec<&str> = tips.keys().chain(rets.keys()).copied().collect();
    ids.sort();
    ids.dedup();
    // pose order: the axis log's, then anything not in it
    let log_pos: HashMap<&str, usize> = log.rows.iter().enumerate().map(|(i, r)| (r.id.as_str(), i)).collect();
    ids.sort_by_key(|id| (log_pos.get(id).copied().unwrap_or(usize::MAX), id.to_string()));
    let mut poses = Vec::new();
    for id in ids {
        let t = tips.get(id).map(|&i| &located[i]);
        let r = rets.get(id).map(|&i| &located[i]);
        let any = t.or(r).map(|l| (l.source.clone(), Some(l.point.line))).unwrap_or_default();
        let reject = |reason: String| Reject { source: any.0.clone(), line: any.1, name: id.to_string(), reason };
        let dup = [(2u8, t), (3u8, r)]
            .iter()
            .find_map(|(c, l)| l.and_then(|l| bad_key.get(&(*c, 0, l.key.clone()))).cloned());
        if let Some(reason) = dup {
            rejects.push(reject(reason));
            continue;
        }
        let (t, r) = match (t, r) {
            (Some(t), Some(r)) => (t, r),
            (Some(_), None) => {
                rejects.push(reject(format!(
                    "tip without retracted tip: measure `{id}` again after retracting the spindle ({} group)",
                    opts.roles.retracted
                )));
                continue;
            }
            (None, _) => {
                rejects.push(reject(format!(
                    "retracted tip without tip: the tip of `{id}` ({} group) is missing",
                    opts.roles.tip
                )));
                continue;
            }
        };
        let row = match row_of(id) {
            Ok(row) => row,
            Err(reason) => {
                rejects.push(reject(reason));
                continue;
            }
        };
        if let Some(k) = (0..machine.joints.len()).find(|&k| {
            let (lo, hi) = machine.joints[k].range;
            row.q[k] < lo - 1e-9 || row.q[k] > hi + 1e-9
        }) {
            let jt = &machine.joints[k];
            rejects.push(reject(format!(
                "axis-log line {}: {} = {} is outside the axis range {}..{}",
                row.line, jt.name, row.q[k], jt.range.0, jt.range.1
            )));
            continue;
        }
        let p = Vector3::from(t.point.xyz);
        let pr = Vector3::from(r.point.xyz);
        let d = pr - p;
        let measured = d.norm();
        if let Some(c) = row.retract {
            if (measured - c).abs() > opts.retract_tolerance_mm {
                rejects.push(reject(format!(
                    "measured retraction {measured:.3} mm differs from the commanded {c:.3} mm by more than {} mm: the spindle or the SMR moved",
                    opts.retract_tolerance_mm
                )));
                continue;
            }
        }
        if measured < 1e-6 {
            rejects.push(reject("tip and retracted tip coincide: no tool axis".into()));
            continue;
        }
        let xyz = base.to_base(&p);
        let ijk = base.dir_to_base(&d).normalize();
        poses.push((
            row.set,
            PoseRow {
                pose: id.to_string(),
                set: Set::Identify,
                q: row.q.clone(),
                xyz: xyz.into(),
                ijk: ijk.into(),
                retract_measured: measured,
                retract_commanded: row.retract,
            },
        ));
    }
    // axis-log rows that no point measured
    let measured: std::collections::HashSet<&str> = located.iter().map(|l| l.key.as_str()).collect();
    for r in &log.rows {
        if !measured.contains(r.id.as_str()) && r.id != opts.roles.origin {
            rejects.push(Reject {
                source: axes_file.0.into(),
                line: Some(r.line),
                name: r.id.clone(),
                reason: "axis-log row with no measured point: measure it or remove the row".into(),
            });
        }
    }

    // 8. identify / verify: as logged, else a seeded split
    let unassigned: Vec<usize> = (0..poses.len()).filter(|&i| poses[i].0.is_none()).collect();
    let n_verify = (unassigned.len() as f64 * opts.verify_fraction).round() as usize;
    let mut shuffled = unassigned.clone();
    shuffled.shuffle(&mut crate::rng::stream(opts.seed, crate::rng::streams::SPLIT));
    let verify: std::collections::HashSet<usize> = shuffled.into_iter().take(n_verify).collect();
    let poses: Vec<PoseRow> = poses
        .into_iter()
        .enumerate()
        .map(|(i, (set, mut p))| {
            p.set = set.unwrap_or(if verify.contains(&i) { Set::Verify } else { Set::Identify });
            p
        })
        .collect();
    if !unassigned.is_empty() && log.has_set_column {
        warnings.push(format!("{} poses have no set in the axis log: split with seed {}", unassigned.len(), opts.seed));
    }

    let points = located
        .iter()
        .map(|l| PointRow {
            source: l.source.clone(),
            line: l.point.line,
            collection: l.point.collection.clone(),
            group: l.point.group.clone(),
            name: l.point.name.clone(),
            role: l.role,
            tracker: l.point.xyz,
            base: base.to_base(&Vector3::from(l.point.xyz)).into(),
        })
        .collect();
    Ok(Ingested { poses, points, rejects, frame: base, unit, warnings })
}
