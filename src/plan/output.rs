//! A plan's files: `plan.csv` (an axes.csv as ingest reads it, written by the
//! project's axes.csv writer), `plan.parquet` (the same rows with their order),
//! `plan.json` (the criterion, predicted stds, indices, the curve) and, for machines
//! whose joints are G-code axes, `plan.nc` (the program the machine runs).

use super::build::Built;
use crate::dataset::Set;
use crate::machine::{JointKind, Machine};
use crate::nc::{Block, Dialect};
use crate::simulate::AxisRow;
use polars::prelude::*;
use std::path::Path;

/// The plan's poses as axis rows: `P001..` identify poses in the order of measurement,
/// then `V001..` verify poses. `retract`: the spindle retraction of P' (None for
/// positions only).
pub fn rows(built: &Built, retract: Option<f64>) -> Vec<AxisRow> {
    let named = |prefix: &str, qs: &[Vec<f64>], set: Set| -> Vec<AxisRow> {
        qs.iter()
            .enumerate()
            .map(|(k, q)| AxisRow { id: format!("{prefix}{:03}", k + 1), q: q.clone(), retract, set: Some(set) })
            .collect()
    };
    let mut r = named("P", &built.identify, Set::Identify);
    r.extend(named("V", &built.verify, Set::Verify));
    r
}

/// `plan.parquet`: a row per pose with its place in the session (`sequence`), the
/// joint columns as in plan.csv, the retraction and the set.
pub fn frame(machine: &Machine, rows: &[AxisRow]) -> PolarsResult<DataFrame> {
    let mut cols = vec![
        Column::new("sequence".into(), (1..=rows.len() as u32).collect::<Vec<u32>>()),
        Column::new("pose".into(), rows.iter().map(|r| r.id.as_str()).collect::<Vec<_>>()),
    ];
    for j in machine.axis_column_order() {
        let jt = &machine.joints[j];
        let name = format!("{}[{}]", jt.name, jt.kind.unit().as_str());
        cols.push(Column::new(name.into(), rows.iter().map(|r| r.q[j]).collect::<Vec<f64>>()));
    }
    cols.push(Column::new("retract[mm]".into(), rows.iter().map(|r| r.retract).collect::<Vec<Option<f64>>>()));
    cols.push(Column::new("set".into(), rows.iter().map(|r| r.set.map_or("", Set::as_str)).collect::<Vec<_>>()));
    DataFrame::new(rows.len(), cols)
}

/// What the plan's poses will scatter by with the tips' noise (see [`Built`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScatterJson {
    pub about: String,
    #[serde(deserialize_with = "crate::dataset::json::f64s_or_nan")]
    pub target_std: Vec<f64>,
    pub planned_std: Option<Vec<f64>>,
    pub random_std: Option<Vec<f64>>,
    pub planned_max_ratio: Option<f64>,
    pub random_max_ratio: Option<f64>,
}

/// One plan tried in the search for the fewest poses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SearchPoint {
    pub poses: usize,
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub max_ratio: f64,
}

/// `plan.json`: the plan's criterion, target, predicted stds, indices and curve,
/// written whole and read back as this struct, its schema checked (a damaged or older
/// file is a data error that names it).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlanJson {
    pub schema: u32,
    /// meta version and git commit.
    pub written_by: String,
    pub machine: String,
    pub criterion: super::Criterion,
    pub poses: usize,
    pub poses_asked: Option<usize>,
    pub verify: usize,
    pub candidates: usize,
    pub candidates_unreachable_by_plan_nc: usize,
    pub seed: u64,
    /// How the target was set, in words.
    pub target: String,
    pub parameters: Vec<String>,
    pub held: Vec<String>,
    pub positions_only: bool,
    /// The std asked per parameter (`null`: none asked).
    #[serde(deserialize_with = "crate::dataset::json::f64s_or_nan")]
    pub target_std: Vec<f64>,
    #[serde(deserialize_with = "crate::dataset::json::f64s_or_nan")]
    pub planned_std: Vec<f64>,
    pub random_std: Option<Vec<f64>>,
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub planned_max_ratio: f64,
    pub random_max_ratio: Option<f64>,
    pub scatter: ScatterJson,
    pub planned_indices: super::Indices,
    pub random_indices: super::Indices,
    pub exchanges: usize,
    pub travel_time_s: f64,
    pub travel_time_unsequenced_s: f64,
    pub curve: Vec<super::build::CurvePoint>,
    pub search: Vec<SearchPoint>,
}

/// The words plan.json gives the scatter.
const SCATTER_ABOUT: &str = "what the identified values will scatter by when the tracker measures P and P' with the position sigmas each (the sandwich of the fit's weighting with that noise; the fit's std_cluster)";

impl PlanJson {
    pub fn of(built: &Built, verify: usize, poses_asked: Option<usize>) -> PlanJson {
        PlanJson {
            schema: crate::dataset::SCHEMA,
            written_by: crate::dataset::writer(),
            machine: built.machine.clone(),
            criterion: built.criterion,
            poses: built.identify.len(),
            poses_asked,
            verify,
            candidates: built.candidates,
            candidates_unreachable_by_plan_nc: built.unreachable,
            seed: built.seed,
            target: built.target.clone(),
            parameters: built.names.clone(),
            held: built.held.clone(),
            positions_only: built.positions_only,
            target_std: built.target_std.clone(),
            planned_std: built.planned_std.clone(),
            random_std: built.random_std.clone(),
            planned_max_ratio: built.planned_max_ratio,
            random_max_ratio: built.random_max_ratio,
            scatter: ScatterJson {
                about: SCATTER_ABOUT.into(),
                target_std: built.scatter_target.clone(),
                planned_std: built.scatter_std.clone(),
                random_std: built.scatter_random_std.clone(),
                planned_max_ratio: built.scatter_max_ratio,
                random_max_ratio: built.scatter_random_max_ratio,
            },
            planned_indices: built.planned_indices,
            random_indices: built.random_indices,
            exchanges: built.exchanges,
            travel_time_s: built.travel_time_s,
            travel_time_unsequenced_s: built.travel_time_unsequenced_s,
            curve: built.curve.clone(),
            search: built.search.iter().map(|&(poses, max_ratio)| SearchPoint { poses, max_ratio }).collect(),
        }
    }

    /// Read a plan folder's plan.json, its schema checked.
    pub fn read(path: &Path) -> anyhow::Result<PlanJson> {
        crate::dataset::json::read(path, "plan", |p: &PlanJson| p.schema)
    }
}

/// G-code axis letters a joint may be named.
pub const LETTERS: [&str; 9] = ["X", "Y", "Z", "A", "B", "C", "U", "V", "W"];

#[derive(Debug, thiserror::Error)]
pub enum NcError {
    #[error("plan.nc: joint {0} of {1} is not a G-code axis (X, Y, Z, A, B, C, U, V, W): leave out --nc")]
    NotAnAxis(String, String),
    #[error(
        "plan.nc: the prismatic axes of {0} cannot move the tip along the tool axis at pose {1} (fewer than three independent linear axes): measure P' another way, or leave out --nc"
    )]
    NoRetraction(String, String),
    #[error(
        "plan.nc: retracting {retract} mm at pose {pose} takes {joint} to {value:.3}, outside its range {lo}..{hi}: lower --retract"
    )]
    OutOfRange { retract: f64, pose: String, joint: String, value: f64, lo: f64, hi: f64 },
}

impl crate::error::Classified for NcError {
    fn kind(&self) -> crate::error::Kind {
        match self {
            NcError::NotAnAxis(..) | NcError::NoRetraction(..) | NcError::OutOfRange { .. } => crate::error::Kind::Data,
        }
    }
}

/// `plan.nc`: moves in machine coordinates to each pose, a dwell for the tracker, and
/// where the tool axis is measured the retraction to P' with its dwell, in `dialect`.
/// The feed is the slowest linear axis' speed (mm/min).
/// Whether plan.nc can name `machine`'s joints (G-code axes), or why not.
pub fn nc_axes(machine: &Machine) -> Result<(), NcError> {
    match machine.joints.iter().find(|j| !LETTERS.contains(&j.name.as_str())) {
        Some(j) => Err(NcError::NotAnAxis(j.name.clone(), machine.name.clone())),
        None => Ok(()),
    }
}

pub fn nc(
    machine: &Machine,
    rows: &[AxisRow],
    speeds: &[f64],
    dwell_s: f64,
    dialect: Dialect,
    header: &str,
) -> Result<String, NcError> {
    let order = machine.axis_column_order();
    nc_axes(machine)?;
    let feed = (0..machine.joints.len())
        .filter(|&j| machine.joints[j].kind == JointKind::Prismatic)
        .map(|j| speeds[j] * 60.0)
        .fold(f64::INFINITY, f64::min);
    let feed = if feed.is_finite() { feed } else { 1000.0 };
    let words =
        |q: &[f64]| -> Vec<(String, f64)> { order.iter().map(|&j| (machine.joints[j].name.clone(), q[j])).collect() };
    let chain = crate::kinematics::Chain::new(machine, &machine.nominal());
    let mut blocks = vec![Block::Comment(format!(
        "each pose: move, dwell {dwell_s} s for the tracker; P' is the tip retracted along the tool axis. The values are machine axis positions"
    ))];
    for row in rows {
        blocks.push(Block::Comment(format!("{} {}", row.id, row.set.map_or("", Set::as_str))));
        blocks.push(Block::Move(words(&row.q), feed));
        blocks.push(Block::Dwell(dwell_s));
        if let Some(r) = row.retract {
            let q = super::retracted(machine, &chain, &row.q, r)
                .ok_or_else(|| NcError::NoRetraction(machine.name.clone(), row.id.clone()))?;
            for (j, jt) in machine.joints.iter().enumerate() {
                let (lo, hi) = jt.range;
                if !(lo - 1e-9..=hi + 1e-9).contains(&q[j]) {
                    return Err(NcError::OutOfRange {
                        retract: r,
                        pose: row.id.clone(),
                        joint: jt.name.clone(),
                        value: q[j],
                        lo,
                        hi,
                    });
                }
            }
            blocks.push(Block::Comment(format!("{}' retracted {r} mm", row.id)));
            blocks.push(Block::Move(words(&q), feed));
            blocks.push(Block::Dwell(dwell_s));
        }
    }
    Ok(crate::nc::program(dialect, "PLAN", header, &blocks))
}

/// Writes plan.csv, plan.parquet and plan.json into `dir` (and `nc` as plan.nc), each
/// through a temporary file.
pub fn write(dir: &Path, machine: &Machine, rows: &[AxisRow], json: &PlanJson, nc: Option<&str>) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    crate::atomic::write(&dir.join("plan.csv"), &crate::simulate::sa_writer::axes_csv(machine, rows))?;
    crate::table::write_parquet(&dir.join("plan.parquet"), &mut frame(machine, rows)?)?;
    match nc {
        Some(nc) => crate::atomic::write(&dir.join("plan.nc"), nc.as_bytes())?,
        // an earlier plan's program must not pass for this one's
        None => match std::fs::remove_file(dir.join("plan.nc")) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e.into()),
            _ => {}
        },
    }
    // plan.json last: a reader that finds it finds the plan's other files
    crate::atomic::write(&dir.join("plan.json"), crate::dataset::json::to_string(json)?.as_bytes())?;
    Ok(())
}
