//! `meta report`: figures and one page from a fitted dataset.

use crate::cli::EXIT_OK;
use crate::machine::Machine;
use anyhow::Context;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Processed dataset folder (after `meta ingest` and `meta fit`).
    pub dataset: PathBuf,
    /// Report folder (default: reports/<dataset name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Machine definition.
    #[arg(long, default_value = "pipelines/compound5.toml")]
    pub machine: PathBuf,
}

pub fn default_out(dataset: &Path) -> PathBuf {
    let name = dataset.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "dataset".into());
    Path::new("reports").join(name)
}

/// Write the report of `dataset` into `out`; returns its warnings.
pub fn report_dataset(dataset: &Path, out: &Path, machine: &Machine) -> anyhow::Result<Vec<String>> {
    let d = crate::report::data::load(dataset, machine)?;
    crate::report::write(out, &d, machine).with_context(|| format!("writing the report to {}", out.display()))
}

pub fn run(args: Args) -> anyhow::Result<u8> {
    let machine = Machine::load(&args.machine)?;
    let out = args.out.clone().unwrap_or_else(|| default_out(&args.dataset));
    let history = args.dataset.join(crate::nightly::history::HISTORY_NAME);
    if history.exists() {
        // a nightly root: the machine's drift report, with the settings it was run with
        let rows = crate::nightly::history::read(&history)?;
        let run = args.dataset.join("run.toml");
        let p = crate::pipeline::Pipeline::load(&run)?;
        crate::report::drift::write(&out.join("drift"), &rows, &p)
            .with_context(|| format!("writing the drift report to {}", out.display()))?;
        println!(
            "wrote {} ({} sessions, {} flags)",
            out.join("drift/drift.md").display(),
            crate::nightly::history::sessions(&rows).len(),
            rows.iter().filter(|r| r.flagged).count()
        );
        return Ok(EXIT_OK);
    }
    let warnings = report_dataset(&args.dataset, &out, &machine)?;
    for w in &warnings {
        println!("warning: {w}");
    }
    println!(
        "wrote {} (and report.html, {} figures as PNG and SVG in figures/)",
        out.join("report.md").display(),
        crate::report::figures::all().len()
    );
    Ok(EXIT_OK)
}
