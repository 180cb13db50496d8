//! `meta report`: figures and one page from a fitted dataset, or the drift report of
//! a nightly root.

use super::Outcome;
use crate::progress::Progress;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Processed dataset folder (after `meta ingest` and `meta fit`), a nightly root, or
    /// a plan folder (`meta plan --out`).
    pub dataset: PathBuf,
    /// Report folder (default: reports/<dataset name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Machine (a built-in name or a file); default: the one the dataset was ingested
    /// with (a different one is refused).
    #[arg(long)]
    pub machine: Option<String>,
}

pub fn default_out(dataset: &Path) -> PathBuf {
    let name = dataset.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "dataset".into());
    Path::new("reports").join(name)
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let machine =
        args.machine.as_deref().map(|m| crate::machine::builtin::resolve(m, std::path::Path::new("."))).transpose()?;
    let out = args.out.clone().unwrap_or_else(|| default_out(&args.dataset));
    let progress = super::progress::Terminal::new();
    let history = args.dataset.join(crate::nightly::history::HISTORY_NAME);
    if history.exists() {
        // a nightly root: the machine's drift report, with the settings it was run with
        let rows = crate::nightly::history::read(&history)?;
        let p = crate::pipeline::Pipeline::load(&args.dataset.join(crate::dataset::RUN))?;
        progress.stage(&format!("drift report {}", out.display()));
        crate::nightly::report::write(&out.join("drift"), &rows, &p)
            .map_err(|e| e.context(format!("writing the drift report to {}", out.display())))?;
        say!(
            "wrote {} ({} sessions, {} flags)",
            out.join("drift/drift.md").display(),
            crate::nightly::history::sessions(&rows).len(),
            rows.iter().filter(|r| r.flagged).count()
        );
        return Ok(Outcome::Done);
    }
    if args.dataset.join(crate::report::plan_report::PLAN_JSON).exists() {
        // a plan folder (meta plan --out): its figures
        let dir = out.join("plan");
        progress.stage(&format!("plan report {}", dir.display()));
        crate::report::plan_report::write(&args.dataset, &dir)
            .map_err(|e| e.context(format!("writing the plan report to {}", dir.display())))?;
        say!("wrote {} (and plan.html, 2 figures as PNG and SVG in figures/)", dir.join("plan.md").display());
        return Ok(Outcome::Done);
    }
    let (warnings, figures) = crate::report::report_dataset(&args.dataset, &out, machine.as_ref(), &progress)?;
    for w in &warnings {
        say!("warning: {w}");
    }
    say!("wrote {} (and report.html, {} figures as PNG and SVG in figures/)", out.join("report.md").display(), figures);
    Ok(Outcome::Done)
}
