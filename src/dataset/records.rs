//! What ingest writes and every later stage reads: `poses.parquet` (one row per
//! accepted pose), `points.parquet` (every raw point, in the tracker and the base
//! frame) and `rejects.parquet` (everything not used, with the reason). The column
//! names are a contract users script against.

use crate::error::DataError;
use crate::machine::Machine;
use crate::table;
use polars::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// Which set a pose belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Set {
    Identify,
    Verify,
}

impl Set {
    pub fn as_str(self) -> &'static str {
        match self {
            Set::Identify => "identify",
            Set::Verify => "verify",
        }
    }
}

/// The role of a raw point in the session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointRole {
    Origin,
    /// The line of the joint with this index.
    Line(usize),
    Tip,
    Retracted,
}

impl PointRole {
    pub fn as_str(self) -> &'static str {
        match self {
            PointRole::Origin => "origin",
            PointRole::Line(_) => "line",
            PointRole::Tip => "tip",
            PointRole::Retracted => "retracted",
        }
    }
}

/// One accepted pose, as `poses.parquet` holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRow {
    pub pose: compact_str::CompactString,
    /// The input and line of the pose's tip point, for messages and rejects.
    pub source: Arc<str>,
    pub line: usize,
    pub set: Set,
    /// Joint values in chain order (mm, deg).
    pub q: Vec<f64>,
    /// Measured TCP position in the base frame (mm).
    pub xyz: [f64; 3],
    /// Measured tool axis in the base frame (unit vector).
    pub ijk: [f64; 3],
    pub retract_measured: f64,
    pub retract_commanded: Option<f64>,
    /// Temperature (C), pressure (hPa), humidity (%) at the tip, when a tracker log
    /// carries them.
    pub env: Option<[f64; 3]>,
    /// The measurement's own std of x y z (mm), where the data gives one.
    pub std: Option<[f64; 3]>,
    /// The measured orientation as a rotation vector (rad, base frame), where a 6-DoF
    /// probe measures it and the session fits it.
    pub rot: Option<[f64; 3]>,
}

impl PoseRow {
    /// The measured pose `[x y z i j k]`.
    pub fn y(&self) -> [f64; 6] {
        [self.xyz[0], self.xyz[1], self.xyz[2], self.ijk[0], self.ijk[1], self.ijk[2]]
    }
}

/// Every raw point, as `points.parquet` holds it.
#[derive(Debug, Clone)]
pub struct PointRow {
    pub source: Arc<str>,
    pub line: usize,
    pub collection: Option<Arc<str>>,
    pub group: Option<Arc<str>>,
    pub name: compact_str::CompactString,
    pub role: Option<PointRole>,
    pub tracker: [f64; 3],
    pub base: [f64; 3],
}

/// An input that was not used, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Reject {
    pub source: String,
    pub line: Option<usize>,
    pub name: String,
    pub reason: String,
}

/// Which stage rejected an input: `ingest` (a bad line, an unpaired point) or `fit`
/// (a gross error found by the identification).
pub const STAGE_INGEST: &str = "ingest";
pub const STAGE_FIT: &str = "fit";

pub const POSE_COLUMNS: [&str; 7] = ["x", "y", "z", "i", "j", "k", "retract_measured"];
pub const ENV_COLUMNS: [&str; 3] = ["temperature_c", "pressure_hpa", "humidity_pct"];
/// The measurement's own std per component (mm; null where the data has none).
pub const STD_COLUMNS: [&str; 3] = ["std_x", "std_y", "std_z"];
/// The measured orientation as a rotation vector (rad; null where none is measured).
pub const ROT_COLUMNS: [&str; 3] = ["rot_x", "rot_y", "rot_z"];
pub const POINT_COORDS: [&str; 6] = ["tracker_x", "tracker_y", "tracker_z", "base_x", "base_y", "base_z"];

// The frames are built column by column in one pass over the rows: a million rows
// read once, not once per column.

pub fn poses_frame(machine: &Machine, p: &[PoseRow]) -> PolarsResult<DataFrame> {
    let order = machine.axis_column_order();
    let n = p.len();
    let mut pose = Vec::with_capacity(n);
    let mut source = Vec::with_capacity(n);
    let mut line = Vec::with_capacity(n);
    let mut set = Vec::with_capacity(n);
    let mut q: Vec<Vec<f64>> = vec![Vec::with_capacity(n); order.len()];
    let mut v: [Vec<f64>; 7] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut commanded = Vec::with_capacity(n);
    for r in p {
        pose.push(r.pose.as_str());
        source.push(r.source.as_ref());
        line.push(r.line as u64);
        set.push(r.set.as_str());
        for (c, &j) in q.iter_mut().zip(&order) {
            c.push(r.q[j]);
        }
        for k in 0..3 {
            v[k].push(r.xyz[k]);
            v[3 + k].push(r.ijk[k]);
        }
        v[6].push(r.retract_measured);
        commanded.push(r.retract_commanded);
    }
    let mut cols = vec![Column::new("pose".into(), pose), Column::new("set".into(), set)];
    for (c, &j) in q.into_iter().zip(&order) {
        cols.push(Column::new(machine.joints[j].name.as_str().into(), c));
    }
    for (c, name) in v.into_iter().zip(POSE_COLUMNS) {
        cols.push(Column::new(name.into(), c));
    }
    cols.push(Column::new("retract_commanded".into(), commanded));
    cols.push(Column::new("source".into(), source));
    cols.push(Column::new("line".into(), line));
    for (k, name) in ENV_COLUMNS.iter().enumerate() {
        let v: Vec<Option<f64>> = p.iter().map(|r| r.env.map(|e| e[k]).filter(|x| x.is_finite())).collect();
        cols.push(Column::new((*name).into(), v));
    }
    for (k, name) in STD_COLUMNS.iter().enumerate() {
        let v: Vec<Option<f64>> = p.iter().map(|r| r.std.map(|e| e[k])).collect();
        cols.push(Column::new((*name).into(), v));
    }
    for (k, name) in ROT_COLUMNS.iter().enumerate() {
        let v: Vec<Option<f64>> = p.iter().map(|r| r.rot.map(|e| e[k])).collect();
        cols.push(Column::new((*name).into(), v));
    }
    DataFrame::new(n, cols)
}

/// The poses of `poses.parquet`, joint values in the machine's chain order.
pub fn read_poses(path: &Path, machine: &Machine) -> anyhow::Result<Vec<PoseRow>> {
    let df = table::read_parquet(path)?;
    let pose = table::str_column(&df, "pose", path)?;
    let set = table::str_column(&df, "set", path)?;
    let q: Vec<Vec<f64>> =
        machine.joints.iter().map(|j| table::f64_column(&df, &j.name, path)).collect::<anyhow::Result<_>>()?;
    let v: Vec<Vec<f64>> =
        POSE_COLUMNS.iter().map(|c| table::f64_column(&df, c, path)).collect::<anyhow::Result<_>>()?;
    let commanded = table::f64_column(&df, "retract_commanded", path)?;
    let sources = table::str_column(&df, "source", path)?;
    let lines = table::f64_column(&df, "line", path)?;
    let env: Vec<Vec<f64>> =
        ENV_COLUMNS.iter().map(|c| table::f64_column(&df, c, path)).collect::<anyhow::Result<_>>()?;
    // (datasets ingested before the std and rotation columns have none)
    let optional = |names: [&str; 3]| -> anyhow::Result<Vec<Vec<f64>>> {
        if df.column(names[0]).is_ok() {
            names.iter().map(|c| table::f64_column(&df, c, path)).collect()
        } else {
            Ok(vec![vec![f64::NAN; pose.len()]; 3])
        }
    };
    let std = optional(STD_COLUMNS)?;
    let rot = optional(ROT_COLUMNS)?;
    let mut out = Vec::with_capacity(pose.len());
    for (r, (name, set)) in pose.into_iter().zip(set).enumerate() {
        let set = match set.as_str() {
            "identify" => Set::Identify,
            "verify" => Set::Verify,
            other => {
                return Err(DataError(format!(
                    "{}, row {}: set `{other}` is neither identify nor verify: run `meta ingest` again",
                    path.display(),
                    r + 1
                ))
                .into());
            }
        };
        let row = PoseRow {
            pose: name.as_str().into(),
            source: sources[r].as_str().into(),
            line: if lines[r].is_finite() { lines[r] as usize } else { 0 },
            set,
            q: q.iter().map(|c| c[r]).collect(),
            xyz: [v[0][r], v[1][r], v[2][r]],
            ijk: [v[3][r], v[4][r], v[5][r]],
            retract_measured: v[6][r],
            retract_commanded: commanded[r].is_finite().then_some(commanded[r]),
            env: env.iter().any(|c| c[r].is_finite()).then(|| [env[0][r], env[1][r], env[2][r]]),
            std: std.iter().all(|c| c[r].is_finite()).then(|| [std[0][r], std[1][r], std[2][r]]),
            rot: rot.iter().all(|c| c[r].is_finite()).then(|| [rot[0][r], rot[1][r], rot[2][r]]),
        };
        if row.q.iter().chain(row.y().iter()).any(|v| !v.is_finite()) {
            return Err(DataError(format!(
                "{}, row {} (pose `{name}`): a value is missing or not finite: run `meta ingest` again",
                path.display(),
                r + 1
            ))
            .into());
        }
        out.push(row);
    }
    // a pose twice would count twice in the fit: the table is not the ingest's
    let mut seen = std::collections::HashMap::with_capacity(out.len());
    for (r, p) in out.iter().enumerate() {
        if let Some(first) = seen.insert(p.pose.as_str(), r) {
            return Err(DataError(format!(
                "{}: pose `{}` is in rows {} and {}: a pose is one row; run `meta ingest` again",
                path.display(),
                p.pose,
                first + 1,
                r + 1
            ))
            .into());
        }
    }
    Ok(out)
}

pub fn points_frame(p: &[PointRow]) -> PolarsResult<DataFrame> {
    let n = p.len();
    let mut source = Vec::with_capacity(n);
    let mut line = Vec::with_capacity(n);
    let mut collection = Vec::with_capacity(n);
    let mut group = Vec::with_capacity(n);
    let mut name = Vec::with_capacity(n);
    let mut role = Vec::with_capacity(n);
    let mut v: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(n));
    for r in p {
        source.push(r.source.as_ref());
        line.push(r.line as u64);
        collection.push(r.collection.as_deref());
        group.push(r.group.as_deref());
        name.push(r.name.as_str());
        role.push(r.role.map(|x| x.as_str()));
        for k in 0..3 {
            v[k].push(r.tracker[k]);
            v[3 + k].push(r.base[k]);
        }
    }
    let mut cols = vec![
        Column::new("source".into(), source),
        Column::new("line".into(), line),
        Column::new("collection".into(), collection),
        Column::new("group".into(), group),
        Column::new("name".into(), name),
        Column::new("role".into(), role),
    ];
    for (c, n) in v.into_iter().zip(POINT_COORDS) {
        cols.push(Column::new(n.into(), c));
    }
    DataFrame::new(n, cols)
}

pub fn rejects_frame(r: &[Reject]) -> PolarsResult<DataFrame> {
    rejects_frame_staged(&r.iter().map(|x| (STAGE_INGEST, x.clone())).collect::<Vec<_>>())
}

/// Rejects with the stage that made each.
pub fn rejects_frame_staged(rows: &[(&str, Reject)]) -> PolarsResult<DataFrame> {
    let r: Vec<&Reject> = rows.iter().map(|(_, x)| x).collect();
    DataFrame::new(
        r.len(),
        vec![
            Column::new("stage".into(), rows.iter().map(|(s, _)| *s).collect::<Vec<_>>()),
            Column::new("source".into(), r.iter().map(|x| x.source.clone()).collect::<Vec<_>>()),
            Column::new("line".into(), r.iter().map(|x| x.line.map(|l| l as u64)).collect::<Vec<_>>()),
            Column::new("name".into(), r.iter().map(|x| x.name.clone()).collect::<Vec<_>>()),
            Column::new("reason".into(), r.iter().map(|x| x.reason.clone()).collect::<Vec<_>>()),
        ],
    )
}

pub fn read_rejects(path: &Path) -> anyhow::Result<Vec<Reject>> {
    Ok(read_rejects_staged(path)?.into_iter().map(|(_, r)| r).collect())
}

/// Rejects with the stage that made each.
pub fn read_rejects_staged(path: &Path) -> anyhow::Result<Vec<(String, Reject)>> {
    let df = table::read_parquet(path)?;
    let lines = table::f64_column(&df, "line", path)?;
    let stage = table::str_column(&df, "stage", path)?;
    let (src, nm, why) = (
        table::str_column(&df, "source", path)?,
        table::str_column(&df, "name", path)?,
        table::str_column(&df, "reason", path)?,
    );
    Ok((0..df.height())
        .map(|r| {
            (
                stage[r].clone(),
                Reject {
                    source: src[r].clone(),
                    line: lines[r].is_finite().then_some(lines[r] as usize),
                    name: nm[r].clone(),
                    reason: why[r].clone(),
                },
            )
        })
        .collect())
}
