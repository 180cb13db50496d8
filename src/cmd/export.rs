//! `meta export DATASET --format F [--out PATH] [--axis A] [--step S] [--range LO:HI]
//! [--points-max N] [--force]`: the identified machine in files a controller or
//! another program loads.

use super::Outcome;
use crate::export::{self, Format, GridRequest};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The fitted dataset (after `meta fit`).
    pub dataset: PathBuf,
    /// The file format.
    #[arg(long, value_enum)]
    pub format: Format,
    /// The file to write, or the folder for linuxcnc, isg and heidenhain (default: in
    /// the dataset). An existing file meta did not write is kept unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only this axis' table (a joint name of the machine).
    #[arg(long)]
    pub axis: Option<String>,
    /// The table's step (mm or deg; default: the travel in as many points as the
    /// format allows, at most 51).
    #[arg(long)]
    pub step: Option<f64>,
    /// The positions the table covers, LO:HI (mm or deg; default: the axis' travel;
    /// needs --axis).
    #[arg(long, value_parser = parse_range, allow_hyphen_values = true)]
    pub range: Option<(f64, f64)>,
    /// The most points the control takes per table (for SINUMERIK LEC: MD38000
    /// MM_ENC_COMP_MAX_POINTS).
    #[arg(long)]
    pub points_max: Option<usize>,
    /// Replace an existing --out file that meta did not write.
    #[arg(long)]
    pub force: bool,
}

fn parse_range(s: &str) -> Result<(f64, f64), String> {
    export::grid::parse_range(s)
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let progress = super::progress::Terminal::new();
    crate::progress::Progress::stage(&progress, &format!("export {}", args.dataset.display()));
    let req = GridRequest { axis: args.axis, step: args.step, range: args.range, points_max: args.points_max };
    let done = export::export(&args.dataset, args.format, args.out.as_deref(), args.force, &req)?;
    say!(
        "wrote {} ({} of {}, fit.json blake3 {}; units {})",
        done.file.display(),
        done.format.name(),
        done.dataset,
        &done.fit_blake3[..12],
        done.units
    );
    for f in done.files.iter().filter(|f| **f != done.file) {
        say!("wrote {}", f.display());
    }
    say!("sign convention: {}", done.sign_convention);
    for l in &done.left_out {
        say!("not carried: {l}");
    }
    Ok(Outcome::Done)
}
