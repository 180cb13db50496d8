//! `meta compensate`: corrected axis commands for a list of targets, and a grid
//! compensation table over the measured workspace, from a fitted dataset.

use crate::cli::{DataError, EXIT_OK};
use crate::compensate::{self, Compensated, Status, Targets, ik::IkOptions};
use crate::machine::{JointKind, Machine};
use crate::table;
use anyhow::Context;
use polars::prelude::*;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Fitted dataset folder (after `meta fit`).
    pub dataset: PathBuf,
    /// CSV of targets: either `x,y,z,i,j,k` (desired TCP poses in the base frame, mm)
    /// or one column per axis, e.g. `X,Y,Z,A,B` (a program's nominal commands; units in
    /// brackets, `A[rad]`, `X[m]`, default mm / deg).
    #[arg(long)]
    pub targets: PathBuf,
    /// Output CSV (a parquet file of the same name is written beside it); default:
    /// <dataset>/compensated.csv.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Machine definition.
    #[arg(long, default_value = "pipelines/compound5.toml")]
    pub machine: PathBuf,
    /// Grid compensation table: values per axis over the measured workspace (0: none).
    #[arg(long, default_value_t = 5)]
    pub grid: usize,
}

/// The identified model: nominal values with the identified ones from params.parquet.
pub fn identified_params(dataset: &Path, machine: &Machine) -> anyhow::Result<Vec<f64>> {
    let path = dataset.join("params.parquet");
    let df = table::read_parquet(&path)?;
    let names = table::str_column(&df, "name", &path)?;
    let values = table::f64_column(&df, "identified", &path)?;
    let mut p = machine.nominal();
    for (n, v) in names.iter().zip(values) {
        let i = machine.param_index(n).ok_or_else(|| {
            DataError(format!(
                "{}: parameter `{n}` is not in machine {}: give the machine it was fitted with",
                path.display(),
                machine.name
            ))
        })?;
        if !v.is_finite() {
            return Err(
                DataError(format!("{}: `{n}` is not a finite number: run `meta fit` again", path.display())).into()
            );
        }
        p[i] = v;
    }
    Ok(p)
}

fn factor(kind: Option<JointKind>, unit: &str) -> Option<f64> {
    match (kind, unit) {
        (Some(JointKind::Revolute), "" | "deg") => Some(1.0),
        (Some(JointKind::Revolute), "rad") => Some(180.0 / std::f64::consts::PI),
        (_, "" | "mm") => Some(1.0),
        (_, "m") => Some(1000.0),
        (_, "um") => Some(0.001),
        (None, "1") => Some(1.0),
        _ => None,
    }
}

pub fn read_targets(path: &Path, machine: &Machine) -> anyhow::Result<Targets> {
    let bytes = std::fs::read(path).map_err(|e| DataError(format!("cannot read targets {}: {e}", path.display())))?;
    let df = CsvReadOptions::default()
        .with_has_header(true)
        .into_reader_with_file_handle(std::io::Cursor::new(bytes))
        .finish()
        .map_err(|e| DataError(format!("{}: not a readable CSV of targets: {e}", path.display())))?;
    let cols: Vec<(String, String, String)> = df
        .get_column_names()
        .iter()
        .map(|c| {
            let (n, u) = crate::ingest::axes::split_header(c.as_str());
            (c.to_string(), n, u)
        })
        .collect();
    let col = |name: &str, kind: Option<JointKind>| -> anyhow::Result<Option<Vec<f64>>> {
        let Some((raw, _, unit)) = cols.iter().find(|(_, n, _)| n.eq_ignore_ascii_case(name)) else { return Ok(None) };
        let f = factor(kind, unit)
            .ok_or_else(|| DataError(format!("{}: unknown unit `{unit}` of column {raw}", path.display())))?;
        Ok(Some(table::f64_column(&df, raw, path)?.into_iter().map(|v| v * f).collect()))
    };
    let pose: Vec<Option<Vec<f64>>> = ["x", "y", "z"]
        .iter()
        .map(|c| col(c, None))
        .chain(["i", "j", "k"].iter().map(|c| col(c, None)))
        .collect::<anyhow::Result<_>>()?;
    let joints: Vec<Option<Vec<f64>>> =
        machine.joints.iter().map(|j| col(&j.name, Some(j.kind))).collect::<anyhow::Result<_>>()?;
    // x, y, z may also be axis names (compound5's X, Y, Z): the i, j, k columns decide
    if pose.iter().all(|c| c.is_some()) {
        let p: Vec<Vec<f64>> = pose.into_iter().flatten().collect();
        return Ok(Targets::Poses((0..df.height()).map(|r| std::array::from_fn(|k| p[k][r])).collect()));
    }
    if joints.iter().all(|c| c.is_some()) {
        let q: Vec<Vec<f64>> = joints.into_iter().flatten().collect();
        return Ok(Targets::Commands((0..df.height()).map(|r| q.iter().map(|c| c[r]).collect()).collect()));
    }
    Err(DataError(format!(
        "{}: the header must have either x,y,z,i,j,k (poses) or {} (nominal commands); it has {}",
        path.display(),
        machine.joints.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(","),
        cols.iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(",")
    ))
    .into())
}

pub fn frame(machine: &Machine, rows: &[Compensated]) -> PolarsResult<DataFrame> {
    let mut cols = vec![
        Column::new("target".into(), (1..=rows.len() as u32).collect::<Vec<_>>()),
        Column::new("status".into(), rows.iter().map(|r| r.status.as_str()).collect::<Vec<_>>()),
    ];
    for (k, c) in ["x", "y", "z", "i", "j", "k"].iter().enumerate() {
        cols.push(Column::new(format!("target_{c}").into(), rows.iter().map(|r| r.target[k]).collect::<Vec<_>>()));
    }
    for j in crate::simulate::sa_writer::axis_column_order(machine) {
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
    crate::atomic::write(csv, &buf).with_context(|| format!("writing {}", csv.display()))?;
    table::write_parquet(&csv.with_extension("parquet"), df)
}

fn counts(rows: &[Compensated]) -> (usize, usize, usize) {
    let ok = rows.iter().filter(|r| r.status == Status::Ok).count();
    let range = rows.iter().filter(|r| matches!(r.status, Status::OutOfRange(_))).count();
    (ok, range, rows.len() - ok - range)
}

pub fn run(args: Args) -> anyhow::Result<u8> {
    let machine = Machine::load(&args.machine)?;
    if machine.joints.len() != 5 {
        return Err(DataError(format!(
            "machine {} has {} joints: compensation is for five-axis machines",
            machine.name,
            machine.joints.len()
        ))
        .into());
    }
    let identified = identified_params(&args.dataset, &machine)?;
    let nominal = machine.nominal();
    let targets = read_targets(&args.targets, &machine)?;
    let opts = IkOptions::default();
    let rows = compensate::compensate(&machine, &nominal, &identified, &targets, &opts);
    let out = args.out.clone().unwrap_or_else(|| args.dataset.join("compensated.csv"));
    write_both(&out, &mut frame(&machine, &rows)?)?;
    let (ok, range, unreachable) = counts(&rows);
    let kind = if matches!(targets, Targets::Poses(_)) { "poses" } else { "nominal commands" };
    println!(
        "compensated {} targets ({kind}): {ok} ok, {range} out of an axis' range, {unreachable} unreachable -> {} (and .parquet)",
        rows.len(),
        out.display()
    );
    for (i, r) in rows.iter().enumerate().filter(|(_, r)| r.status != Status::Ok).take(10) {
        println!("  target {}: {}", i + 1, r.status.as_str());
    }
    if args.grid > 0 {
        // the measured workspace: each axis' range over the ingested poses
        let poses = crate::fit::output::load_poses(&args.dataset.join("poses.parquet"), &machine)?;
        let ranges: Vec<(f64, f64)> = (0..machine.joints.len())
            .map(|j| {
                let v = poses.iter().map(|p| p.obs.q[j]);
                (v.clone().fold(f64::INFINITY, f64::min), v.fold(f64::NEG_INFINITY, f64::max))
            })
            .collect();
        let grid = compensate::grid(&ranges, args.grid);
        let rows = compensate::compensate(&machine, &nominal, &identified, &Targets::Commands(grid), &opts);
        let path = out.with_file_name("compensation_grid.csv");
        write_both(&path, &mut frame(&machine, &rows)?)?;
        let (ok, _, _) = counts(&rows);
        println!(
            "grid compensation table: {} nodes ({} per axis over the measured workspace), {ok} ok -> {} (and .parquet)",
            rows.len(),
            args.grid,
            path.display()
        );
    }
    Ok(EXIT_OK)
}
