//! Unattended sessions: a tracker log (time-stamped samples with uncertainties and
//! temperature, pressure, humidity) and a timed axis log (arrive / leave per pose,
//! `017'` for the retracted tip), no operator-named points (docs/formats.md, last section).
//!
//! Points come from dwell windows: the samples between arrive + settle time and leave
//! (shifted by the clock offset between the logs), averaged, their spread as the
//! point's uncertainty. The samples are matched to windows with a polars as-of join
//! and aggregated with a group-by, so millions of samples stream through in seconds.
//! The points and the axis values then go through the same ingest as SA exports.

use super::sa::BadLine;
use crate::machine::Machine;
use polars::prelude::*;

pub const TRACKER_LOG: &str = "tracker.log.csv";
pub const AXES_LOG: &str = "axes.log.csv";

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerOptions {
    /// Seconds after arrive before samples count (the machine settles).
    pub settle_s: f64,
    /// Tracker clock minus machine clock (s): a sample stamped t was taken at machine
    /// time t - offset.
    pub clock_offset_s: f64,
    /// Fewer samples in a window reject the pose (a beam break).
    pub min_samples: usize,
    /// A larger 3-D spread (rms of the per-axis std, mm) rejects the pose: the machine
    /// was still moving or the beam was disturbed.
    pub max_spread_mm: f64,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        TrackerOptions { settle_s: 1.0, clock_offset_s: 0.0, min_samples: 10, max_spread_mm: 0.02 }
    }
}

impl TrackerOptions {
    /// Values that can be right: a NaN offset would otherwise become 0 s silently.
    pub fn check(&self) -> Result<(), String> {
        let day = 86_400.0;
        if !(self.settle_s >= 0.0 && self.settle_s < day) {
            return Err(format!("settle_s = {} must be a number of seconds from 0 to a day", self.settle_s));
        }
        if !(self.clock_offset_s.abs() < day) {
            return Err(format!("clock_offset_s = {} must be a number of seconds within a day", self.clock_offset_s));
        }
        if self.min_samples == 0 || !(self.max_spread_mm > 0.0 && self.max_spread_mm.is_finite()) {
            return Err(format!(
                "min_samples = {} and max_spread_mm = {} must be positive",
                self.min_samples, self.max_spread_mm
            ));
        }
        Ok(())
    }
}

fn read_csv(bytes: &[u8], name: &str, only: Option<&dyn Fn(&str) -> bool>) -> Result<DataFrame, String> {
    let mut opts = CsvReadOptions::default().with_has_header(true);
    if let Some(keep) = only {
        // read only the columns used (the header line says which are there)
        let header = bytes.split(|&b| b == b'\n').next().unwrap_or(b"");
        let header = String::from_utf8_lossy(header);
        let cols: Vec<PlSmallStr> =
            header.trim_end_matches('\r').split(',').map(str::trim).filter(|c| keep(c)).map(PlSmallStr::from).collect();
        opts = opts.with_columns(Some(cols.into()));
    }
    opts.into_reader_with_file_handle(std::io::Cursor::new(bytes))
        .finish()
        .map_err(|e| format!("{name}: not a readable CSV: {e}"))
}

/// `x[mm]` -> (`x`, `mm`), the name lower-cased.
fn split_header(h: &str) -> (String, String) {
    let (name, unit) = crate::units::split_header(h);
    (name.to_ascii_lowercase(), unit)
}

fn times(df: &DataFrame, name: &str) -> Result<Vec<i64>, String> {
    use rayon::prelude::*;
    let c = df.column("time").map_err(|_| format!("{name}: no `time` column"))?;
    let s = c.str().map_err(|_| format!("{name}: the `time` column is not text"))?;
    let text: Vec<Option<&str>> = s.iter().collect();
    text.par_iter()
        .enumerate()
        .map(|(r, v)| {
            v.and_then(crate::time::parse_stamp).ok_or_else(|| {
                format!(
                    "{name}, line {}: time `{}` is not an ISO 8601 stamp (2026-12-13T22:01:15.120Z)",
                    r + 2,
                    v.unwrap_or("")
                )
            })
        })
        .collect()
}

/// Column `want` (by name before its unit) as f64 times its unit's factor to mm.
fn length_column(df: &DataFrame, want: &str, name: &str) -> Result<Option<Series>, String> {
    for c in df.columns() {
        let (n, unit) = split_header(c.name());
        if n == want {
            let f = if unit.is_empty() {
                1.0
            } else {
                crate::units::length(&unit)
                    .ok_or_else(|| format!("{name}: unknown unit `{unit}` of column {}", c.name()))?
                    .mm
            };
            let s = c.cast(&DataType::Float64).map_err(|e| format!("{name}: column {}: {e}", c.name()))?;
            let s = s.as_materialized_series().clone() * f;
            return Ok(Some(s.with_name(want.into())));
        }
    }
    Ok(None)
}

fn plain_column(df: &DataFrame, want: &str) -> Option<Series> {
    df.columns()
        .iter()
        .find(|c| split_header(c.name()).0 == want)
        .and_then(|c| c.cast(&DataType::Float64).ok())
        .map(|c| c.as_materialized_series().clone().with_name(want.into()))
}

/// One dwell window's point.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowPoint {
    pub name: String,
    /// Line of the arrive event in the axis log.
    pub line: usize,
    pub xyz: [f64; 3],
    pub spread: [f64; 3],
    pub samples: usize,
    /// Temperature (C), pressure (hPa), humidity (%), NaN when not logged.
    pub env: [f64; 3],
}

/// What a tracker-log session becomes: the windows' points as an export's points and
/// the tips' rows as an axis log, typed (each at its arrive line), the windows, and the
/// poses' rejects.
pub struct Converted {
    pub export: super::sa::SaFile,
    pub log: super::axes::AxisLog,
    pub points: Vec<WindowPoint>,
    pub rejects: Vec<BadLine>,
    pub warnings: Vec<String>,
}

struct Event {
    line: usize,
    t: i64,
    arrive: bool,
    pose: String,
    values: Vec<String>,
}

/// Convert the two logs. Errors are fatal (a file cannot be read); window problems
/// are rejects.
pub fn convert(tracker: &[u8], axes: &[u8], machine: &Machine, opts: &TrackerOptions) -> Result<Converted, String> {
    let mut warnings = Vec::new();
    let (events, joint_units) = read_events(axes, machine)?;
    let mut rejects = Vec::new();
    let windows = dwell_windows(&events, opts, &mut rejects);
    let (stats, samples) = window_stats(tracker, &windows)?;
    if samples == 0 {
        warnings.push(format!("{TRACKER_LOG}: no samples"));
    }
    let points = window_points(&stats, &windows, &events, opts, &mut rejects);
    // the windows' points, typed, each at its arrive line, and the axis log's rows of
    // the tips (the retracted tips share them)
    let export = super::sa::SaFile {
        unit: crate::units::MM,
        unit_declared: true,
        points: points
            .iter()
            .map(|p| super::sa::RawPoint {
                line: p.line,
                collection: None,
                group: None,
                name: p.name.as_str().into(),
                xyz: p.xyz,
                extra: Some(Box::new(super::sa::PointExtra { sigma: Some(p.spread), time: None })),
            })
            .collect(),
        bad_lines: Vec::new(),
        warnings: Vec::new(),
    };
    let log = tip_rows(&events, &joint_units, machine)?;
    Ok(Converted { export, log, points, rejects, warnings })
}

/// The axis log's events in file order, and each joint's unit as the log gives it
/// (`X[m]`, `A[rad]`).
fn read_events(axes: &[u8], machine: &Machine) -> Result<(Vec<Event>, Vec<String>), String> {
    let adf = read_csv(axes, AXES_LOG, None)?;
    let at = times(&adf, AXES_LOG)?;
    let pose = adf
        .column("pose")
        .and_then(|c| c.cast(&DataType::String))
        .map_err(|_| format!("{AXES_LOG}: no `pose` column"))?;
    let pose = pose.str().map_err(|e| format!("{AXES_LOG}: {e}"))?.clone();
    let event = adf.column("event").map_err(|_| format!("{AXES_LOG}: no `event` column (arrive / leave)"))?;
    let event = event.str().map_err(|e| format!("{AXES_LOG}: {e}"))?.clone();
    let joint_cols: Vec<&Column> = machine
        .joints
        .iter()
        .map(|j| {
            adf.columns()
                .iter()
                .find(|c| split_header(c.name()).0.eq_ignore_ascii_case(&j.name))
                .ok_or_else(|| format!("{AXES_LOG}: no column for axis {}", j.name))
        })
        .collect::<Result<_, _>>()?;
    // each joint's unit as the log gives it (`X[m]`, `A[rad]`): the in-memory axis
    // log carries it on, so the axis-log reader converts it as for axes.csv
    let joint_units: Vec<String> = joint_cols.iter().map(|c| crate::units::split_header(c.name()).1).collect();
    let joint_text: Vec<Series> = joint_cols
        .iter()
        .map(|c| c.cast(&DataType::String).map(|c| c.as_materialized_series().clone()))
        .collect::<PolarsResult<_>>()
        .map_err(|e| format!("{AXES_LOG}: {e}"))?;
    let mut events = Vec::new();
    // a row indexes several columns at once
    #[allow(clippy::needless_range_loop)]
    for r in 0..adf.height() {
        let ev = event.get(r).unwrap_or("").trim().to_ascii_lowercase();
        if ev != "arrive" && ev != "leave" {
            return Err(format!("{AXES_LOG}, line {}: event `{ev}` is neither arrive nor leave", r + 2));
        }
        let values = joint_text.iter().map(|s| s.str().ok().and_then(|c| c.get(r)).unwrap_or("").to_string()).collect();
        events.push(Event {
            line: r + 2,
            t: at[r],
            arrive: ev == "arrive",
            pose: pose.get(r).unwrap_or("").trim().to_string(),
            values,
        });
    }
    Ok((events, joint_units))
}

/// The dwell windows, each arrive with the next leave of the same pose, as (arrive
/// event, start, end) in machine-clock ms, by start; a pose without one is a reject.
fn dwell_windows(events: &[Event], opts: &TrackerOptions, rejects: &mut Vec<BadLine>) -> Vec<(usize, i64, i64)> {
    let mut windows: Vec<(usize, i64, i64)> = Vec::new();
    let offset_ms = (opts.clock_offset_s * 1000.0).round() as i64;
    let settle_ms = (opts.settle_s * 1000.0).round() as i64;
    for (i, e) in events.iter().enumerate().filter(|(_, e)| e.arrive) {
        match events[i + 1..].iter().find(|l| l.pose == e.pose) {
            Some(l) if !l.arrive => {
                let (start, end) = (e.t + settle_ms + offset_ms, l.t + offset_ms);
                if end <= start {
                    rejects.push(BadLine {
                        line: e.line,
                        name: Some(e.pose.clone()),
                        reason: format!(
                            "the dwell ({} ms) is shorter than the settle time ({settle_ms} ms)",
                            l.t - e.t
                        ),
                    });
                } else {
                    windows.push((i, start, end));
                }
            }
            _ => rejects.push(BadLine {
                line: e.line,
                name: Some(e.pose.clone()),
                reason: "arrive without leave in the axis log: the measurement of this pose did not finish".into(),
            }),
        }
    }
    windows.sort_by_key(|w| w.1);

    windows
}

/// The tracker samples matched to the windows by an as-of join, and each window's
/// count, mean, spread and environment (one row per window that has samples); and
/// how many samples the log has.
fn window_stats(tracker: &[u8], windows: &[(usize, i64, i64)]) -> Result<(DataFrame, usize), String> {
    let used = |c: &str| ["time", "x", "y", "z", "temp", "pressure", "humidity"].contains(&split_header(c).0.as_str());
    let tdf = read_csv(tracker, TRACKER_LOG, Some(&used))?;
    let t = times(&tdf, TRACKER_LOG)?;
    let mut cols = vec![Column::new("t".into(), t)];
    for c in ["x", "y", "z"] {
        let s = length_column(&tdf, c, TRACKER_LOG)?.ok_or_else(|| format!("{TRACKER_LOG}: no column {c}[mm]"))?;
        cols.push(s.into());
    }
    let env_names = ["temp", "pressure", "humidity"];
    for c in env_names {
        cols.push(
            plain_column(&tdf, c)
                .unwrap_or_else(|| Series::full_null(c.into(), tdf.height(), &DataType::Float64))
                .into(),
        );
    }
    let samples = DataFrame::new(tdf.height(), cols).map_err(|e| e.to_string())?;
    let wdf = df!(
        "window" => (0..windows.len() as u32).collect::<Vec<_>>(),
        "start" => windows.iter().map(|w| w.1).collect::<Vec<_>>(),
        "end" => windows.iter().map(|w| w.2).collect::<Vec<_>>(),
    )
    .map_err(|e| e.to_string())?;
    let asof =
        AsOfOptions { strategy: AsofStrategy::Backward, allow_eq: true, check_sortedness: false, ..Default::default() };
    let stats = samples
        .lazy()
        .sort(["t"], Default::default())
        .join(wdf.lazy(), [col("t")], [col("start")], JoinArgs::new(JoinType::AsOf(Box::new(asof))))
        .filter(col("window").is_not_null().and(col("t").lt_eq(col("end"))))
        .group_by([col("window")])
        .agg([
            len().alias("n"),
            col("x").mean().alias("mx"),
            col("y").mean().alias("my"),
            col("z").mean().alias("mz"),
            col("x").std(1).alias("sx"),
            col("y").std(1).alias("sy"),
            col("z").std(1).alias("sz"),
            col("temp").mean().alias("temp"),
            col("pressure").mean().alias("pressure"),
            col("humidity").mean().alias("humidity"),
        ])
        .sort(["window"], Default::default())
        .collect()
        .map_err(|e| format!("{TRACKER_LOG}: {e}"))?;
    Ok((stats, tdf.height()))
}

/// The windows' points; a window without enough samples, or whose samples spread, is
/// a reject naming its arrive line.
fn window_points(
    stats: &DataFrame,
    windows: &[(usize, i64, i64)],
    events: &[Event],
    opts: &TrackerOptions,
    rejects: &mut Vec<BadLine>,
) -> Vec<WindowPoint> {
    let get = |n: &str| -> Vec<f64> {
        stats
            .column(n)
            .ok()
            .and_then(|c| c.cast(&DataType::Float64).ok())
            .map(|c| c.f64().map(|ca| ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect()).unwrap_or_default())
            .unwrap_or_default()
    };
    let win = get("window");
    let (n, mx, my, mz, sx, sy, sz) = (get("n"), get("mx"), get("my"), get("mz"), get("sx"), get("sy"), get("sz"));
    let (tc, pr, hu) = (get("temp"), get("pressure"), get("humidity"));
    let mut by_window: Vec<Option<usize>> = vec![None; windows.len()];
    for (r, w) in win.iter().enumerate() {
        if let Some(slot) = by_window.get_mut(*w as usize) {
            *slot = Some(r);
        }
    }
    let mut points = Vec::new();
    for (w, &(ev, _, _)) in windows.iter().enumerate() {
        let e = &events[ev];
        let Some(r) = by_window[w] else {
            rejects.push(BadLine {
                line: e.line,
                name: Some(e.pose.clone()),
                reason: format!(
                    "no tracker sample in the dwell window of `{}`: the beam was broken, or the clock offset is wrong",
                    e.pose
                ),
            });
            continue;
        };
        let count = n[r] as usize;
        let spread = [sx[r], sy[r], sz[r]];
        let rms = (spread.iter().map(|s| s * s).sum::<f64>() / 3.0).sqrt();
        if count < opts.min_samples {
            rejects.push(BadLine {
                line: e.line,
                name: Some(e.pose.clone()),
                reason: format!(
                    "{count} tracker samples in the dwell window, at least {} needed: the beam was broken (measure the pose again)",
                    opts.min_samples
                ),
            });
        } else if !(rms <= opts.max_spread_mm) {
            rejects.push(BadLine {
                line: e.line,
                name: Some(e.pose.clone()),
                reason: format!(
                    "tracker samples spread {rms:.4} mm in the dwell window, more than {} mm: the machine had not settled or the beam was disturbed (raise settle_s, or measure again)",
                    opts.max_spread_mm
                ),
            });
        } else {
            points.push(WindowPoint {
                name: e.pose.clone(),
                line: e.line,
                xyz: [mx[r], my[r], mz[r]],
                spread,
                samples: count,
                env: [tc[r], pr[r], hu[r]],
            });
        }
    }
    points
}

/// The axis log of the tips: each pose's first arrive, its joints in the model's units
/// (the retracted tips share the rows); a value that is not a number is a bad line.
fn tip_rows(events: &[Event], joint_units: &[String], machine: &Machine) -> Result<super::axes::AxisLog, String> {
    let factors: Vec<f64> = machine
        .joints
        .iter()
        .zip(joint_units)
        .map(|(j, unit)| {
            let prismatic = j.kind == crate::machine::JointKind::Prismatic;
            crate::units::joint_factor(prismatic, unit).ok_or_else(|| {
                format!(
                    "{AXES_LOG}: unknown unit `{unit}` of axis {}: {}",
                    j.name,
                    crate::units::joint_unit_hint(prismatic)
                )
            })
        })
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    let mut bad_lines = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for e in events.iter().filter(|e| e.arrive) {
        if !seen.insert(e.pose.clone()) || e.pose.ends_with('\'') {
            continue;
        }
        let q: Result<Vec<f64>, String> = machine
            .joints
            .iter()
            .zip(&factors)
            .zip(&e.values)
            .map(|((j, f), text)| super::axes::joint_value(text, *f, &j.name))
            .collect();
        match q {
            Ok(q) => rows.push(super::axes::AxisRow {
                line: e.line,
                id: e.pose.as_str().into(),
                q,
                retract: None,
                set: None,
            }),
            Err(reason) => bad_lines.push(BadLine { line: e.line, name: Some(e.pose.clone()), reason }),
        }
    }
    Ok(super::axes::AxisLog { rows, bad_lines, warnings: Vec::new(), has_set_column: false })
}
