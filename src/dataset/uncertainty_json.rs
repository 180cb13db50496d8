//! `uncertainty.json`: the uncertainty budget of the identified parameters (GUM,
//! JCGM 100), the corrected model's TCP uncertainty over the workspace
//! (`tcp_map.parquet` holds every point), the ISO 14253-1 decisions where a tolerance
//! is set, and the Monte Carlo check (JCGM 101) where `meta uncertainty` ran it.

use super::json::f64_or_nan;
use std::collections::BTreeMap;
use std::path::Path;

pub const UNCERTAINTY: &str = "uncertainty.json";
pub const TCP_MAP: &str = "tcp_map.parquet";

/// One input of the budget.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EntryJson {
    pub name: String,
    /// "A" or "B" (GUM).
    pub kind: String,
    pub included: bool,
    pub basis: String,
    /// The input's standard uncertainty where it is one number, and its unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_u: Option<(f64, String)>,
}

/// One parameter's line of the budget (its unit: mm or deg).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParameterU {
    pub name: String,
    pub unit: String,
    pub value: f64,
    /// Combined standard uncertainty.
    #[serde(deserialize_with = "f64_or_nan")]
    pub u_c: f64,
    /// Expanded uncertainty, k = 2.
    #[serde(rename = "U", deserialize_with = "f64_or_nan")]
    pub expanded: f64,
    /// Each included entry's standard uncertainty of this parameter.
    pub contributions: BTreeMap<String, f64>,
    /// The change to 20 °C (not applied), where the temperature is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction_to_20c: Option<f64>,
}

/// Where the corrected model's TCP is least certain.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TcpSummary {
    pub points: usize,
    /// How the points were chosen.
    pub sampling: String,
    /// The largest expanded uncertainty (k = 2) along the worst direction (mm).
    #[serde(rename = "max_U_mm")]
    pub max_u_mm: f64,
    pub max_at_joints: Vec<f64>,
    pub max_at_mm: [f64; 3],
    #[serde(rename = "median_U_mm")]
    pub median_u_mm: f64,
    /// The same at the measured identify poses (largest).
    #[serde(rename = "max_U_at_measured_mm")]
    pub max_u_at_measured_mm: f64,
}

/// One toleranced figure's decision (ISO 14253-1).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FigureDecision {
    /// `volumetric` (3-D distance) or `axis` (each of x, y, z).
    pub figure: String,
    pub limit_mm: f64,
    /// The largest measured error over the verify poses (mm).
    pub value_mm: f64,
    /// The expanded uncertainty (k = 2) at the deciding pose (mm).
    #[serde(rename = "U_mm")]
    pub expanded_mm: f64,
    /// The pose that decides: the largest error plus U, or minus U for a failure.
    pub pose: String,
    pub decision: crate::accuracy::Decision,
    /// Poses that conform, are not proven, do not conform.
    pub poses: [usize; 3],
    /// Each verify pose's check (for `axis`, its axis of largest error + U).
    pub checks: Vec<PoseCheck>,
}

/// One verify pose's measured error and its U (k = 2).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseCheck {
    pub pose: String,
    pub value_mm: f64,
    #[serde(rename = "U_mm")]
    pub expanded_mm: f64,
}

/// The decisions of every toleranced figure, and the machine's.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Conformity {
    pub rule: String,
    pub figures: Vec<FigureDecision>,
    pub decision: crate::accuracy::Decision,
}

/// The Monte Carlo check of one parameter (JCGM 101): its probabilistically
/// symmetric coverage interval (95.45 %, that of k = 2) beside GUM's `value ± U`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct McParameter {
    pub name: String,
    pub low: f64,
    pub high: f64,
    /// Half the interval's width: Monte Carlo's U.
    #[serde(rename = "U")]
    pub expanded: f64,
    /// Monte Carlo's U over GUM's.
    pub ratio: f64,
    /// Both interval ends within the numerical tolerance of GUM's (JCGM 101 8.2).
    pub agrees: bool,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MonteCarloJson {
    pub draws: usize,
    pub converged: usize,
    pub seed: u64,
    /// The tolerance δ of each comparison, relative to GUM's u (half a unit of the
    /// second significant digit of u).
    pub tolerance_rule: String,
    pub parameters: Vec<McParameter>,
    /// The TCP map's largest U: Monte Carlo's and GUM's, at the same point.
    #[serde(rename = "tcp_max_U_mm")]
    pub tcp_max_u_mm: f64,
    #[serde(rename = "tcp_max_U_gum_mm")]
    pub tcp_max_u_gum_mm: f64,
    /// Every parameter's U and the map's maximum within 10 % of GUM's.
    pub within_10_pct: bool,
    pub statement: String,
    /// Each map point's U by Monte Carlo (in tcp_map.parquet, `U_mc_mm`).
    #[serde(skip)]
    pub tcp_u: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UncertaintyJson {
    pub schema: u32,
    pub written_by: String,
    pub method: String,
    pub coverage_factor: f64,
    pub entries: Vec<EntryJson>,
    pub parameters: Vec<ParameterU>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature_c: Option<f64>,
    pub tcp: TcpSummary,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conformity: Option<Conformity>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monte_carlo: Option<MonteCarloJson>,
}

pub fn read(path: &Path) -> anyhow::Result<UncertaintyJson> {
    super::json::read(path, "fit", |f: &UncertaintyJson| f.schema)
}

/// One point of `tcp_map.parquet`: the joints, the corrected model's TCP, its
/// standard uncertainty per base axis and its expanded uncertainty (k = 2) along the
/// worst direction; and Monte Carlo's along the same direction, where it ran.
#[derive(Debug, Clone, PartialEq)]
pub struct TcpRow {
    pub q: Vec<f64>,
    pub position: [f64; 3],
    pub u: [f64; 3],
    pub expanded: f64,
    pub expanded_mc: Option<f64>,
}

/// The column of Monte Carlo's U, where `meta uncertainty` ran.
const TCP_MC_COLUMN: &str = "U_mc_mm";

const TCP_COLUMNS: [&str; 7] = ["x_mm", "y_mm", "z_mm", "u_x_mm", "u_y_mm", "u_z_mm", "U_mm"];

/// The map as a table: a column per joint (its name), then [`TCP_COLUMNS`].
pub fn tcp_map_frame(joints: &[String], rows: &[TcpRow]) -> polars::prelude::PolarsResult<polars::prelude::DataFrame> {
    use polars::prelude::*;
    let mut cols: Vec<Column> = joints
        .iter()
        .enumerate()
        .map(|(j, n)| Column::new(n.as_str().into(), rows.iter().map(|r| r.q[j]).collect::<Vec<f64>>()))
        .collect();
    let pick = |k: usize, r: &TcpRow| match k {
        0..=2 => r.position[k],
        3..=5 => r.u[k - 3],
        _ => r.expanded,
    };
    for (k, name) in TCP_COLUMNS.iter().enumerate() {
        cols.push(Column::new((*name).into(), rows.iter().map(|r| pick(k, r)).collect::<Vec<f64>>()));
    }
    if !rows.is_empty() && rows.iter().all(|r| r.expanded_mc.is_some()) {
        let mc: Vec<f64> = rows.iter().map(|r| r.expanded_mc.unwrap_or(f64::NAN)).collect();
        cols.push(Column::new(TCP_MC_COLUMN.into(), mc));
    }
    DataFrame::new(rows.len(), cols)
}

/// `tcp_map.parquet` back, for the joints `joints`.
pub fn read_tcp_map(path: &Path, joints: &[String]) -> anyhow::Result<Vec<TcpRow>> {
    let df = crate::table::read_parquet(path)?;
    let q: Vec<Vec<f64>> = joints.iter().map(|n| crate::table::f64_column(&df, n, path)).collect::<Result<_, _>>()?;
    let c: Vec<Vec<f64>> =
        TCP_COLUMNS.iter().map(|n| crate::table::f64_column(&df, n, path)).collect::<Result<_, _>>()?;
    let mc = match df.column(TCP_MC_COLUMN) {
        Ok(_) => Some(crate::table::f64_column(&df, TCP_MC_COLUMN, path)?),
        Err(_) => None,
    };
    Ok((0..df.height())
        .map(|r| TcpRow {
            q: q.iter().map(|col| col[r]).collect(),
            position: [c[0][r], c[1][r], c[2][r]],
            u: [c[3][r], c[4][r], c[5][r]],
            expanded: c[6][r],
            expanded_mc: mc.as_ref().map(|m| m[r]),
        })
        .collect())
}
