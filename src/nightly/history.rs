//! `history.parquet` in a nightly root: one row per processed session and parameter,
//! appended as each session completes. It is the commit point of a nightly run: a
//! session counts as processed when its rows are here with the same input key.

use super::spc::Alarm;
use crate::table;
use polars::prelude::*;
use std::path::Path;

pub const HISTORY_NAME: &str = "history.parquet";

/// What the drift charts said of a session: the history's `alarm` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Judged {
    /// Not judged (yet): a `sessions` run, or no reference.
    #[default]
    Pending,
    /// One of the reference's baseline sessions.
    Baseline,
    /// A session of the baseline window screened out of the reference as an outlier.
    Screened,
    /// Judged against the reference.
    Charts(Alarm),
}

impl Judged {
    pub const ALL: [Judged; 6] = [
        Judged::Pending,
        Judged::Baseline,
        Judged::Screened,
        Judged::Charts(Alarm::None),
        Judged::Charts(Alarm::Shift),
        Judged::Charts(Alarm::Trend),
    ];

    /// The cell's text (empty when not judged).
    pub fn as_str(self) -> &'static str {
        match self {
            Judged::Pending => "",
            Judged::Baseline => "baseline",
            Judged::Screened => "screened",
            Judged::Charts(a) => a.as_str(),
        }
    }

    pub fn parse(text: &str) -> Option<Judged> {
        Judged::ALL.into_iter().find(|j| j.as_str() == text)
    }

    /// Whether the charts raised an alarm (a shift or a trend).
    pub fn is_alarm(self) -> bool {
        matches!(self, Judged::Charts(Alarm::Shift | Alarm::Trend))
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub machine: String,
    pub session: String,
    /// Content hash of the session's inputs and the settings that processed it.
    pub key: String,
    /// When the session was measured, ms since the epoch (UTC).
    pub time_ms: i64,
    pub parameter: String,
    pub unit: String,
    pub identified: f64,
    /// The std the session's report stands behind (`FitReport::reported_std`).
    pub std: f64,
    /// What one session's value scatters by: the cluster covariance's std with the
    /// base frame's share, the std the drift charts judge by.
    pub std_total: f64,
    pub flagged: bool,
    /// Control limits (NaN while the baseline is not complete, and for the baseline).
    pub lower: f64,
    pub upper: f64,
    pub verify_position_before: f64,
    pub verify_position_after: f64,
    pub verify_orientation_after: f64,
    pub reduced_chi2: f64,
    pub temperature: Option<f64>,
    /// The meta version and commit that processed the session.
    pub written_by: String,
    /// Identify poses the fit rejected as gross errors in this session.
    pub rejected: u32,
    /// The session's charts (the same on each of its rows; NaN in the baseline):
    /// Hotelling T^2 and the MEWMA against the reference, with their limits.
    pub t2: f64,
    pub t2_limit: f64,
    pub mewma: f64,
    pub mewma_limit: f64,
    /// What the charts said of the session.
    pub alarm: Judged,
    /// The reference that judged the session (its baseline sessions), or the baseline
    /// it belongs to.
    pub reference: String,
    /// This parameter's deviation in reference stds, its EWMA (standardised), and its
    /// MYT contribution to T^2 (how much T^2 falls without it).
    pub z: f64,
    pub ewma: f64,
    pub contribution: f64,
}

impl Default for Row {
    /// A row with no values: the limits and the charts unset (NaN), not judged.
    fn default() -> Row {
        Row {
            machine: String::new(),
            session: String::new(),
            key: String::new(),
            time_ms: 0,
            parameter: String::new(),
            unit: String::new(),
            identified: f64::NAN,
            std: f64::NAN,
            std_total: f64::NAN,
            flagged: false,
            lower: f64::NAN,
            upper: f64::NAN,
            verify_position_before: f64::NAN,
            verify_position_after: f64::NAN,
            verify_orientation_after: f64::NAN,
            reduced_chi2: f64::NAN,
            temperature: None,
            written_by: String::new(),
            rejected: 0,
            t2: f64::NAN,
            t2_limit: f64::NAN,
            mewma: f64::NAN,
            mewma_limit: f64::NAN,
            alarm: Judged::Pending,
            reference: String::new(),
            z: f64::NAN,
            ewma: f64::NAN,
            contribution: f64::NAN,
        }
    }
}

// Long: a column per field of the row, each with its default for older histories.
pub fn read(path: &Path) -> anyhow::Result<Vec<Row>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let df = table::read_parquet(path)?;
    let s = |n: &str| table::str_column(&df, n, path);
    let f = |n: &str| table::f64_column(&df, n, path);
    let (machine, session, key, parameter, unit) =
        (s("machine")?, s("session")?, s("key")?, s("parameter")?, s("unit")?);
    let time = df
        .column("time")
        .and_then(|c| c.cast(&DataType::Int64))
        .map_err(|e| crate::error::DataError(format!("{}: column `time`: {e}", path.display())))?;
    let time: Vec<i64> = time.i64().map(|ca| ca.iter().map(|v| v.unwrap_or(0)).collect()).unwrap_or_default();
    let (identified, std, flagged, lower, upper) =
        (f("identified")?, f("std")?, f("flagged")?, f("lower")?, f("upper")?);
    let std_total = f("std_total")?;
    // histories of meta before this column say nothing of who wrote them
    let written_by = s("written_by").unwrap_or_else(|_| vec!["unknown".into(); df.height()]);
    let rejected = f("rejected").unwrap_or_else(|_| vec![0.0; df.height()]);
    // histories from before the multivariate charts have none of their columns
    let nan = |n: &str| f(n).unwrap_or_else(|_| vec![f64::NAN; df.height()]);
    let (t2, t2_limit, mewma, mewma_limit) = (nan("t2"), nan("t2_limit"), nan("mewma"), nan("mewma_limit"));
    let (z, ewma, contribution) = (nan("z"), nan("ewma"), nan("contribution"));
    let alarm = match s("alarm") {
        Ok(cells) => cells
            .iter()
            .enumerate()
            .map(|(r, c)| {
                Judged::parse(c).ok_or_else(|| {
                    crate::error::DataError(format!(
                        "{}: row {}: alarm `{}` is none of {}: the history is damaged; restore it from a backup or move it away to rebuild it",
                        path.display(),
                        r + 1,
                        crate::text::shown(c),
                        Judged::ALL.map(|j| format!("`{}`", j.as_str())).join(", ")
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?,
        // histories from before the charts judged nothing
        Err(_) => vec![Judged::Pending; df.height()],
    };
    let reference = s("reference").unwrap_or_else(|_| vec![String::new(); df.height()]);
    let (vpb, vpa, voa, red, temp) = (
        f("verify_position_before")?,
        f("verify_position_after")?,
        f("verify_orientation_after")?,
        f("reduced_chi2")?,
        f("temperature")?,
    );
    Ok((0..df.height())
        .map(|r| Row {
            machine: machine[r].clone(),
            session: session[r].clone(),
            key: key[r].clone(),
            time_ms: time.get(r).copied().unwrap_or(0),
            parameter: parameter[r].clone(),
            unit: unit[r].clone(),
            identified: identified[r],
            std: std[r],
            std_total: std_total[r],
            flagged: flagged[r] > 0.5,
            lower: lower[r],
            upper: upper[r],
            verify_position_before: vpb[r],
            verify_position_after: vpa[r],
            verify_orientation_after: voa[r],
            reduced_chi2: red[r],
            temperature: temp[r].is_finite().then_some(temp[r]),
            written_by: written_by[r].clone(),
            rejected: if rejected[r].is_finite() { rejected[r] as u32 } else { 0 },
            t2: t2[r],
            t2_limit: t2_limit[r],
            mewma: mewma[r],
            mewma_limit: mewma_limit[r],
            alarm: alarm[r],
            reference: reference[r].clone(),
            z: z[r],
            ewma: ewma[r],
            contribution: contribution[r],
        })
        .collect())
}

pub fn frame(rows: &[Row]) -> PolarsResult<DataFrame> {
    let s = |pick: fn(&Row) -> &str| rows.iter().map(pick).collect::<Vec<_>>();
    let f = |pick: fn(&Row) -> f64| rows.iter().map(pick).collect::<Vec<_>>();
    let time = Column::new("time".into(), rows.iter().map(|r| r.time_ms).collect::<Vec<_>>())
        .cast(&DataType::Datetime(TimeUnit::Milliseconds, Some(TimeZone::UTC)))?;
    DataFrame::new(
        rows.len(),
        vec![
            Column::new("machine".into(), s(|r| &r.machine)),
            Column::new("session".into(), s(|r| &r.session)),
            time,
            Column::new("parameter".into(), s(|r| &r.parameter)),
            Column::new("unit".into(), s(|r| &r.unit)),
            Column::new("identified".into(), f(|r| r.identified)),
            Column::new("std".into(), f(|r| r.std)),
            Column::new("std_total".into(), f(|r| r.std_total)),
            Column::new("flagged".into(), rows.iter().map(|r| r.flagged).collect::<Vec<_>>()),
            Column::new("lower".into(), f(|r| r.lower)),
            Column::new("upper".into(), f(|r| r.upper)),
            Column::new("verify_position_before".into(), f(|r| r.verify_position_before)),
            Column::new("verify_position_after".into(), f(|r| r.verify_position_after)),
            Column::new("verify_orientation_after".into(), f(|r| r.verify_orientation_after)),
            Column::new("reduced_chi2".into(), f(|r| r.reduced_chi2)),
            Column::new("temperature".into(), rows.iter().map(|r| r.temperature).collect::<Vec<_>>()),
            Column::new("key".into(), s(|r| &r.key)),
            Column::new("written_by".into(), s(|r| &r.written_by)),
            Column::new("rejected".into(), rows.iter().map(|r| r.rejected).collect::<Vec<_>>()),
            Column::new("t2".into(), f(|r| r.t2)),
            Column::new("t2_limit".into(), f(|r| r.t2_limit)),
            Column::new("mewma".into(), f(|r| r.mewma)),
            Column::new("mewma_limit".into(), f(|r| r.mewma_limit)),
            Column::new("alarm".into(), s(|r| r.alarm.as_str())),
            Column::new("reference".into(), s(|r| &r.reference)),
            Column::new("z".into(), f(|r| r.z)),
            Column::new("ewma".into(), f(|r| r.ewma)),
            Column::new("contribution".into(), f(|r| r.contribution)),
        ],
    )
}

/// Write the whole history atomically (temporary file, then rename).
pub fn write(path: &Path, rows: &[Row]) -> anyhow::Result<()> {
    table::write_parquet(path, &mut frame(rows)?).map(drop)
}

/// The sessions of the history in the order they are processed (by name: a session
/// processed again, appended last, keeps its place among the others).
pub fn sessions(rows: &[Row]) -> Vec<&str> {
    let mut out: Vec<&str> = rows.iter().map(|r| r.session.as_str()).collect();
    out.sort_unstable();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_judgement_reads_back_and_a_damaged_cell_is_a_data_error_naming_its_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(HISTORY_NAME);
        let rows: Vec<Row> = Judged::ALL
            .iter()
            .enumerate()
            .map(|(i, &alarm)| Row { session: format!("s{i}"), alarm, ..Row::default() })
            .collect();
        write(&path, &rows).unwrap();
        let back = read(&path).unwrap();
        assert_eq!(back.iter().map(|r| r.alarm).collect::<Vec<_>>(), Judged::ALL.to_vec());
        assert!(Judged::ALL.iter().filter(|j| j.is_alarm()).count() == 2);
        // a cell no meta writes
        let mut df = frame(&rows).unwrap();
        let cells: Vec<&str> = (0..rows.len()).map(|i| if i == 2 { "alarm!" } else { "none" }).collect();
        df.with_column(Column::new("alarm".into(), cells)).unwrap();
        table::write_parquet(&path, &mut df).unwrap();
        let e = read(&path).unwrap_err();
        let m = e.to_string();
        assert!(e.downcast_ref::<crate::error::DataError>().is_some(), "{m}");
        assert!(m.contains("history.parquet") && m.contains("row 3") && m.contains("`alarm!`"), "{m}");
    }
}
