//! One session: SA exports and the axis log, paired by name, into a base frame and
//! measured poses. Pose-level problems reject the pose with its reason and the rest
//! goes on; problems that leave no usable frame stop the ingest.

use super::axes::{self, AxisLog, AxisRow};
use super::frame::{self, BaseFrame, Construction};
use super::sa::{self, RawPoint, SaFile};
use super::{FastMap, FastSet};
pub use crate::dataset::{PointRole as Role, PointRow, PoseRow, Reject, Set};
use crate::machine::Machine;
use nalgebra::Vector3;
use rand::seq::SliceRandom;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::hash::BuildHasher;
use std::sync::Arc;

pub use super::options::{IngestOptions, Roles};

#[derive(Debug, Clone)]
pub struct Ingested {
    pub poses: Vec<PoseRow>,
    pub points: Vec<PointRow>,
    pub rejects: Vec<Reject>,
    pub frame: BaseFrame,
    pub unit: String,
    pub warnings: Vec<String>,
    /// (measured, commanded) retraction in mm of each pose refused because the two
    /// differ.
    pub retractions: Vec<(f64, f64)>,
}

#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error(transparent)]
    Sa(#[from] sa::SaError),
    #[error(transparent)]
    Axes(#[from] axes::AxisLogError),
    #[error("{0}")]
    Session(String),
    /// A point of the base frame is missing: the origin, or too few points of a line
    /// (`prefix`: its group or name prefix). Typed, so that a caller that knows why a
    /// point is missing (its dwell window was rejected) can say so.
    #[error("{message}")]
    FramePoint { prefix: String, origin: bool, message: String },
}

impl crate::error::Classified for IngestError {
    fn kind(&self) -> crate::error::Kind {
        match self {
            IngestError::Sa(e) => e.kind(),
            IngestError::Axes(e) => e.kind(),
            IngestError::Session(_) | IngestError::FramePoint { .. } => crate::error::Kind::Data,
        }
    }
}

fn fatal(msg: String) -> IngestError {
    IngestError::Session(msg)
}

/// One point with its role, as the steps after step 2 read it.
#[derive(Clone, Copy)]
struct Located<'a> {
    source: &'a Arc<str>,
    point: &'a RawPoint,
    role: Option<Role>,
    /// Length of the pose id or point name (a prefix of the point name) that finds
    /// the axis-log row.
    key_len: usize,
}

impl<'a> Located<'a> {
    fn key(&self) -> &'a str {
        &self.point.name[..self.key_len]
    }
}

/// Every point of the exports with its role, kept as the parser made them (a million
/// points moved into a wider struct cost a new hundred-MB vector and its page faults).
struct LocatedPoints {
    points: Vec<RawPoint>,
    /// Index into `sources` of each point's file.
    file: Vec<u32>,
    sources: Vec<Arc<str>>,
    role: Vec<Option<Role>>,
    key_len: Vec<u32>,
}

impl LocatedPoints {
    fn len(&self) -> usize {
        self.points.len()
    }

    fn get(&self, i: usize) -> Located<'_> {
        Located {
            source: &self.sources[self.file[i] as usize],
            point: &self.points[i],
            role: self.role[i],
            key_len: self.key_len[i] as usize,
        }
    }

    fn iter(&self) -> impl Iterator<Item = Located<'_>> {
        (0..self.len()).map(|i| self.get(i))
    }
}

/// SA's renames of clashing points: `017*`, `017-2`.
fn renamed_base(name: &str) -> Option<&str> {
    if let Some(b) = name.strip_suffix('*') {
        return Some(b.trim_end_matches('*'));
    }
    let (b, n) = name.rsplit_once('-')?;
    (!n.is_empty() && n.chars().all(|c| c.is_ascii_digit()) && !b.is_empty()).then_some(b)
}

/// The role of a point and the length of its key (pose id or point name).
fn classify(p: &RawPoint, roles: &Roles, line_groups: &[(usize, String)]) -> Result<(Role, usize), String> {
    match p.group.as_deref() {
        Some(g) => {
            if g == roles.tip {
                Ok((Role::Tip, p.name.len()))
            } else if g == roles.retracted {
                Ok((Role::Retracted, p.name.len()))
            } else if let Some((j, _)) = line_groups.iter().find(|(_, lg)| lg == g) {
                Ok((Role::Line(*j), p.name.len()))
            } else if g == roles.origin || p.name == roles.origin {
                Ok((Role::Origin, p.name.len()))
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
                Ok((Role::Origin, n.len()))
            } else if let Some((j, _)) = line_groups.iter().find(|(_, lg)| n.starts_with(lg.as_str())) {
                Ok((Role::Line(*j), n.len()))
            } else if let Some(id) = n.strip_suffix('\'') {
                Ok((Role::Retracted, id.len()))
            } else {
                Ok((Role::Tip, n.len()))
            }
        }
    }
}

/// Ingest a session's files: `sa_files` are (file name, contents); `axes` likewise.
pub fn ingest(
    sa_files: &[(String, Vec<u8>)],
    axes_file: (&str, &[u8]),
    machine: &Machine,
    opts: &IngestOptions,
) -> Result<Ingested, IngestError> {
    if sa_files.is_empty() {
        return Err(fatal("no SA export (*.txt or *.csv besides the axis log) in the session folder".into()));
    }
    let (files, log) = parse_inputs(sa_files, axes_file, machine)?;
    ingest_parsed(files, log, axes_file.0, machine, opts)
}

/// [`ingest`] of inputs it owns: their text is freed once parsed, before the poses
/// are built (a million points' exports are a hundred MB of text that nothing reads
/// after).
pub fn ingest_owned(
    sa_files: Vec<(String, Vec<u8>)>,
    axes_file: (String, Vec<u8>),
    machine: &Machine,
    opts: &IngestOptions,
) -> Result<Ingested, IngestError> {
    let (name, bytes) = axes_file;
    let (files, log) = parse_inputs(&sa_files, (&name, &bytes), machine)?;
    drop((sa_files, bytes));
    ingest_parsed(files, log, &name, machine, opts)
}

/// Step 1: the exports, in one length unit (the axis log is read at the same time; its
/// errors are reported in step 4).
type Parsed = (Vec<(String, SaFile)>, Result<AxisLog, axes::AxisLogError>);

fn parse_inputs(
    sa_files: &[(String, Vec<u8>)],
    axes_file: (&str, &[u8]),
    machine: &Machine,
) -> Result<Parsed, IngestError> {
    let (parsed, log) = rayon::join(
        || sa_files.par_iter().map(|(name, bytes)| sa::parse_bytes(bytes, name)).collect::<Vec<_>>(),
        || axes::parse(axes_file.1, axes_file.0, machine),
    );
    let mut files = Vec::new();
    for ((name, _), f) in sa_files.iter().zip(parsed) {
        files.push((name.clone(), f?));
    }
    Ok((files, log))
}

/// Ingest inputs already read: SA exports as (name, points) and the axis log (an
/// unattended session's dwell windows arrive this way, typed, with their lines).
pub fn ingest_parsed(
    parsed: Vec<(String, SaFile)>,
    log: Result<AxisLog, axes::AxisLogError>,
    axes_name: &str,
    machine: &Machine,
    opts: &IngestOptions,
) -> Result<Ingested, IngestError> {
    let mut rejects = Vec::new();
    let mut warnings: Vec<String> = parsed.iter().flat_map(|(_, f)| f.warnings.iter().cloned()).collect();
    if parsed.is_empty() {
        return Err(fatal("no SA export (*.txt or *.csv besides the axis log) in the session folder".into()));
    }
    let units: Vec<(&str, &str)> = parsed.iter().map(|(n, f)| (n.as_str(), f.unit.name)).collect();
    if let Some((other, u)) = units.iter().find(|(_, u)| *u != units[0].1) {
        return Err(fatal(format!(
            "{} is in {} but {other} is in {u}: export every file of a session in the same unit",
            units[0].0, units[0].1
        )));
    }
    let unit = units[0].1.to_string();

    let line_joints = machine.line_joints();
    // a frame identified with the model needs no lines: a robot has none to measure
    let lineless = line_joints.len() < 2 && opts.construction == Construction::Fit;
    if line_joints.len() < 2 && !lineless {
        return Err(fatal(format!(
            "machine {} has fewer than two prismatic joints: a base frame from axis lines needs two; identify the frame with the model instead (--frame fit, or frame = \"fit\" in dataset.toml)",
            machine.name
        )));
    }
    let line_groups: Vec<(usize, String)> =
        line_joints.iter().map(|&j| (j, opts.roles.line_group(&machine.joints[j].name))).collect();

    // 2. every point with its role; 3. the duplicates
    let parsed_names: Vec<String> = parsed.iter().map(|(n, _)| n.clone()).collect();
    let located = locate(parsed, &opts.roles, &line_groups, &mut rejects);
    let duplicate = duplicates(&located);

    // 4. the axis log
    let log: AxisLog = log?;
    warnings.extend(log.warnings.iter().cloned());
    for b in &log.bad_lines {
        rejects.push(Reject {
            source: axes_name.into(),
            line: Some(b.line),
            name: b.name.clone().unwrap_or_default(),
            reason: b.reason.clone(),
        });
    }
    let index = LogIndex::new(&log, axes_name);

    let inputs = Inputs { located: &located, duplicate: &duplicate, index: &index, machine, opts };
    let base = if lineless {
        BaseFrame::fitted_without_lines()
    } else {
        base_from_lines(&inputs, &line_groups, &line_joints, &parsed_names, &mut rejects, &mut warnings)?
    };

    // 7. poses; 8. identify / verify
    let (sets, mut poses, retractions) = pair_poses(&inputs, &base, &mut rejects);
    split(sets, &mut poses, log.has_set_column, opts, &mut warnings);
    // a million points: the base frame's transform and the moves side by side
    let LocatedPoints { points, file, sources, role, .. } = located;
    let points = points
        .into_par_iter()
        .enumerate()
        .map(|(i, p)| PointRow {
            base: base.to_base(&Vector3::from(p.xyz)).into(),
            source: sources[file[i] as usize].clone(),
            line: p.line,
            collection: p.collection,
            group: p.group,
            name: p.name,
            role: role[i],
            tracker: p.xyz,
        })
        .collect();
    Ok(Ingested { poses, points, rejects, frame: base, unit, warnings, retractions })
}

/// What the frame's and the poses' steps read: the points, their duplicates, the axis
/// log, the machine and the options.
struct Inputs<'a> {
    located: &'a LocatedPoints,
    duplicate: &'a FastMap<usize, String>,
    index: &'a LogIndex<'a>,
    machine: &'a Machine,
    opts: &'a IngestOptions,
}

/// Sections 5 and 6 of [`ingest`]: the origin and the axis lines, and the base frame
/// they make.
fn base_from_lines(
    inp: &Inputs,
    line_groups: &[(usize, String)],
    line_joints: &[usize],
    sa_names: &[String],
    rejects: &mut Vec<Reject>,
    warnings: &mut Vec<String>,
) -> Result<BaseFrame, IngestError> {
    let origin = find_origin(inp, sa_names, warnings)?;
    let mut fits = Vec::new();
    for (j, group) in line_groups {
        fits.push(fit_axis_line(inp, *j, group, &origin, rejects, warnings)?);
    }
    let second = fits.pop().ok_or_else(|| fatal("missing line".into()))?;
    let first = fits.pop().ok_or_else(|| fatal("missing line".into()))?;
    BaseFrame::build(
        origin,
        first,
        second,
        frame::model_direction(inp.machine, line_joints[0]),
        frame::model_direction(inp.machine, line_joints[1]),
        inp.opts.construction,
    )
    .map_err(fatal)
}

/// Section 5: the one origin point, measured with all axes at zero.
fn find_origin(inp: &Inputs, sa_names: &[String], warnings: &mut Vec<String>) -> Result<Vector3<f64>, IngestError> {
    let (located, opts) = (inp.located, inp.opts);
    let origins: Vec<usize> = (0..located.len()).filter(|&i| located.role[i] == Some(Role::Origin)).collect();
    let origin_idx = match origins.as_slice() {
        [] => {
            return Err(IngestError::FramePoint {
                prefix: opts.roles.origin.clone(),
                origin: true,
                message: format!(
                    "no origin point `{}` in {}: measure the SMR at the tool tip with all axes at zero and name it {}",
                    opts.roles.origin,
                    sa_names.join(", "),
                    opts.roles.origin
                ),
            });
        }
        [i] => *i,
        many => {
            let wh: Vec<String> =
                many.iter().map(|&i| located.get(i)).map(|l| format!("{} line {}", l.source, l.point.line)).collect();
            return Err(fatal(format!(
                "origin `{}` is measured more than once ({}): keep one",
                opts.roles.origin,
                wh.join(", ")
            )));
        }
    };
    match inp.index.row_of(located.get(origin_idx).key()) {
        Ok(r) if r.q.iter().any(|v| v.abs() > 1e-9) => {
            return Err(fatal(format!(
                "{}, line {}: the origin `{}` must be measured with all axes at zero, the log has {:?}",
                inp.index.name, r.line, r.id, r.q
            )));
        }
        Ok(_) => {}
        Err(_) => {
            warnings.push(format!("no axis-log row for the origin `{}`: all axes at zero assumed", opts.roles.origin))
        }
    }
    Ok(Vector3::from(located.points[origin_idx].xyz))
}

/// Section 6, one axis: the line of joint `j`'s points (group `group`), fitted
/// robustly; a point off it, moving another axis too, or measured twice is a reject.
fn fit_axis_line(
    inp: &Inputs,
    j: usize,
    group: &str,
    origin: &Vector3<f64>,
    rejects: &mut Vec<Reject>,
    warnings: &mut Vec<String>,
) -> Result<frame::LineFit, IngestError> {
    let (located, machine, opts, duplicate) = (inp.located, inp.machine, inp.opts, inp.duplicate);
    let jname = &machine.joints[j].name;
    let mut pts = Vec::new();
    let mut vals = Vec::new();
    let mut which = Vec::new();
    for (i, l) in located.iter().enumerate().filter(|(_, l)| l.role == Some(Role::Line(j))) {
        let reject = |reason: String| Reject {
            source: l.source.to_string(),
            line: Some(l.point.line),
            name: l.point.name.to_string(),
            reason,
        };
        if let Some(reason) = duplicate.get(&i) {
            rejects.push(reject(reason.clone()));
            continue;
        }
        match inp.index.row_of(l.key()) {
            Err(reason) => rejects.push(reject(reason)),
            Ok(r) => {
                let others: Vec<&str> = (0..machine.joints.len())
                    .filter(|&k| k != j && r.q[k].abs() > 1e-9)
                    .map(|k| machine.joints[k].name.as_str())
                    .collect();
                if others.is_empty() {
                    pts.push(Vector3::from(l.point.xyz));
                    vals.push(r.q[j]);
                    which.push(i);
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
    let (fit, outliers) = frame::fit_line_robust(jname, &pts, &vals).map_err(|e| IngestError::FramePoint {
        prefix: group.to_string(),
        origin: false,
        message: format!("{e} (group or prefix `{group}`): measure at least 3 points with {jname} moving alone"),
    })?;
    for o in outliers {
        let l = located.get(which[o.index]);
        rejects.push(Reject {
            source: l.source.to_string(),
            line: Some(l.point.line),
            name: l.point.name.to_string(),
            reason: format!(
                "line point {:.4} mm from the fitted line of axis {jname}, more than {:.4} mm ({:.1} times the line's scatter of {:.4} mm): the SMR moved or the point is not on this line; measure it again",
                o.distance_mm,
                o.threshold_mm,
                o.threshold_mm / o.sigma_mm,
                o.sigma_mm
            ),
        });
    }
    if let Some((d, limit)) = frame::origin_off_line(origin, &fit) {
        warnings.push(format!(
            "the origin `{}` is {d:.4} mm from the fitted line of axis {jname}, more than the {limit:.4} mm its and the line's uncertainty explain: at the zero pose it must lie on both lines; measure {} again with all axes at zero",
            opts.roles.origin, opts.roles.origin
        ));
    }
    Ok(fit)
}

/// Step 2 of [`ingest`]: every point with its role (a point whose name fits no role is
/// a reject, and stays among the points).
fn locate(
    parsed: Vec<(String, SaFile)>,
    roles: &Roles,
    line_groups: &[(usize, String)],
    rejects: &mut Vec<Reject>,
) -> LocatedPoints {
    let n: usize = parsed.iter().map(|(_, f)| f.points.len()).sum();
    let mut all = LocatedPoints {
        points: Vec::new(),
        file: Vec::with_capacity(n),
        sources: Vec::new(),
        role: Vec::with_capacity(n),
        key_len: Vec::with_capacity(n),
    };
    for (source, f) in parsed {
        let source: Arc<str> = source.into();
        for b in f.bad_lines {
            rejects.push(Reject {
                source: source.to_string(),
                line: Some(b.line),
                name: b.name.unwrap_or_default(),
                reason: b.reason,
            });
        }
        // the roles found side by side (a million names), the rejects in file order
        let roles_of: Vec<Result<(Role, usize), String>> =
            f.points.par_iter().map(|p| classify(p, roles, line_groups)).collect();
        let file = all.sources.len() as u32;
        for (p, role) in f.points.iter().zip(roles_of) {
            let (role, key_len) = match role {
                Ok((role, key_len)) => (Some(role), key_len),
                Err(reason) => {
                    rejects.push(Reject {
                        source: source.to_string(),
                        line: Some(p.line),
                        name: p.name.to_string(),
                        reason,
                    });
                    (None, p.name.len())
                }
            };
            all.file.push(file);
            all.role.push(role);
            all.key_len.push(key_len as u32);
        }
        all.sources.push(source);
        if all.points.is_empty() {
            all.points = f.points;
        } else {
            all.points.extend(f.points);
        }
    }
    all
}

/// Shards of the duplicate search (a few per core of this 2-core kind of machine).
const SHARDS: usize = 8;

/// Step 3 of [`ingest`]: points measured more than once, SA's renames included (never
/// a silent overwrite): each such point's index with the reason.
fn duplicates(located: &LocatedPoints) -> FastMap<usize, String> {
    let role_code = |r: Role| match r {
        Role::Origin => (0u8, 0usize),
        Role::Line(j) => (1, j),
        Role::Tip => (2, 0),
        Role::Retracted => (3, 0),
    };
    // Each key's first point and its clashes, in shards by the key's hash, built in
    // parallel: a key's points all fall in one shard, which reads them in file order,
    // so the result is that of one pass over the file.
    let hasher = foldhash::fast::FixedState::with_seed(0);
    let key_of = |i: usize| {
        let l = located.get(i);
        l.role.map(|r| (role_code(r), l.key()))
    };
    let shard_of = |k: &((u8, usize), &str)| (hasher.hash_one(k) % SHARDS as u64) as usize;
    let shard: Vec<u8> =
        (0..located.len()).into_par_iter().map(|i| key_of(i).map_or(u8::MAX, |k| shard_of(&k) as u8)).collect();
    type First<'k> = FastMap<((u8, usize), &'k str), usize>;
    let shards: Vec<(First, BTreeMap<usize, Vec<usize>>)> = (0..SHARDS)
        .into_par_iter()
        .map(|s| {
            let mut first_of: First = FastMap::with_capacity_and_hasher(located.len() / SHARDS, Default::default());
            let mut clashes: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
            for i in (0..located.len()).filter(|&i| shard[i] as usize == s) {
                let Some(k) = key_of(i) else { continue };
                match first_of.entry(k) {
                    std::collections::hash_map::Entry::Vacant(e) => {
                        e.insert(i);
                    }
                    std::collections::hash_map::Entry::Occupied(e) => {
                        clashes.entry(*e.get()).or_insert_with(|| vec![*e.get()]).push(i)
                    }
                }
            }
            (first_of, clashes)
        })
        .collect();
    let (firsts, shard_clashes): (Vec<First>, Vec<BTreeMap<usize, Vec<usize>>>) = shards.into_iter().unzip();
    let mut clashes: BTreeMap<usize, Vec<usize>> = shard_clashes.into_iter().flatten().collect();
    // SA's renames (`017*`, `017-2`) clash with the point of their base name
    let renamed =
        located.iter().enumerate().filter_map(|(i, l)| Some((i, (role_code(l.role?), renamed_base(l.key())?))));
    for (i, k) in renamed {
        if let Some(&base) = firsts[shard_of(&k)].get(&k) {
            let group = clashes.entry(base).or_insert_with(|| vec![base]);
            if !group.contains(&i) {
                group.push(i);
            }
        }
    }
    // located index -> why it cannot be used
    let mut duplicate: FastMap<usize, String> = FastMap::default();
    for idx in clashes.values() {
        let wh: Vec<String> = idx
            .iter()
            .map(|&i| {
                let l = located.get(i);
                format!("{} line {} (`{}`)", l.source, l.point.line, l.point.name)
            })
            .collect();
        let reason = format!("measured more than once: {}: keep one and delete or rename the others", wh.join(", "));
        for &i in idx {
            duplicate.insert(i, reason.clone());
        }
    }

    duplicate
}

/// The axis log's rows by pose id, and the ids logged more than once.
struct LogIndex<'a> {
    log: &'a AxisLog,
    /// the axis log's file name, the source of the rejects it alone causes
    name: &'a str,
    rows: FastMap<&'a str, usize>,
    repeated: FastMap<&'a str, Vec<usize>>,
}

impl<'a> LogIndex<'a> {
    fn new(log: &'a AxisLog, name: &'a str) -> LogIndex<'a> {
        let mut rows: FastMap<&str, usize> = FastMap::with_capacity_and_hasher(log.rows.len(), Default::default());
        let mut repeated: FastMap<&str, Vec<usize>> = FastMap::default();
        for (i, r) in log.rows.iter().enumerate() {
            if let Some(&first) = rows.get(r.id.as_str()) {
                repeated.entry(r.id.as_str()).or_insert_with(|| vec![first]).push(i);
            } else {
                rows.insert(r.id.as_str(), i);
            }
        }
        LogIndex { log, name, rows, repeated }
    }

    /// The row of pose `id`, found at `at` when its points were looked up (a second
    /// lookup of half a million ids costs a tenth of the pairing), or why there is
    /// none to use.
    fn row_at(&self, id: &str, at: Option<usize>) -> Result<&'a AxisRow, String> {
        match at {
            Some(i) if !self.repeated.contains_key(id) => Ok(&self.log.rows[i]),
            _ => self.row_of(id),
        }
    }

    /// The row of pose `id`, or why there is none to use.
    fn row_of(&self, id: &str) -> Result<&'a AxisRow, String> {
        if let Some(many) = self.repeated.get(id) {
            return Err(format!(
                "the axis log has {} rows `{id}` (lines {}): keep one",
                many.len(),
                many.iter().map(|&i| self.log.rows[i].line.to_string()).collect::<Vec<_>>().join(", ")
            ));
        }
        match self.rows.get(id) {
            None => Err(format!("no row `{id}` in the axis log: add it or remove the point")),
            Some(&i) => Ok(&self.log.rows[i]),
        }
    }
}

/// Step 7 of [`ingest`]: the poses, each a tip and its retracted tip and one axis-log
/// row; poses come in the axis log's order, then those not in it by name. A pose that
/// cannot be used is a reject; an axis-log row that no point measured too. Returns the
/// poses' logged sets, the poses, and the (measured, commanded) retraction of each pose
/// refused for it.
#[allow(clippy::type_complexity)]
fn pair_poses(
    inp: &Inputs,
    base: &BaseFrame,
    rejects: &mut Vec<Reject>,
) -> (Vec<Option<Set>>, Vec<PoseRow>, Vec<(f64, f64)>) {
    let (located, index, opts) = (inp.located, inp.index, inp.opts);
    // Each tip and retracted tip finds its axis-log row by name (one lookup per
    // point); poses come in the axis log's order, then those not in it by name.
    let mut tip_of_row: Vec<Option<usize>> = vec![None; index.log.rows.len()];
    let mut ret_of_row: Vec<Option<usize>> = vec![None; index.log.rows.len()];
    let mut row_measured = vec![false; index.log.rows.len()];
    let mut unlogged: BTreeMap<&str, (Option<usize>, Option<usize>)> = BTreeMap::new();
    // the lookups in parallel (a million points: random reads of a large map), the
    // assignments in file order
    let rows: Vec<Option<usize>> =
        (0..located.len()).into_par_iter().map(|i| index.rows.get(located.get(i).key()).copied()).collect();
    for (i, (l, &row)) in located.iter().zip(&rows).enumerate() {
        if let Some(r) = row {
            row_measured[r] = true;
        }
        let slot = match (l.role, row) {
            (Some(Role::Tip), Some(r)) => &mut tip_of_row[r],
            (Some(Role::Retracted), Some(r)) => &mut ret_of_row[r],
            (Some(Role::Tip), None) => &mut unlogged.entry(l.key()).or_default().0,
            (Some(Role::Retracted), None) => &mut unlogged.entry(l.key()).or_default().1,
            _ => continue,
        };
        slot.get_or_insert(i);
    }
    let in_log = (0..index.log.rows.len())
        .filter(|&r| tip_of_row[r].is_some() || ret_of_row[r].is_some())
        .map(|r| (index.log.rows[r].id.as_str(), tip_of_row[r], ret_of_row[r], Some(r)));
    let not_in_log = unlogged.iter().map(|(id, (t, r))| (*id, *t, *r, None));
    let entries: Vec<PoseEntry> = in_log.chain(not_in_log).collect();
    let mut poses = Vec::with_capacity(entries.len());
    let mut sets = Vec::with_capacity(entries.len());
    let mut retractions = Vec::new();
    for r in entries.par_iter().map(|&e| one_pose(inp, base, e)).collect::<Vec<_>>() {
        match r {
            Ok((set, p)) => {
                sets.push(set);
                poses.push(p);
            }
            Err((r, retraction)) => {
                rejects.push(r);
                retractions.extend(retraction);
            }
        }
    }
    // axis-log rows that no point measured
    for (r, _) in index.log.rows.iter().zip(&row_measured).filter(|(_, m)| !**m) {
        if r.id != opts.roles.origin {
            rejects.push(Reject {
                source: index.name.into(),
                line: Some(r.line),
                name: r.id.to_string(),
                reason: "axis-log row with no measured point: measure it or remove the row".into(),
            });
        }
    }
    (sets, poses, retractions)
}

/// A pose's id, its tip and retracted tip (indices of located points) and its
/// axis-log row where the log has it.
type PoseEntry<'a> = (&'a str, Option<usize>, Option<usize>, Option<usize>);

/// A pose refused, and for its retraction (measured, commanded): when every pose is
/// refused so, their ratio tells a wrong length unit.
type Refused = (Reject, Option<(f64, f64)>);

/// One pose of [`pair_poses`]: its tip `ti` and retracted tip `ri` (indices of
/// located points) and its axis-log row `at`, or why it cannot be used.
// Long: the checks of one pose, in the order of their rejects.
fn one_pose(inp: &Inputs, base: &BaseFrame, (id, ti, ri, at): PoseEntry) -> Result<(Option<Set>, PoseRow), Refused> {
    let (located, index, duplicate, machine, opts) = (inp.located, inp.index, inp.duplicate, inp.machine, inp.opts);
    let t = ti.map(|i| located.get(i));
    let r = ri.map(|i| located.get(i));
    let reject = |reason: String| {
        let any = t.or(r);
        let r = Reject {
            source: any.map(|l| l.source.to_string()).unwrap_or_default(),
            line: any.map(|l| l.point.line),
            name: id.to_string(),
            reason,
        };
        (r, None)
    };
    let dup =
        if duplicate.is_empty() { None } else { [ti, ri].iter().flatten().find_map(|i| duplicate.get(i)).cloned() };
    if let Some(reason) = dup {
        return Err(reject(reason));
    }
    let (t, r) = match (t, r) {
        (Some(t), Some(r)) => (t, r),
        (Some(_), None) => {
            return Err(reject(format!(
                "tip without retracted tip: measure `{id}` again after retracting the spindle ({} group)",
                opts.roles.retracted
            )));
        }
        (None, _) => {
            return Err(reject(format!(
                "retracted tip without tip: the tip of `{id}` ({} group) is missing",
                opts.roles.tip
            )));
        }
    };
    let row = match index.row_at(id, at) {
        Ok(row) => row,
        Err(reason) => {
            return Err(reject(reason));
        }
    };
    if let Some(k) = (0..machine.joints.len()).find(|&k| {
        let (lo, hi) = machine.joints[k].range;
        row.q[k] < lo - 1e-9 || row.q[k] > hi + 1e-9
    }) {
        let jt = &machine.joints[k];
        return Err(reject(format!(
            "axis-log line {}: {} = {} is outside the axis range {}..{}",
            row.line, jt.name, row.q[k], jt.range.0, jt.range.1
        )));
    }
    let p = Vector3::from(t.point.xyz);
    let pr = Vector3::from(r.point.xyz);
    let d = pr - p;
    let measured = d.norm();
    if let Some(c) = row.retract
        && !((measured - c).abs() <= opts.retract_tolerance_mm)
    {
        let (r, _) = reject(format!(
            "measured retraction {measured:.3} mm differs from the commanded {c:.3} mm by more than {} mm: the spindle or the SMR moved",
            opts.retract_tolerance_mm
        ));
        return Err((r, Some((measured, c))));
    }
    if measured < 1e-6 {
        return Err(reject("tip and retracted tip coincide: no tool axis".into()));
    }
    let xyz = base.to_base(&p);
    let ijk = base.dir_to_base(&d).normalize();
    Ok((
        row.set,
        PoseRow {
            pose: id.into(),
            source: t.source.clone(),
            line: t.point.line,
            set: Set::Identify,
            q: row.q.clone(),
            xyz: xyz.into(),
            ijk: ijk.into(),
            retract_measured: measured,
            retract_commanded: row.retract,
            env: None,
            std: None,
            rot: None,
        },
    ))
}

/// The first five names, and how many more.
fn first_few(names: &[String]) -> String {
    let mut s = names.iter().take(5).map(|n| crate::text::shown(n)).collect::<Vec<_>>().join(", ");
    if names.len() > 5 {
        s += &format!(" and {} more", names.len() - 5);
    }
    s
}

/// Step 8 of [`ingest`]: identify / verify as logged, else a seeded split.
fn split(
    mut sets: Vec<Option<Set>>,
    poses: &mut [PoseRow],
    has_set_column: bool,
    opts: &IngestOptions,
    warnings: &mut Vec<String>,
) {
    // a standard's test poses (ISO 9283 cycles, ISO 230-2 runs) are judged, not fitted
    let mut logged_identify = Vec::new();
    for (set, p) in sets.iter_mut().zip(poses.iter()) {
        if crate::accuracy::TestPose::parse(&p.pose).is_some() {
            if *set == Some(Set::Identify) {
                logged_identify.push(p.pose.to_string());
            }
            *set = Some(Set::Verify);
        }
    }
    if !logged_identify.is_empty() {
        warnings.push(format!(
            "{} logged as identify, named as ISO 9283 or ISO 230-2 test poses ({}): held for verification, where their standard judges them (rename them to fit them)",
            crate::text::count(logged_identify.len(), "pose", "poses"),
            first_few(&logged_identify)
        ));
    }
    let unassigned: Vec<usize> = (0..sets.len()).filter(|&i| sets[i].is_none()).collect();
    let n_verify = (unassigned.len() as f64 * opts.verify_fraction).round() as usize;
    let mut shuffled = unassigned.clone();
    shuffled.shuffle(&mut crate::rng::stream(opts.seed, crate::rng::streams::SPLIT));
    let verify: FastSet<usize> = shuffled.into_iter().take(n_verify).collect();
    // the sets written into the poses in place
    for (i, (set, p)) in sets.iter().zip(poses.iter_mut()).enumerate() {
        p.set = set.unwrap_or(if verify.contains(&i) { Set::Verify } else { Set::Identify });
    }
    if !unassigned.is_empty() && has_set_column {
        warnings.push(format!("{} poses have no set in the axis log: split with seed {}", unassigned.len(), opts.seed));
    }
}
