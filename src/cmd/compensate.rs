//! `meta compensate`: corrected axis commands for a list of targets, and a grid
//! compensation table over the measured workspace, from a fitted dataset.

use super::Outcome;
use crate::compensate::stage;
use std::path::PathBuf;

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
    /// Machine (a built-in name or a file); default: the one the dataset was ingested
    /// with (a different one is refused).
    #[arg(long)]
    pub machine: Option<String>,
    /// Grid compensation table: values per axis over the measured workspace (0: none).
    #[arg(long, default_value_t = 5)]
    pub grid: usize,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let machine =
        args.machine.as_deref().map(|m| crate::machine::builtin::resolve(m, std::path::Path::new("."))).transpose()?;
    let progress = super::progress::Terminal::new();
    let s = stage::compensate_dataset(
        &args.dataset,
        machine.as_ref(),
        &args.targets,
        args.out.as_deref(),
        args.grid,
        &progress,
    )?;
    let (ok, range, unreachable) = stage::counts(&s.rows);
    say!(
        "compensated {} targets ({}): {ok} ok, {range} out of an axis' range, {unreachable} unreachable -> {} (and .parquet)",
        s.rows.len(),
        s.kind,
        s.out.display()
    );
    for (i, r) in s.rows.iter().enumerate().filter(|(_, r)| r.status != crate::compensate::Status::Ok).take(10) {
        say!("  target {}: {}", i + 1, r.status.as_str());
    }
    if let Some((nodes, path, ok)) = &s.grid {
        say!(
            "grid compensation table: {nodes} nodes ({} per axis over the measured workspace), {ok} ok -> {} (and .parquet)",
            args.grid,
            path.display()
        );
    }
    Ok(Outcome::Done)
}
