//! `meta export DATASET --format F [--out FILE] [--force]`: the identified machine in
//! a file another program loads.

use super::Outcome;
use crate::export::{self, Format};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The fitted dataset (after `meta fit`).
    pub dataset: PathBuf,
    /// The file format.
    #[arg(long, value_enum)]
    pub format: Format,
    /// The file to write (default: <machine>.<format> in the dataset). An existing file
    /// meta did not write is kept unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing --out file that meta did not write.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let progress = super::progress::Terminal::new();
    crate::progress::Progress::stage(&progress, &format!("export {}", args.dataset.display()));
    let done = export::export(&args.dataset, args.format, args.out.as_deref(), args.force)?;
    println!(
        "wrote {} ({} of {}, fit.json blake3 {}; units {}) and {}",
        done.file.display(),
        done.format.name(),
        done.dataset,
        &done.fit_blake3[..12],
        done.units,
        export::record_path(&done.file).display()
    );
    Ok(Outcome::Done)
}
