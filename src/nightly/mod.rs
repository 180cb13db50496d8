//! Nightly runs: every session folder under a root, oldest first, processed once for
//! the same inputs and configuration, with the parameters' drift tracked in
//! `history.parquet`.
//!
//! Crash safety: a session is assembled in a staging folder and swapped in whole, and
//! its rows are appended to the history (written whole, then renamed) only after
//! that. The history is the commit point: a run killed at any moment leaves the
//! history as before or with the session complete, and the next run redoes whatever
//! was not committed.

pub mod drift;
pub mod history;
pub mod lock;
pub mod report;
pub mod spc;

use crate::machine::Machine;
use crate::pipeline::Pipeline;
use crate::progress::Progress;
use history::Row;
use std::path::{Path, PathBuf};

#[derive(Debug, Default)]
pub struct Outcome {
    pub processed: Vec<String>,
    pub skipped: Vec<String>,
    /// Sessions that could not be processed, with the error.
    pub failed: Vec<(String, String)>,
    /// Entries of the root that are not sessions (a broken link), with the reason.
    pub not_sessions: Vec<(String, String)>,
    /// Sessions of this run that raised a drift alarm (shift or trend).
    pub alarms: Vec<drift::Verdict>,
    /// (session, poses rejected) of sessions with more rejected poses than the
    /// pipeline allows (`[drift] max_rejected`).
    pub too_many_rejected: Vec<(String, u32)>,
    /// What each processed session gave, in the order processed.
    pub summaries: Vec<crate::pipeline::SessionSummary>,
}

/// Content key of a session: every file in its folder (by name), the settings and
/// the machine file.
pub fn session_key(dir: &Path, p: &Pipeline, machine_bytes: &[u8]) -> anyhow::Result<String> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().map(|t| t.is_file()).unwrap_or(false))
        .map(|e| e.path())
        .collect();
    names.sort();
    let mut h = blake3::Hasher::new();
    for n in &names {
        h.update(n.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default().as_bytes());
        h.update(&[0]);
        h.update(&std::fs::read(n)?);
        h.update(&[0]);
    }
    // every stage's settings, as the stages take them: a setting added to a stage
    // enters the key without a hand edit here
    let s = p.stage_settings();
    h.update(serde_json::to_string(&s)?.as_bytes());
    h.update(machine_bytes);
    // a tracker file the session's dataset.toml names lies outside the session: its
    // values enter the key (a dataset.toml that cannot be read fails at ingest; one
    // without the key leaves the key as it was)
    let names_file = std::fs::read_to_string(dir.join(crate::ingest::stage::DATASET_TOML))
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("tracker_file"));
    if names_file && let Ok(layer) = crate::ingest::stage::dataset_layer(dir) {
        h.update(serde_json::to_string(&layer.tracker)?.as_bytes());
    }
    Ok(h.finalize().to_hex().to_string())
}

/// Where a re-baseline may start: a session folder of the raw root `raw`, or the time
/// of a session still to come (`YYYY-MM-DD`, optionally `THHMM[SS]`). Anything else
/// is refused: a typo would start a baseline that no session reaches, and the charts
/// would judge nothing from then on.
pub fn check_rebaseline(raw: &Path, session: &str) -> Result<(), crate::error::UsageError> {
    let (dirs, _) = session_dirs(raw).map_err(|e| crate::error::UsageError(format!("--rebaseline: {e}")))?;
    let names: Vec<String> =
        dirs.iter().filter_map(|d| d.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
    if names.iter().any(|n| n == session) || parse_name_time(session).is_some() {
        return Ok(());
    }
    let last: Vec<&str> = names.iter().rev().take(3).map(String::as_str).collect();
    Err(crate::error::UsageError(format!(
        "--rebaseline {}: no session folder of that name in {}, nor a session time (YYYY-MM-DD or YYYY-MM-DDTHHMM): give the first session after the maintenance{}",
        crate::text::shown(session),
        raw.display(),
        if last.is_empty() { String::new() } else { format!(" (the latest: {})", last.join(", ")) }
    )))
}

/// When a session was measured: a `YYYY-MM-DD` (optionally `THHMM[SS]`) prefix of
/// its folder name, else the newest modification time of its files.
pub fn session_time_ms(dir: &Path) -> i64 {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    if let Some(t) = parse_name_time(&name) {
        return t;
    }
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok()?.metadata().ok()?.modified().ok())
        .filter_map(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map(|d| d.as_millis() as i64)
        .max()
        .unwrap_or(0)
}

fn parse_name_time(name: &str) -> Option<i64> {
    let b = name.as_bytes();
    let digits = |r: std::ops::Range<usize>| -> Option<i64> {
        let s = name.get(r)?;
        s.bytes().all(|c| c.is_ascii_digit()).then(|| s.parse().ok())?
    };
    if b.len() < 10 || b[4] != b'-' || b[7] != b'-' {
        return None;
    }
    let (y, m, d) = (digits(0..4)?, digits(5..7)?, digits(8..10)?);
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) {
        return None;
    }
    let (mut hh, mut mm, mut ss) = (0, 0, 0);
    if b.len() >= 15 && (b[10] == b'T' || b[10] == b'_') {
        hh = digits(11..13)?;
        mm = digits(13..15)?;
        ss = digits(15..17).unwrap_or(0);
    }
    crate::time::civil_ms(y as i32, m as u32, d as u32, hh as u32, mm as u32, ss as u32)
}

/// An entry of a nightly root that is not a session: (name, why).
pub type NotASession = (String, String);

/// Session folders under `root`, oldest first (by name: name them by date). A link to
/// a folder is a session too; entries that are neither (a broken link) come back in
/// the second list, with the reason.
pub fn session_dirs(root: &Path) -> anyhow::Result<(Vec<PathBuf>, Vec<NotASession>)> {
    let entries = std::fs::read_dir(root).map_err(|e| {
        crate::error::DataError(format!(
            "cannot read the nightly root {}: {}: point `raw` at it",
            root.display(),
            crate::error::io_reason(&e)
        ))
    })?;
    let mut dirs = Vec::new();
    let mut not_sessions = Vec::new();
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        let kind = e.file_type().ok();
        if kind.is_some_and(|t| t.is_dir()) {
            dirs.push(e.path());
        } else if kind.is_some_and(|t| t.is_symlink()) {
            if e.path().is_dir() {
                dirs.push(e.path());
            } else {
                not_sessions.push((name, "a link that leads to no folder".into()));
            }
        }
    }
    dirs.sort();
    Ok((dirs, not_sessions))
}

/// Process one session into `processed_root/<session>` and return its history rows
/// and what it gave.
fn process_session(
    raw: &Path,
    name: &str,
    p: &Pipeline,
    machine: &Machine,
    key: &str,
    progress: &dyn Progress,
) -> anyhow::Result<(Vec<Row>, crate::pipeline::SessionSummary)> {
    let dest = p.processed_dir().join(name);
    let reports = p.reports_dir().join(name);
    let staged = crate::pipeline::stage_session(
        raw,
        &dest,
        &reports,
        p,
        machine,
        &[(crate::dataset::RUN_KEY, key.as_bytes())],
        progress,
    )?;
    // the rows before the swap: a session whose history rows cannot be made leaves
    // its earlier outputs as they were
    let rows = history_rows(&staged.run.fitted, name, key, session_time_ms(raw));
    let run = staged.commit()?;
    Ok((rows, run.summary(raw, &dest, &reports)))
}

/// The history rows of one fitted session. Everything is taken from the fit and the
/// machine it was fitted with (the dataset's, which ingest may have given a base
/// frame link the pipeline's machine does not have): a row's parameter is the fit's
/// own name for it, never an index into another machine.
fn history_rows(fitted: &crate::fit::stage::Fitted, session: &str, key: &str, time_ms: i64) -> Vec<Row> {
    let rep = &fitted.report;
    let machine = &fitted.machine;
    let temperature = mean_temperature(&fitted.poses);
    let v = rep.verification.as_ref();
    rep.fit
        .names
        .iter()
        .enumerate()
        .map(|(c, name)| Row {
            machine: machine.name.clone(),
            session: session.to_string(),
            key: key.to_string(),
            time_ms,
            parameter: name.clone(),
            unit: machine.param_index(name).map_or("", |i| machine.params[i].unit.as_str()).to_string(),
            identified: rep.fit.identified[c],
            std: rep.reported_std(c),
            std_total: rep.session_std(c),
            verify_position_before: v.map_or(f64::NAN, |t| t.before.position_mean),
            verify_position_after: v.map_or(f64::NAN, |t| t.after.position_mean),
            verify_orientation_after: v.map_or(f64::NAN, |t| t.after.orientation_mean),
            reduced_chi2: rep.fit.reduced_chi2,
            temperature,
            written_by: crate::version::long(),
            rejected: rep.rejected.len() as u32,
            ..Row::default()
        })
        .collect()
}

/// The session's mean temperature when its poses carry one (tracker-log sessions).
fn mean_temperature(poses: &[crate::fit::PoseIn]) -> Option<f64> {
    let v: Vec<f64> = poses.iter().filter_map(|p| p.env.map(|e| e[0])).filter(|x| x.is_finite()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Whether `e` is the system's failure (the disk full, a file too large for the
/// limit, a read-only or vanished file system) rather than the session's.
fn is_system_failure(e: &anyhow::Error) -> bool {
    use std::io::ErrorKind::*;
    e.chain().filter_map(|c| c.downcast_ref::<std::io::Error>()).any(|io| {
        matches!(io.kind(), StorageFull | QuotaExceeded | FileTooLarge | ReadOnlyFilesystem | OutOfMemory)
            || io.raw_os_error() == Some(5) // EIO
    })
}

/// Run a nightly pipeline (resolved).
pub fn run(p: &Pipeline, machine: &Machine, progress: &dyn Progress) -> anyhow::Result<Outcome> {
    let root = p.processed_dir();
    crate::atomic::check_apart(&[("processed root", &root), ("reports root", &p.reports_dir()), ("raw root", &p.raw)])?;
    let _lock = lock::acquire(&root)?;
    let mut out = Outcome::default();
    // `sessions` mode: every new session processed, no control limits
    let drift_on = p.mode == crate::pipeline::Mode::Nightly;
    crate::atomic::write(&root.join(crate::dataset::RUN), p.to_toml().as_bytes())?;
    let machine_bytes = machine.text.as_bytes();
    let hist_path = root.join(history::HISTORY_NAME);
    let mut hist = history::read(&hist_path)?;
    // the reference, once it is estimated, judges the rest of the run: estimating it
    // (its limits' calibration) once per run, not once per session
    let mut stored: Option<drift::Stored> = None;
    let (dirs, not_sessions) = session_dirs(&p.raw)?;
    out.not_sessions = not_sessions;
    for dir in dirs {
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let key = session_key(&dir, p, machine_bytes)?;
        if hist.iter().any(|r| r.session == name && r.key == key) {
            out.skipped.push(name);
            continue;
        }
        progress.stage(&format!("session {}", crate::text::shown(&name)));
        match process_session(&dir, &name, p, machine, &key, progress) {
            // a full disk, a read-only folder: the system's failure, not the session's,
            // and every later session would meet it too; earlier outputs stay whole
            Err(e) if is_system_failure(&e) => return Err(e),
            Err(e) => {
                out.failed.push((name, crate::error::chain_message(&e)));
            }
            Ok((rows, summary)) => {
                out.summaries.push(summary);
                // a session processed before with other inputs is replaced
                hist.retain(|r| r.session != name);
                let rejected = rows.first().map_or(0, |r| r.rejected);
                if drift_on && rejected as usize > p.drift.max_rejected {
                    out.too_many_rejected.push((name.clone(), rejected));
                }
                hist.extend(rows);
                // in session order: a session processed again takes its place back
                hist.sort_by(|a, b| a.session.cmp(&b.session));
                // a baseline session processed again makes the reference stale
                if stored.as_ref().is_some_and(|s| s.keys.iter().any(|(k, _)| *k == name)) {
                    stored = None;
                }
                if drift_on {
                    if stored.as_ref().is_none_or(|s| s.reference.is_none()) {
                        stored = Some(drift::reference(&root, &hist, p)?);
                    }
                    let Some(s) = &stored else { continue };
                    if let Some(v) = drift::judge_session(&mut hist, s, &name)
                        && v.alarm != spc::Alarm::None
                    {
                        out.alarms.push(v);
                    }
                }
                progress.stage(&format!("history {}", crate::text::shown(&name)));
                history::write(&hist_path, &hist)?;
                out.processed.push(name);
            }
        }
    }
    // the machine's drift report, rewritten every run so that a crash cannot leave it stale
    if drift_on {
        report::write(&p.reports_dir().join("drift"), &hist, p)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn session_names_give_their_time() {
        assert_eq!(parse_name_time("1970-01-02"), Some(86_400_000));
        assert_eq!(parse_name_time("2026-12-14T0230"), Some(1_797_215_400_000));
        assert_eq!(parse_name_time("night07"), None);
        assert_eq!(parse_name_time("2026-13-01"), None);
    }

    #[test]
    fn a_tracker_file_outside_the_session_enters_its_key() {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("raw/s1");
        std::fs::create_dir_all(&session).unwrap();
        std::fs::write(session.join("dataset.toml"), "tracker_file = \"../../at960.toml\"\n").unwrap();
        let at = |um: f64| {
            let mpe = format!(
                "mpe = {{ distance_um = {um}, distance_um_per_m = 6, transverse_um = 15, transverse_um_per_m = 6 }}\n"
            );
            std::fs::write(dir.path().join("at960.toml"), mpe).unwrap();
        };
        let p = Pipeline::from_toml("machine = \"compound5\"\nraw = \"raw\"\n", &dir.path().join("p.toml")).unwrap();
        at(15.0);
        let first = session_key(&session, &p, b"m").unwrap();
        assert_eq!(first, session_key(&session, &p, b"m").unwrap());
        at(20.0);
        assert_ne!(
            first,
            session_key(&session, &p, b"m").unwrap(),
            "the instrument's new MPE changes the session's results"
        );
    }
}
