//! `meta ingest`: a raw session folder to poses in the machine's base frame.

use crate::cli::{DataError, EXIT_OK};
use crate::ingest::frame::Construction;
use crate::ingest::output::{self, InputHash};
use crate::ingest::session::{self, IngestOptions, Roles};
use crate::ingest::tracker_log;
use crate::machine::Machine;
use anyhow::Context;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Session folder: SA export(s) (*.txt, *.csv) and the axis log (axes.csv).
    pub raw: PathBuf,
    /// Output folder (default: data/processed/<session folder name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Machine definition.
    #[arg(long, default_value = "pipelines/compound5.toml")]
    pub machine: PathBuf,
    /// Base-frame construction: from the chain's first joint (default), or the paper's
    /// (x along lx), which leaves a systematic error when X and Y are not square.
    #[arg(long, value_enum)]
    pub frame: Option<Construction>,
    /// Seed of the identify/verify split when the axis log has no set column.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Largest allowed difference between measured and commanded retraction (mm).
    #[arg(long)]
    pub retract_tolerance: Option<f64>,
    /// Tracker-log sessions: tracker clock minus machine clock (s).
    #[arg(long, allow_hyphen_values = true)]
    pub clock_offset: Option<f64>,
}

/// Overrides a session folder may carry in `dataset.toml`.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetFile {
    pub roles: Option<Roles>,
    pub axes_file: Option<String>,
    pub retract_tolerance_mm: Option<f64>,
    pub frame: Option<Construction>,
    pub seed: Option<u64>,
    /// Dwell windows of a tracker-log session.
    pub tracker: Option<crate::ingest::tracker_log::TrackerOptions>,
}

/// Files of a session folder: (SA exports, axis log), each as (name, bytes), sorted by
/// name so that the result does not depend on the directory order.
pub fn read_session(dir: &Path, axes_name: &str) -> anyhow::Result<(Vec<(String, Vec<u8>)>, (String, Vec<u8>))> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| DataError(format!("cannot read session folder {}: {e}", dir.display())))?;
    let mut names: Vec<String> = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("listing {}", dir.display()))?;
        if e.file_type().map(|t| t.is_file()).unwrap_or(false) {
            names.push(e.file_name().to_string_lossy().into_owned());
        }
    }
    names.sort();
    let mut sa = Vec::new();
    let mut axes = None;
    for n in names {
        let lower = n.to_ascii_lowercase();
        let path = dir.join(&n);
        if n == axes_name {
            axes = Some((n.clone(), std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?));
        } else if (lower.ends_with(".txt") || lower.ends_with(".csv")) && !n.starts_with('.') {
            sa.push((n.clone(), std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?));
        }
    }
    let axes = axes.ok_or_else(|| {
        DataError(format!(
            "{}: no axis log `{axes_name}`: add the CNC's axis log (pose,X[mm],...) or name it in dataset.toml (axes_file)",
            dir.display()
        ))
    })?;
    Ok((sa, axes))
}

/// Options from dataset.toml (if any) with the command line over them.
pub fn resolve_options(raw: &Path, base: IngestOptions) -> anyhow::Result<IngestOptions> {
    let mut opts = base;
    let ds = raw.join("dataset.toml");
    if ds.exists() {
        let text = std::fs::read_to_string(&ds).with_context(|| format!("reading {}", ds.display()))?;
        let d: DatasetFile =
            toml::from_str(&text).map_err(|e| DataError(format!("{}: not a valid dataset file: {e}", ds.display())))?;
        if let Some(r) = d.roles {
            opts.roles = r;
        }
        if let Some(a) = d.axes_file {
            opts.axes_file = a;
        }
        if let Some(t) = d.retract_tolerance_mm {
            opts.retract_tolerance_mm = t;
        }
        if let Some(f) = d.frame {
            opts.construction = f;
        }
        if let Some(s) = d.seed {
            opts.seed = s;
        }
        if let Some(t) = d.tracker {
            opts.tracker = t;
        }
    }
    Ok(opts)
}

/// Name of the points made from dwell windows, as rejects and points.parquet cite them.
const WINDOWS_SOURCE: &str = "axes.log.csv (dwell windows)";
const AXES_ROWS: &str = "axes.log.csv (arrive rows)";

/// An unattended session: points from the tracker log's dwell windows, then the same
/// ingest as SA exports. Window problems are rejects citing the axis-log line.
fn ingest_tracker_session(
    raw: &Path,
    machine: &Machine,
    opts: &IngestOptions,
) -> anyhow::Result<(session::Ingested, Vec<InputHash>)> {
    let read = |name: &str| -> anyhow::Result<Vec<u8>> {
        let p = raw.join(name);
        std::fs::read(&p).map_err(|e| {
            DataError(format!(
                "{}: cannot read {name}: {e} (a tracker-log session needs {} and {})",
                raw.display(),
                tracker_log::TRACKER_LOG,
                tracker_log::AXES_LOG
            ))
            .into()
        })
    };
    let (tracker, axes) = (read(tracker_log::TRACKER_LOG)?, read(tracker_log::AXES_LOG)?);
    let inputs = vec![output::hash(tracker_log::TRACKER_LOG, &tracker), output::hash(tracker_log::AXES_LOG, &axes)];
    let conv = tracker_log::convert(&tracker, &axes, machine, &opts.tracker)
        .map_err(|e| DataError(format!("{}: {e}", raw.display())))?;
    if conv.points.is_empty() {
        let first = conv.rejects.first().map(|b| format!(": first, line {}: {}", b.line, b.reason)).unwrap_or_default();
        return Err(DataError(format!(
            "{}: no dwell window gave a point ({} rejected{first}); check the clock offset (--clock-offset, or [tracker] clock_offset_s in dataset.toml) and the settle time",
            raw.display(),
            conv.rejects.len()
        ))
        .into());
    }
    let mut ing = session::ingest(
        &[(WINDOWS_SOURCE.to_string(), conv.sa_export.clone())],
        (AXES_ROWS, &conv.axes_csv),
        machine,
        opts,
    )
    .map_err(|e| {
        // a frame point lost to its dwell window: say why, it is the cause
        let lost: Vec<String> = conv
            .rejects
            .iter()
            .filter(|b| {
                b.name.as_deref().is_some_and(|n| n == opts.roles.origin || e.to_string().contains(&format!("`{n}`")))
            })
            .take(3)
            .map(|b| format!("{}, line {}: {}", tracker_log::AXES_LOG, b.line, b.reason))
            .collect();
        let why = if lost.is_empty() {
            String::new()
        } else {
            format!(" (its dwell window was rejected: {}; check the clock offset and settle time)", lost.join("; "))
        };
        DataError(format!("{}: {e}{why}", raw.display()))
    })?;
    // cite the axis log's arrive line, not the line of the in-memory export
    let line_of = |name: &str| conv.arrive_lines.get(name).copied();
    for r in ing.rejects.iter_mut().filter(|r| r.source == WINDOWS_SOURCE || r.source == AXES_ROWS) {
        r.source = tracker_log::AXES_LOG.into();
        r.line = line_of(&r.name).or(r.line);
    }
    for p in ing.points.iter_mut().filter(|p| p.source.as_ref() == WINDOWS_SOURCE) {
        p.line = line_of(&p.name).unwrap_or(p.line);
    }
    for b in &conv.rejects {
        ing.rejects.push(session::Reject {
            source: tracker_log::AXES_LOG.into(),
            line: Some(b.line),
            name: b.name.clone().unwrap_or_default(),
            reason: b.reason.clone(),
        });
    }
    for p in ing.poses.iter_mut() {
        p.env = conv.points.iter().find(|w| w.name == p.pose.as_str()).map(|w| w.env);
    }
    ing.warnings.extend(conv.warnings);
    Ok((ing, inputs))
}

pub fn default_out(raw: &Path) -> PathBuf {
    let name = raw.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "session".into());
    Path::new("data/processed").join(name)
}

/// Ingest `raw` into `out`; returns the summary line.
pub fn ingest_folder(raw: &Path, out: &Path, machine: &Machine, opts: &IngestOptions) -> anyhow::Result<String> {
    let tracker = raw.join(tracker_log::TRACKER_LOG);
    let (ing, inputs) = if tracker.exists() {
        ingest_tracker_session(raw, machine, opts)?
    } else {
        let (sa, (axes_name, axes_bytes)) = read_session(raw, &opts.axes_file)?;
        let mut inputs: Vec<InputHash> = sa.iter().map(|(n, b)| output::hash(n, b)).collect();
        inputs.push(output::hash(&axes_name, &axes_bytes));
        let ing = session::ingest(&sa, (&axes_name, &axes_bytes), machine, opts)
            .map_err(|e| DataError(format!("{}: {e}", raw.display())))?;
        (ing, inputs)
    };
    crate::atomic::replace_dir(out, |dir| output::write_all(dir, machine, &ing, opts, &inputs))
        .with_context(|| format!("writing {}", out.display()))?;
    for w in &ing.warnings {
        eprintln!("warning: {w}");
    }
    if !ing.rejects.is_empty() {
        eprintln!("{} rejected (reasons in {}):", ing.rejects.len(), out.join("rejects.parquet").display());
        for r in ing.rejects.iter().take(20) {
            let line = r.line.map(|l| format!(", line {l}")).unwrap_or_default();
            eprintln!("  {}{line}: {}: {}", r.source, r.name, r.reason);
        }
        if ing.rejects.len() > 20 {
            eprintln!("  ... and {} more", ing.rejects.len() - 20);
        }
    }
    let n_verify = ing.poses.iter().filter(|p| p.set == crate::ingest::axes::Set::Verify).count();
    Ok(format!(
        "ingested {}: {} poses ({} identify, {} verify), {} rejected; frame {} (squareness {:+.4} deg, straightness {}) -> {}",
        raw.display(),
        ing.poses.len(),
        ing.poses.len() - n_verify,
        n_verify,
        ing.rejects.len(),
        ing.frame.construction.as_str(),
        ing.frame.squareness_deg,
        ing.frame.lines.iter().map(|l| format!("{} rms {:.4} mm", l.joint, l.rms_mm)).collect::<Vec<_>>().join(", "),
        out.display()
    ))
}

pub fn run(args: Args) -> anyhow::Result<u8> {
    let machine = Machine::load(&args.machine)?;
    let mut opts = resolve_options(&args.raw, IngestOptions::default())?;
    if let Some(f) = args.frame {
        opts.construction = f;
    }
    if let Some(s) = args.seed {
        opts.seed = s;
    }
    if let Some(c) = args.clock_offset {
        if !c.is_finite() {
            return Err(DataError("--clock-offset must be a number of seconds".into()).into());
        }
        opts.tracker.clock_offset_s = c;
    }
    if let Some(t) = args.retract_tolerance {
        if !(t > 0.0) {
            return Err(DataError("--retract-tolerance must be a positive number of mm".into()).into());
        }
        opts.retract_tolerance_mm = t;
    }
    let out = args.out.clone().unwrap_or_else(|| default_out(&args.raw));
    println!("{}", ingest_folder(&args.raw, &out, &machine, &opts)?);
    Ok(EXIT_OK)
}
