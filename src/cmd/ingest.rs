//! `meta ingest`: a raw session folder to poses in the machine's base frame.

use super::Outcome;
use crate::ingest::frame::Construction;
use crate::ingest::options::IngestLayer;
use crate::ingest::session::Reject;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Session folder: SA export(s) (*.txt, *.csv) and the axis log (axes.csv), or a
    /// tracker log (tracker.log.csv) and a timed axis log (axes.log.csv).
    pub raw: PathBuf,
    /// Output folder (default: data/processed/<session folder name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The machine: a built-in by name (`meta machines` lists them) or a machine file.
    #[arg(long, default_value = "compound5")]
    pub machine: String,
    /// Base-frame construction: from the chain's first joint (default), or the paper's
    /// (x along lx), which leaves a systematic error when X and Y are not square.
    #[arg(long, value_enum)]
    pub frame: Option<Construction>,
    /// Seed of the identify/verify split when the axis log has no set column.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Largest allowed difference between measured and commanded retraction (mm).
    #[arg(long, value_parser = super::parse_positive)]
    pub retract_tolerance: Option<f64>,
    /// Tracker-log sessions: tracker clock minus machine clock (s).
    #[arg(long, allow_hyphen_values = true, value_parser = super::parse_finite)]
    pub clock_offset: Option<f64>,
}

pub fn default_out(raw: &Path) -> PathBuf {
    let name = raw.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "session".into());
    Path::new("data/processed").join(name)
}

/// The rejects, as the commands print them (the first 20).
pub fn print_rejects(rejects: &[Reject], table: &Path) {
    if rejects.is_empty() {
        return;
    }
    say_err!("{} rejected (reasons in {}):", rejects.len(), table.display());
    for r in rejects.iter().take(20) {
        let line = r.line.map(|l| format!(", line {l}")).unwrap_or_default();
        say_err!("  {}{line}: {}: {}", r.source, r.name, r.reason);
    }
    if rejects.len() > 20 {
        say_err!("  ... and {} more", rejects.len() - 20);
    }
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let machine = crate::machine::builtin::resolve(&args.machine, Path::new("."))?;
    let flags = IngestLayer {
        frame: args.frame,
        seed: args.seed,
        clock_offset_s: args.clock_offset,
        retract_tolerance_mm: args.retract_tolerance,
        ..IngestLayer::default()
    };
    let opts = crate::ingest::resolve_options(&args.raw, &IngestLayer::default(), &flags)?;
    let out = args.out.clone().unwrap_or_else(|| default_out(&args.raw));
    let progress = super::progress::Terminal::new();
    let s = crate::ingest::ingest_folder(&args.raw, &out, &machine, &opts, &progress)?;
    for w in &s.warnings {
        say_err!("warning: {w}");
    }
    print_rejects(&s.rejects, &out.join(crate::dataset::REJECTS));
    say!("{}", s.line(&args.raw, &out));
    Ok(Outcome::Done)
}
