//! The compensate stage: targets compensated with a fitted dataset's identified
//! model, written as CSV and parquet, and a grid compensation table over the
//! measured workspace.

use super::{Compensated, Status, Targets, ik::IkOptions};
use crate::dataset::{self, Dataset, fit_tables};
use crate::error::DataError;
use crate::machine::Machine;
use crate::progress::Progress;
use crate::table;
use polars::prelude::*;
use std::path::{Path, PathBuf};

/// Most nodes a grid compensation table may have: 10^6 nodes take about 10 s and
/// 300 MB of output; more is a flag value that would exhaust the machine.
pub const MAX_GRID_NODES: u64 = 1_000_000;

/// The node count of a grid of `n` values per axis over `joints` axes, or why it is
/// refused.
pub fn grid_nodes(n: usize, joints: usize) -> Result<u64, String> {
    let nodes = (n as u64).checked_pow(joints as u32).unwrap_or(u64::MAX);
    if nodes > MAX_GRID_NODES {
        let most = (1..=n).rev().find(|k| (*k as u64).checked_pow(joints as u32).is_some_and(|c| c <= MAX_GRID_NODES));
        return Err(format!(
            "--grid {n} asks for {} nodes ({n}^{joints}), more than the limit of {MAX_GRID_NODES}: use --grid {} or less",
            if nodes == u64::MAX { "more than 1.8e19".to_string() } else { nodes.to_string() },
            most.unwrap_or(1)
        ));
    }
    Ok(nodes)
}

pub use crate::dataset::fitted::{identified_params, nominal_for};

pub fn frame(machine: &Machine, rows: &[Compensated]) -> PolarsResult<DataFrame> {
    let mut cols = vec![
        Column::new("target".into(), (1..=rows.len() as u32).collect::<Vec<_>>()),
        Column::new("status".into(), rows.iter().map(|r| r.status.as_str()).collect::<Vec<_>>()),
    ];
    for (k, c) in fit_tables::COMPONENTS.iter().enumerate() {
        cols.push(Column::new(format!("target_{c}").into(), rows.iter().map(|r| r.target[k]).collect::<Vec<_>>()));
    }
    for j in machine.axis_column_order() {
        let n = &machine.joints[j].name;
        cols.push(Column::new(format!("{n}_nominal").into(), rows.iter().map(|r| r.nominal[j]).collect::<Vec<_>>()));
        cols.push(Column::new(n.into(), rows.iter().map(|r| r.corrected[j]).collect::<Vec<_>>()));
        cols.push(Column::new(
            format!("d{n}").into(),
            rows.iter().map(|r| r.corrected[j] - r.nominal[j]).collect::<Vec<_>>(),
        ));
    }
    cols.push(Column::new("position_error_mm".into(), rows.iter().map(|r| r.position_error_mm).collect::<Vec<_>>()));
    cols.push(Column::new("orientation_error_rad".into(), rows.iter().map(|r| r.axis_error_rad).collect::<Vec<_>>()));
    DataFrame::new(rows.len(), cols)
}

/// Write `df` as CSV (atomically) and as parquet beside it.
fn write_both(csv: &Path, df: &mut DataFrame) -> anyhow::Result<()> {
    let mut buf = Vec::new();
    CsvWriter::new(&mut buf)
        .include_header(true)
        .finish(df)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", csv.display()))?;
    crate::atomic::write(csv, &buf).map_err(anyhow::Error::from)?;
    table::write_parquet(&csv.with_extension("parquet"), df).map(drop)
}

/// Counts of a compensation: ok, out of an axis' range, unreachable.
pub fn counts(rows: &[Compensated]) -> (usize, usize, usize) {
    let ok = rows.iter().filter(|r| r.status == Status::Ok).count();
    let range = rows.iter().filter(|r| matches!(r.status, Status::OutOfRange(_))).count();
    (ok, range, rows.len() - ok - range)
}

/// What a compensation did.
pub struct Summary {
    pub kind: &'static str,
    pub rows: Vec<Compensated>,
    pub out: PathBuf,
    /// (nodes, path, ok) of the grid table.
    pub grid: Option<(usize, PathBuf, usize)>,
}

/// Compensate the targets in `targets` with the dataset's identified model; write
/// them to `out` (default: the dataset's `compensated.csv`), and a grid table of
/// `grid` values per axis unless 0.
pub fn compensate_dataset(
    dir: &Path,
    explicit: Option<&Machine>,
    targets: &Path,
    out: Option<&Path>,
    grid: usize,
    progress: &dyn Progress,
) -> anyhow::Result<Summary> {
    let ds = Dataset::new(dir);
    progress.stage(&format!("compensate {}", targets.display()));
    let machine = ds.machine(explicit)?;
    if machine.joints.len() < super::ik::MIN_JOINTS {
        return Err(DataError(format!(
            "machine {} has {} joints: compensation sets a position and a tool axis, which takes at least {}",
            machine.name,
            machine.joints.len(),
            super::ik::MIN_JOINTS
        ))
        .into());
    }
    grid_nodes(grid, machine.joints.len()).map_err(crate::error::UsageError)?;
    let identified = identified_params(&ds, &machine)?;
    let nominal =
        nominal_for(&machine, &identified, ds.frame()?.construction == crate::dataset::frame_json::Construction::Fit);
    let targets = super::targets::read(targets, &machine)?;
    let opts = IkOptions::default();
    let rows = super::compensate(&machine, &nominal, &identified, &targets, &opts);
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| ds.path(dataset::COMPENSATED));
    write_both(&out, &mut frame(&machine, &rows)?)?;
    let kind = if matches!(targets, Targets::Poses(_)) { "poses" } else { "nominal commands" };
    let mut summary = Summary { kind, rows, out: out.clone(), grid: None };
    if grid > 0 {
        // the measured workspace: each axis' range over the ingested poses
        let poses = dataset::records::read_poses(&ds.path(dataset::POSES), &machine)?;
        let ranges: Vec<(f64, f64)> = (0..machine.joints.len())
            .map(|j| {
                let v = poses.iter().map(|p| p.q[j]);
                (v.clone().fold(f64::INFINITY, f64::min), v.fold(f64::NEG_INFINITY, f64::max))
            })
            .collect();
        let nodes = super::grid(&ranges, grid);
        let rows = super::compensate(&machine, &nominal, &identified, &Targets::Commands(nodes), &opts);
        let path = out.with_file_name(dataset::COMPENSATION_GRID);
        write_both(&path, &mut frame(&machine, &rows)?)?;
        summary.grid = Some((rows.len(), path, counts(&rows).0));
    }
    Ok(summary)
}
