//! The ingest stage: a raw session folder to a processed dataset. Reads the folder
//! (SA exports + axis log, or a tracker log + timed axis log), the session's own
//! `dataset.toml`, ingests, and writes the dataset's files whole (the folder is
//! swapped in at once). Nothing is printed: what happened comes back as a summary.

use super::session::{self, IngestOptions, Ingested};
use super::tracker_log;
use crate::dataset::{self, FrameJson, InputHash, MachineId, frame_json};
use crate::error::{DataError, io_reason};
use crate::machine::Machine;
use crate::progress::Progress;
use crate::table;
use crate::uncertainty::Instrument;
use rayon::prelude::*;
use std::path::Path;

/// What a session folder may carry in `dataset.toml`: a layer of its ingest settings.
pub type DatasetFile = super::options::IngestLayer;

/// The session's own settings file.
pub const DATASET_TOML: &str = "dataset.toml";

/// The files of a session folder as ingest reads them.
pub struct SessionFiles {
    /// SA exports as (name, bytes), sorted by name so that the result does not depend
    /// on the directory order.
    pub exports: Vec<(String, Vec<u8>)>,
    /// The axis log as (name, bytes).
    pub axes: (String, Vec<u8>),
    /// What was left out, and why: `.txt` / `.csv` files that are not exports (notes,
    /// other logs), links that leave the folder, FIFOs.
    pub skipped: Vec<(String, String)>,
}

/// Whether `bytes` look like a Spatial Analyzer point export: an SA comment line
/// (`//`) on top, or a row whose last three fields are numbers, among its first lines.
pub fn looks_like_export(bytes: &[u8]) -> bool {
    let text = String::from_utf8_lossy(&bytes[..bytes.len().min(64 * 1024)]);
    let numeric = |f: &str| fast_float2::parse::<f64, _>(f.trim()).is_ok();
    text.lines().map(|l| l.trim_start_matches('\u{feff}').trim()).filter(|l| !l.is_empty()).take(50).any(|l| {
        if l.starts_with("//") {
            return true;
        }
        let fields: Vec<&str> = if l.contains('\t') { l.split('\t').collect() } else { l.split(',').collect() };
        fields.len() >= 3 && fields[fields.len() - 3..].iter().all(|f| numeric(f))
    })
}

/// The input `name` of the session folder `dir`: a regular file inside it (a link is
/// followed, but must stay inside). Anything else is refused before a byte is read:
/// a FIFO would hang the ingest, `/dev/zero` fill the memory, and a file outside
/// (`/etc/shadow`) has no business in a session, nor in an error message.
pub fn session_file(dir: &Path, name: &str) -> Result<std::path::PathBuf, DataError> {
    let refuse = |why: &str| {
        DataError(format!(
            "{}: `{}` {why}: a session's inputs are regular files inside its folder",
            dir.display(),
            crate::text::shown(name)
        ))
    };
    let root = std::fs::canonicalize(dir)
        .map_err(|e| DataError(format!("cannot read session folder {}: {}", dir.display(), io_reason(&e))))?;
    let path =
        std::fs::canonicalize(dir.join(name)).map_err(|e| refuse(&format!("cannot be opened ({})", io_reason(&e))))?;
    if !path.starts_with(&root) {
        return Err(refuse("lies outside the session folder"));
    }
    match std::fs::metadata(&path) {
        Ok(m) if m.is_file() => Ok(path),
        Ok(_) => Err(refuse("is not a regular file (a folder, a FIFO or a device)")),
        Err(e) => Err(refuse(&format!("cannot be opened ({})", io_reason(&e)))),
    }
}

const NOT_AN_EXPORT: &str =
    "not a Spatial Analyzer export (no `//` comment line and no row of three numbers in its first lines)";

/// Read a session folder: its SA exports, its axis log, and what it left out.
pub fn read_session(dir: &Path, axes_name: &str) -> anyhow::Result<SessionFiles> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| DataError(format!("cannot read session folder {}: {}", dir.display(), io_reason(&e))))?;
    let mut names: Vec<String> = Vec::new();
    let mut skipped = Vec::new();
    for e in entries {
        let e = e.map_err(|e| DataError(format!("cannot list {}: {}", dir.display(), io_reason(&e))))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let kind = e.file_type().ok();
        if kind.is_some_and(|t| t.is_file()) {
            names.push(name);
        } else if kind.is_some_and(|t| t.is_symlink()) {
            // a link to a regular file inside the folder is read; any other is listed
            match session_file(dir, &name) {
                Ok(_) => names.push(name),
                Err(_) => skipped.push((name, "a link to something that is not a regular file in the folder".into())),
            }
        } else if kind.is_some_and(|t| !t.is_dir()) {
            skipped.push((name, "not a regular file".into()));
        }
    }
    names.sort();
    let read = |path: &Path| -> anyhow::Result<Vec<u8>> {
        std::fs::read(path).map_err(|e| DataError(format!("cannot read {}: {}", path.display(), io_reason(&e))).into())
    };
    // the files read side by side (a million points are a hundred MB of exports),
    // taken in name order, the first that cannot be read the error
    let wanted: Vec<String> = names
        .into_iter()
        .filter(|n| {
            let lower = n.to_ascii_lowercase();
            n == axes_name || ((lower.ends_with(".txt") || lower.ends_with(".csv")) && !n.starts_with('.'))
        })
        .collect();
    let contents: Vec<anyhow::Result<Vec<u8>>> = wanted.par_iter().map(|n| read(&dir.join(n))).collect();
    let mut sa = Vec::new();
    let mut axes = None;
    for (n, bytes) in wanted.into_iter().zip(contents) {
        let bytes = bytes?;
        if n == axes_name {
            axes = Some((n, bytes));
        } else if looks_like_export(&bytes) {
            sa.push((n, bytes));
        } else {
            skipped.push((n, NOT_AN_EXPORT.into()));
        }
    }
    let axes = axes.ok_or_else(|| {
        DataError(format!(
            "{}: no axis log `{axes_name}`: add the CNC's axis log (pose,X[mm],...) or name it in {DATASET_TOML} (axes_file)",
            dir.display()
        ))
    })?;
    Ok(SessionFiles { exports: sa, axes, skipped })
}

/// The session's own settings: its `dataset.toml`, or nothing.
pub fn dataset_layer(raw: &Path) -> anyhow::Result<DatasetFile> {
    let ds = raw.join(DATASET_TOML);
    if !ds.exists() {
        return Ok(DatasetFile::default());
    }
    let text = crate::text::read(&session_file(raw, DATASET_TOML)?).map_err(DataError)?;
    let mut layer: DatasetFile =
        toml::from_str(&text).map_err(|e| DataError(format!("{}: not a valid dataset file: {e}", ds.display())))?;
    let file = layer.tracker_file.take().map(|f| raw.join(f));
    layer.tracker = super::tracker_log::tracker_of(layer.tracker, file.as_deref(), &ds)?;
    Ok(layer)
}

/// The ingest options of session `raw`: the defaults, `pipeline`, the session's
/// `dataset.toml`, then `flags`, each over the one before.
pub fn resolve_options(raw: &Path, pipeline: &DatasetFile, flags: &DatasetFile) -> anyhow::Result<IngestOptions> {
    let dataset = dataset_layer(raw)?;
    let ds = raw.join(DATASET_TOML).display().to_string();
    Ok(IngestOptions::resolve(&[("pipeline", pipeline), (&ds, &dataset), ("flags", flags)]).map_err(DataError)?)
}

/// Name of the points made from dwell windows, as rejects and points.parquet cite them.
const WINDOWS_SOURCE: &str = "axes.log.csv (dwell windows)";

/// An unattended session: points from the tracker log's dwell windows, then the same
/// ingest as SA exports. Window problems are rejects citing the axis-log line.
fn ingest_tracker_session(
    raw: &Path,
    machine: &Machine,
    opts: &IngestOptions,
) -> anyhow::Result<(Ingested, Vec<InputHash>)> {
    let cannot_read = |name: &str, e: &std::io::Error| -> anyhow::Error {
        DataError(format!(
            "{}: cannot read {name}: {} (a tracker-log session needs {} and {})",
            raw.display(),
            io_reason(e),
            tracker_log::TRACKER_LOG,
            tracker_log::AXES_LOG
        ))
        .into()
    };
    let tracker_path = session_file(raw, tracker_log::TRACKER_LOG)?;
    let file = std::fs::File::open(&tracker_path).map_err(|e| cannot_read(tracker_log::TRACKER_LOG, &e))?;
    let axes_path = session_file(raw, tracker_log::AXES_LOG)?;
    let axes = std::fs::read(&axes_path).map_err(|e| cannot_read(tracker_log::AXES_LOG, &e))?;
    // the tracker log streams through (it can hold a week of samples): hashed as read
    let mut tracker = dataset::HashingReader::new(file);
    let conv = tracker_log::convert(&mut tracker, &axes, machine, &opts.tracker)
        .map_err(|e| DataError(format!("{}: {e}", raw.display())))?;
    let inputs = vec![tracker.hash(tracker_log::TRACKER_LOG), dataset::hash(tracker_log::AXES_LOG, &axes)];
    if conv.points.is_empty() {
        let first = conv.rejects.first().map(|b| format!(": first, line {}: {}", b.line, b.reason)).unwrap_or_default();
        return Err(DataError(format!(
            "{}: no dwell window gave a point ({} rejected{first}); check the clock offset (--clock-offset, or [tracker] clock_offset_s in {DATASET_TOML}) and the settle time",
            raw.display(),
            conv.rejects.len()
        ))
        .into());
    }
    let windows = conv.points;
    let mut ing = session::ingest_parsed(
        vec![(WINDOWS_SOURCE.to_string(), conv.export)],
        Ok(conv.log),
        tracker_log::AXES_LOG,
        machine,
        opts,
    )
    .map_err(|e| {
        // a frame point lost to its dwell window: say why, it is the cause
        let lost: Vec<String> = match &e {
            session::IngestError::FramePoint { prefix, origin, .. } => conv
                .rejects
                .iter()
                .filter(|b| {
                    b.name
                        .as_deref()
                        .is_some_and(|n| if *origin { n == prefix } else { n.starts_with(prefix.as_str()) })
                })
                .take(3)
                .map(|b| format!("{}, line {}: {}", tracker_log::AXES_LOG, b.line, b.reason))
                .collect(),
            _ => Vec::new(),
        };
        let why = if lost.is_empty() {
            String::new()
        } else {
            format!(" (its dwell window was rejected: {}; check the clock offset and settle time)", lost.join("; "))
        };
        DataError(format!("{}: {e}{why}", raw.display()))
    })?;
    // a reject of a window's point cites the axis log, where its arrive line is
    for r in ing.rejects.iter_mut().filter(|r| r.source == WINDOWS_SOURCE) {
        r.source = tracker_log::AXES_LOG.into();
    }
    for b in &conv.rejects {
        ing.rejects.push(session::Reject {
            source: tracker_log::AXES_LOG.into(),
            line: Some(b.line),
            name: b.name.clone().unwrap_or_default(),
            reason: b.reason.clone(),
        });
    }
    // each pose's environment from its tip's window (the first of its name): by a map,
    // a week's log has a quarter of a million windows
    let mut env_of: super::FastMap<&str, [f64; 3]> = super::FastMap::default();
    for w in &windows {
        env_of.entry(w.name.as_str()).or_insert(w.env);
    }
    for p in ing.poses.iter_mut() {
        p.env = env_of.get(p.pose.as_str()).copied();
    }
    ing.warnings.extend(conv.warnings);
    Ok((ing, inputs))
}

/// What an ingest did, for the command to report.
#[derive(Debug, Clone)]
pub struct Summary {
    pub poses: usize,
    pub identify: usize,
    pub verify: usize,
    pub rejects: Vec<session::Reject>,
    pub warnings: Vec<String>,
    pub construction: frame_json::Construction,
    pub squareness_deg: f64,
    /// (axis, straightness rms in mm) of each line.
    pub lines: Vec<(String, f64)>,
}

impl Summary {
    /// One line: what was ingested.
    pub fn line(&self, raw: &Path, out: &Path) -> String {
        if self.construction == frame_json::Construction::Fit {
            return format!(
                "ingested {}: {} poses ({} identify, {} verify), {} rejected; frame fit (in tracker coordinates: the base frame is identified with the model) -> {}",
                raw.display(),
                self.poses,
                self.identify,
                self.verify,
                self.rejects.len(),
                out.display()
            );
        }
        format!(
            "ingested {}: {} poses ({} identify, {} verify), {} rejected; frame {} (squareness {:+.4} deg, straightness {}) -> {}",
            raw.display(),
            self.poses,
            self.identify,
            self.verify,
            self.rejects.len(),
            self.construction.as_str(),
            self.squareness_deg,
            self.lines.iter().map(|(a, r)| format!("{a} rms {r:.4} mm")).collect::<Vec<_>>().join(", "),
            out.display()
        )
    }
}

/// `frame.json` of an ingest.
pub fn frame_json(machine: &Machine, ing: &Ingested, opts: &IngestOptions, inputs: &[InputHash]) -> FrameJson {
    let f = &ing.frame;
    let r = f.rotation;
    FrameJson {
        schema: dataset::SCHEMA,
        written_by: dataset::writer(),
        machine: MachineId::of(machine),
        construction: f.construction,
        construction_note: f.construction.note().into(),
        origin_tracker_mm: f.origin,
        axes_in_tracker: frame_json::Axes { x: r[0], y: r[1], z: r[2] },
        squareness_deg: f.squareness_deg,
        lines: f
            .lines
            .iter()
            .map(|l| frame_json::LineJson {
                axis: l.joint.clone(),
                points: l.points,
                direction_tracker: l.direction,
                straightness_rms_mm: l.rms_mm,
                straightness_max_mm: l.max_mm,
                deviations: l.deviations.clone(),
            })
            .collect(),
        length_unit: ing.unit.clone(),
        poses: ing.poses.len(),
        rejects: ing.rejects.len(),
        options: serde_json::to_value(opts).unwrap_or_default(),
        inputs: inputs.to_vec(),
        warnings: ing.warnings.clone(),
        instrument: instrument(&opts.tracker, f),
        uncertainty: opts.uncertainty,
    }
}

/// The session's tracker where `[tracker]` gives its MPE, with its position carried
/// into the base frame as the points are (`R (p - O)`).
fn instrument(t: &super::tracker_log::TrackerOptions, f: &super::frame::BaseFrame) -> Option<Instrument> {
    let mpe = t.mpe?;
    let at = t.position_mm.unwrap_or([0.0; 3]);
    let base = f.to_base(&nalgebra::Vector3::from(at));
    Some(Instrument {
        mpe,
        position_tracker_mm: at,
        position_base_mm: [base.x, base.y, base.z],
        smr_centring_um: t.smr_centring_um,
    })
}

/// Write the dataset's ingest files into `dir` (a staging folder: the caller swaps
/// it in whole), `frame.json` last. Returns the hashes of `poses.parquet` and
/// `machine.toml` as written (the fit's inputs).
pub fn write_all(
    dir: &Path,
    machine: &Machine,
    ing: &Ingested,
    opts: &IngestOptions,
    inputs: &[InputHash],
) -> anyhow::Result<Vec<InputHash>> {
    let (poses, points) = rayon::join(
        || table::write_parquet(&dir.join(dataset::POSES), &mut dataset::records::poses_frame(machine, &ing.poses)?),
        || table::write_parquet(&dir.join(dataset::POINTS), &mut dataset::records::points_frame(&ing.points)?),
    );
    let poses = poses?;
    points?;
    table::write_parquet(&dir.join(dataset::REJECTS), &mut dataset::records::rejects_frame(&ing.rejects)?)?;
    let write = |name: &str, bytes: &[u8]| {
        let path = dir.join(name);
        crate::atomic::write(&path, bytes).map_err(anyhow::Error::from)
    };
    write(dataset::MACHINE, machine.text.as_bytes())?;
    write(dataset::FRAME, dataset::json::to_string(&frame_json(machine, ing, opts, inputs))?.as_bytes())?;
    let poses = InputHash { file: dataset::POSES.to_string(), blake3: poses };
    Ok(vec![poses, dataset::hash(dataset::MACHINE, machine.text.as_bytes())])
}

/// Read a session folder and ingest it, without writing anything.
pub fn read_and_ingest(
    raw: &Path,
    machine: &Machine,
    opts: &IngestOptions,
) -> anyhow::Result<(Ingested, Vec<InputHash>)> {
    if let Some(spec) = &opts.table {
        let path = session_file(raw, &spec.file)?;
        let bytes = std::fs::read(&path)
            .map_err(|e| DataError(format!("cannot read {}: {}", path.display(), io_reason(&e))))?;
        let ing = super::table_session::ingest(&bytes, &spec.file, spec, machine)
            .map_err(|e| DataError(format!("{}: {e}", raw.display())))?;
        return Ok((ing, vec![dataset::hash(&spec.file, &bytes)]));
    }
    if raw.join(tracker_log::TRACKER_LOG).exists() {
        return ingest_tracker_session(raw, machine, opts);
    }
    let files = read_session(raw, &opts.axes_file)?;
    let (axes_name, axes_bytes) = &files.axes;
    let all: Vec<(&String, &Vec<u8>)> =
        files.exports.iter().map(|(n, b)| (n, b)).chain(std::iter::once((axes_name, axes_bytes))).collect();
    let inputs: Vec<InputHash> = all.par_iter().map(|(n, b)| dataset::hash(n, b)).collect();
    if files.exports.is_empty() {
        let also = if files.skipped.is_empty() {
            String::new()
        } else {
            let s: Vec<String> =
                files.skipped.iter().map(|(n, why)| format!("{}: {why}", crate::text::shown(n))).collect();
            format!(" (skipped {})", s.join("; "))
        };
        return Err(DataError(format!(
            "{}: no Spatial Analyzer export (*.txt, *.csv){also}: add the session's point exports",
            raw.display()
        ))
        .into());
    }
    let SessionFiles { exports, axes, skipped } = files;
    let mut ing = session::ingest_owned(exports, axes, machine, opts)
        .map_err(|e| DataError(format!("{}: {e}", raw.display())))?;
    for (n, why) in &skipped {
        ing.warnings.push(format!("{} skipped: {why}", crate::text::shown(n)));
    }
    Ok((ing, inputs))
}

/// Ingest the session folder `raw` into the dataset folder `out` (replaced whole).
pub fn ingest_folder(
    raw: &Path,
    out: &Path,
    machine: &Machine,
    opts: &IngestOptions,
    progress: &dyn Progress,
) -> anyhow::Result<Summary> {
    let mut summary = None;
    crate::atomic::check_apart(&[("output", out), ("session", raw)])?;
    crate::atomic::replace_dir(out, dataset::KIND, |dir| -> anyhow::Result<()> {
        summary = Some(ingest_into(raw, dir, machine, opts, progress)?);
        Ok(())
    })?;
    summary.ok_or_else(|| anyhow::anyhow!("the ingest of {} wrote nothing", raw.display()))
}

/// The machine a session is ingested with: for a frame identified with the model, one
/// with a base frame link to carry it (a machine tool's file has none: its frame comes
/// from O, LX and LY), and whether that link was added.
pub fn machine_for(machine: &Machine, opts: &IngestOptions) -> Result<(Machine, bool), String> {
    let added =
        opts.construction == frame_json::Construction::Fit && !crate::machine::tracker_frame::has_base_frame(machine);
    if added {
        Ok((crate::machine::tracker_frame::with_base_frame(machine).map_err(|e| e.to_string())?, true))
    } else {
        Ok((machine.clone(), false))
    }
}

/// What every ingest does once the poses are read: a session that kept none is a data
/// error naming the cause (`shown` names the session), and an added base frame link
/// is said.
pub fn settle(shown: &Path, machine: &Machine, added: bool, ing: &mut Ingested) -> Result<(), DataError> {
    if ing.poses.is_empty() {
        return Err(super::nothing_usable::error(shown, ing));
    }
    if added {
        ing.warnings.push(format!(
            "frame fit: machine {} has no base frame link; one was added (base_x .. base_rz, identified with the model, identify = \"auto\"), and the dataset's machine.toml has it",
            machine.name
        ));
    }
    Ok(())
}

/// A session folder read and ingested in memory: the machine it was read with (a base
/// frame link added where the frame is identified with the model), what ingest made of
/// it, and its inputs' hashes.
pub struct Read {
    pub machine: Machine,
    pub ingested: Ingested,
    pub inputs: Vec<InputHash>,
}

/// Read and ingest the session folder `raw`; nothing is written.
pub fn read(raw: &Path, machine: &Machine, opts: &IngestOptions, progress: &dyn Progress) -> anyhow::Result<Read> {
    progress.stage(&format!("ingest {}", raw.display()));
    let (machine, added) = machine_for(machine, opts).map_err(|e| DataError(format!("{}: {e}", raw.display())))?;
    let (mut ingested, inputs) = read_and_ingest(raw, &machine, opts)?;
    settle(raw, &machine, added, &mut ingested)?;
    Ok(Read { machine, ingested, inputs })
}

impl Summary {
    /// What an ingest did, from what it made.
    pub fn of(ing: &Ingested) -> Summary {
        let verify = ing.poses.iter().filter(|p| p.set == dataset::Set::Verify).count();
        Summary {
            poses: ing.poses.len(),
            identify: ing.poses.len() - verify,
            verify,
            construction: ing.frame.construction,
            squareness_deg: ing.frame.squareness_deg,
            lines: ing.frame.lines.iter().map(|l| (l.joint.clone(), l.rms_mm)).collect(),
            rejects: ing.rejects.clone(),
            warnings: ing.warnings.clone(),
        }
    }
}

/// Ingest `raw` into the (new, empty) folder `dir`: the caller makes it appear whole.
pub fn ingest_into(
    raw: &Path,
    dir: &Path,
    machine: &Machine,
    opts: &IngestOptions,
    progress: &dyn Progress,
) -> anyhow::Result<Summary> {
    let r = read(raw, machine, opts, progress)?;
    write_all(dir, &r.machine, &r.ingested, opts, &r.inputs)?;
    let summary = Summary::of(&r.ingested);
    // a million points' rows take 50 ms to free: off the path to the answer
    rayon::spawn(move || drop(r));
    Ok(summary)
}
