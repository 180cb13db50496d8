//! Drift of a machine across nightly sessions: the in-control reference of its
//! parameters (phase I, estimated from the first `baseline` sessions and frozen in
//! `reference.json`), and each later session judged by the charts of [`super::spc`].
//!
//! `reference.json` is derived from the history alone (the baseline sessions' values
//! and std, and their fits' correlations), so that a run killed after writing it and
//! before committing the history rebuilds the same one. A re-baseline after a
//! documented maintenance (`meta run --rebaseline <session>`) writes a pending
//! reference that starts at that session; the old one is kept beside it.

use super::history::{self, Judged, Row};
use super::spc::{self, Alarm, Reference};
use crate::pipeline::{Pipeline, ReferenceMode};
use std::path::Path;

pub const REFERENCE_NAME: &str = "reference.json";

/// What `reference.json` holds: the first session of the baseline, and the reference
/// once estimated (None while the baseline is not complete).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stored {
    pub start: Option<String>,
    /// Why the baseline starts there (a re-baseline's note).
    pub note: String,
    pub reference: Option<Reference>,
    /// (session, content key) of each baseline session the reference was estimated
    /// from: a baseline session processed again (other inputs or settings) makes the
    /// frozen reference stale, and it is estimated again. Empty in a reference.json
    /// from before it existed.
    #[serde(default)]
    pub keys: Vec<(String, String)>,
}

impl Stored {
    /// Whether the baseline sessions in `hist` are still the ones it was built from.
    fn current(&self, hist: &[Row]) -> bool {
        self.keys.iter().all(|(s, k)| hist.iter().filter(|r| r.session == *s).all(|r| r.key == *k))
    }
}

impl Stored {
    /// The reference's name in the history: its baseline's first and last session.
    pub fn id(&self) -> String {
        match &self.reference {
            Some(r) => format!("{}..{}", r.sessions.first().map_or("", |s| s), r.sessions.last().map_or("", |s| s)),
            None => format!("baseline from {}", self.start.as_deref().unwrap_or("the first session")),
        }
    }
}

fn read(root: &Path) -> anyhow::Result<Option<Stored>> {
    let path = root.join(REFERENCE_NAME);
    if !path.exists() {
        return Ok(None);
    }
    let bytes = std::fs::read(&path)?;
    serde_json::from_slice(&bytes).map(Some).map_err(|e| {
        crate::error::DataError(format!(
            "{}: {e}: delete it to estimate the reference again from the history, or restore it",
            path.display()
        ))
        .into()
    })
}

fn write(root: &Path, s: &Stored) -> anyhow::Result<()> {
    crate::atomic::write(&root.join(REFERENCE_NAME), serde_json::to_string_pretty(s)?.as_bytes())?;
    Ok(())
}

/// Start a new baseline at `session` (after a documented maintenance): the current
/// reference is kept as `reference-<its id>.json`, and the sessions from `session` on
/// build the next one.
pub fn rebaseline(root: &Path, session: &str) -> anyhow::Result<()> {
    std::fs::create_dir_all(root)?;
    if let Some(old) = read(root)? {
        let id: String =
            old.id().chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
        crate::atomic::write(
            &root.join(format!("reference-{id}.json")),
            serde_json::to_string_pretty(&old)?.as_bytes(),
        )?;
    }
    write(
        root,
        &Stored {
            start: Some(session.to_string()),
            note: format!("re-baseline at {session}"),
            reference: None,
            keys: Vec::new(),
        },
    )
}

/// The sessions of the history from `start` on, in order.
fn sessions_from<'a>(hist: &'a [Row], start: Option<&str>) -> Vec<&'a str> {
    history::sessions(hist).into_iter().filter(|s| start.is_none_or(|t| *s >= t)).collect()
}

/// The reference that judges sessions now: the frozen one, or estimated from the
/// history when its baseline is complete (and then frozen). None while it is not.
pub fn reference(root: &Path, hist: &[Row], p: &Pipeline) -> anyhow::Result<Stored> {
    let stored = read(root)?;
    let start = stored.as_ref().and_then(|s| s.start.clone());
    let note = stored.as_ref().map(|s| s.note.clone()).unwrap_or_default();
    if let (Some(s), ReferenceMode::Frozen) = (&stored, p.drift.reference)
        && s.reference.is_some()
        && s.current(hist)
    {
        return Ok(s.clone());
    }
    let sessions = sessions_from(hist, start.as_deref());
    let mut out = Stored { start, note, reference: None, keys: Vec::new() };
    if sessions.len() >= p.drift.baseline {
        let base = &sessions[..p.drift.baseline];
        out.reference = Some(estimate(hist, base, &p.processed_dir(), p)?);
        out.keys = base
            .iter()
            .filter_map(|s| hist.iter().find(|r| r.session == *s).map(|r| (s.to_string(), r.key.clone())))
            .collect();
        write(root, &out)?;
    } else if stored.as_ref() != Some(&out) && stored.is_some() {
        write(root, &out)?;
    }
    Ok(out)
}

/// Values of `names` for `session`, or None where the session lacks one.
fn values(hist: &[Row], session: &str, names: &[String]) -> Option<Vec<f64>> {
    names
        .iter()
        .map(|n| hist.iter().find(|r| r.session == session && r.parameter == *n).map(|r| r.identified))
        .collect()
}

fn estimate(hist: &[Row], base: &[&str], processed: &Path, p: &Pipeline) -> anyhow::Result<Reference> {
    let names: Vec<String> = hist.iter().filter(|r| r.session == base[0]).map(|r| r.parameter.clone()).collect();
    let mut sessions = Vec::new();
    for s in base {
        let v = values(hist, s, &names).ok_or_else(|| {
            crate::error::DataError(format!(
                "baseline session {s} does not identify the same parameters as {}: keep the machine file and --fix the same over the baseline",
                base[0]
            ))
        })?;
        sessions.push((s.to_string(), v));
    }
    // the model covariance: the sessions' mean covariance with the frame's share
    // (covariance.parquet); where a session has none, its std_total with its fit's
    // correlation, or the identity correlation
    let k = names.len();
    let (sum, found) = mean_matrix(processed, base, crate::dataset::COVARIANCE, &names);
    if found == base.len() {
        return Ok(spc::reference(&names, &sessions, &sum, p.drift.arl0, p.seed)?);
    }
    let std: Vec<f64> = names
        .iter()
        .map(|n| {
            let v: Vec<f64> = hist
                .iter()
                .filter(|r| r.parameter == *n && base.contains(&r.session.as_str()))
                .map(|r| r.std_total)
                .collect();
            (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
        })
        .collect();
    let (rho, count) = mean_matrix(processed, base, crate::dataset::CORRELATION, &names);
    let model: Vec<Vec<f64>> = (0..k)
        .map(|i| {
            (0..k)
                .map(|j| {
                    let r = if count > 0 { rho[i][j] } else { f64::from(u8::from(i == j)) };
                    r * std[i] * std[j]
                })
                .collect()
        })
        .collect();
    Ok(spc::reference(&names, &sessions, &model, p.drift.arl0, p.seed)?)
}

/// The mean of a square table (`file`, a column per name) over the sessions that have
/// it whole, and how many do.
fn mean_matrix(processed: &Path, sessions: &[&str], file: &str, names: &[String]) -> (Vec<Vec<f64>>, usize) {
    let k = names.len();
    let mut sum = vec![vec![0.0; k]; k];
    let mut found = 0usize;
    for s in sessions {
        let path = processed.join(s).join(file);
        if let Ok(c) = crate::dataset::fit_tables::read_correlation(&path, names)
            && c.iter().flatten().all(|v| v.is_finite())
        {
            sum.iter_mut().flatten().zip(c.iter().flatten()).for_each(|(a, b)| *a += b);
            found += 1;
        }
    }
    sum.iter_mut().flatten().for_each(|v| *v /= found.max(1) as f64);
    (sum, found)
}

/// A session's verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub session: String,
    pub alarm: Alarm,
    pub named: Vec<String>,
    pub t2: f64,
    pub t2_limit: f64,
    pub mewma: f64,
    pub mewma_limit: f64,
    /// The first parameter named: its own chart's statistic (the regression-adjusted
    /// z of a shift, its EWMA of a trend) and that chart's limit.
    pub lead: Option<(String, f64, f64)>,
    /// Each named parameter's change from the reference mean, in its unit: (name,
    /// this session's value - the reference's, unit).
    pub changes: Vec<(String, f64, String)>,
}

/// Judge `session` (in `hist` already) against `stored`, filling its rows' chart
/// columns. The charts run over the sessions after the reference's baseline, in
/// order, up to this one. A session of the baseline is marked so.
pub fn judge_session(hist: &mut [Row], stored: &Stored, session: &str) -> Option<Verdict> {
    let id = stored.id();
    let Some(r) = &stored.reference else {
        mark(hist, session, Judged::Baseline, &id);
        return None;
    };
    if r.sessions.iter().any(|s| s == session) || r.screened.iter().any(|s| s == session) {
        let what = if r.screened.iter().any(|s| s == session) { Judged::Screened } else { Judged::Baseline };
        mark(hist, session, what, &id);
        return None;
    }
    let last = r.sessions.iter().chain(&r.screened).max().cloned().unwrap_or_default();
    // one pass over the history: a run that processes a year of sessions judges each
    // against all before it
    let mut by_session: std::collections::HashMap<&str, std::collections::HashMap<&str, f64>> =
        std::collections::HashMap::new();
    for row in hist.iter().filter(|x| x.session.as_str() > last.as_str() && x.session.as_str() <= session) {
        by_session.entry(row.session.as_str()).or_default().insert(row.parameter.as_str(), row.identified);
    }
    let mut after: Vec<&str> = by_session.keys().copied().collect();
    after.sort_unstable();
    let xs: Option<Vec<Vec<f64>>> =
        after.iter().map(|s| r.names.iter().map(|n| by_session[s].get(n.as_str()).copied()).collect()).collect();
    let Some(judged) = xs.and_then(|xs| spc::judge(r, &xs)) else {
        mark(
            hist,
            session,
            Judged::Charts(spc::Alarm::None),
            &format!("{id} (not judged: other parameters than the reference's)"),
        );
        return None;
    };
    let j = judged.last()?;
    for row in hist.iter_mut().filter(|x| x.session == session) {
        row.t2 = j.t2;
        row.t2_limit = r.limits.t2;
        row.mewma = j.mewma;
        row.mewma_limit = r.limits.mewma;
        row.alarm = Judged::Charts(j.alarm);
        row.reference = id.clone();
        if let Some(c) = r.names.iter().position(|n| *n == row.parameter) {
            row.z = j.z[c];
            row.ewma = j.ewma[c];
            row.contribution = j.contribution[c];
            // the per-parameter shift chart's limits in the parameter's unit: about
            // the value the other parameters predict this session
            row.lower = j.expected[c] - r.limits.z * j.spread[c];
            row.upper = j.expected[c] + r.limits.z * j.spread[c];
            row.flagged = j.named.contains(&row.parameter);
        }
    }
    let lead = j.named.first().and_then(|n| {
        let c = r.names.iter().position(|m| m == n)?;
        match j.alarm {
            spc::Alarm::Shift => Some((n.clone(), j.z[c], r.limits.z)),
            spc::Alarm::Trend => Some((n.clone(), j.ewma[c], r.limits.ewma)),
            spc::Alarm::None => None,
        }
    });
    let changes = j
        .named
        .iter()
        .filter_map(|n| {
            let c = r.names.iter().position(|m| m == n)?;
            let row = hist.iter().find(|x| x.session == session && x.parameter == *n)?;
            Some((n.clone(), row.identified - r.mean[c], row.unit.clone()))
        })
        .collect();
    Some(Verdict {
        lead,
        changes,
        session: session.into(),
        alarm: j.alarm,
        named: j.named.clone(),
        t2: j.t2,
        t2_limit: r.limits.t2,
        mewma: j.mewma,
        mewma_limit: r.limits.mewma,
    })
}

fn mark(hist: &mut [Row], session: &str, alarm: Judged, reference: &str) {
    for row in hist.iter_mut().filter(|x| x.session == session) {
        row.alarm = alarm;
        row.reference = reference.into();
    }
}
