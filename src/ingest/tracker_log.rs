//! Unattended sessions: a tracker log (time-stamped samples with uncertainties and
//! temperature, pressure, humidity) and a timed axis log (arrive / leave per pose,
//! `017'` for the retracted tip), no operator-named points (docs/formats.md, last section).
//!
//! Points come from dwell windows: the samples between arrive + settle time and leave
//! (shifted by the clock offset between the logs), averaged, their spread as the
//! point's uncertainty. The log is read in chunks of whole lines, each parsed by polars;
//! each sample is matched to the window that started last before it (a binary search
//! over the windows) and added to that window's running mean and spread. Memory is
//! therefore bounded by the chunk and the window count, not by the file: a week-long
//! log streams through as a minute's does. The points and the axis values then go
//! through the same ingest as SA exports.

use super::sa::BadLine;
use crate::machine::Machine;
use polars::prelude::*;
use std::io::Read;
use std::path::Path;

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
    /// The tracker's MPE (A + B L along and across the beam): each point's covariance
    /// then weighs the fit in place of the machine file's x y z sigmas, and the
    /// uncertainty budget carries it (docs/uncertainty.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mpe: Option<crate::uncertainty::TrackerMpe>,
    /// Where the tracker stood, in the measurement's coordinates (mm; default its own
    /// origin, as a tracker's exports are).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_mm: Option<[f64; 3]>,
    /// The SMR's centring error bound (µm; the MPE's distribution).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smr_centring_um: Option<f64>,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        TrackerOptions {
            settle_s: 1.0,
            clock_offset_s: 0.0,
            min_samples: 10,
            max_spread_mm: 0.02,
            mpe: None,
            position_mm: None,
            smr_centring_um: None,
        }
    }
}

/// A tracker described in a file of its own (`tracker_file = "..."` in a pipeline or a
/// session's `dataset.toml`): the keys of a `[tracker]` table at its top level, so
/// that one instrument's MPE is written once for every session it measures.
pub fn read_tracker_file(path: &Path) -> Result<TrackerOptions, crate::error::DataError> {
    let text = crate::text::read(path).map_err(|e| crate::error::DataError(format!("tracker_file: {e}")))?;
    let t: TrackerOptions = toml::from_str(&text).map_err(|e| {
        crate::error::DataError(format!(
            "{}: not a tracker description ({e}): the keys of a [tracker] table (mpe, smr_centring_um, ...) at the top level, without a [tracker] header",
            path.display()
        ))
    })?;
    t.check().map_err(|e| crate::error::DataError(format!("{}: {e}", path.display())))?;
    Ok(t)
}

/// `[tracker]` or `tracker_file`, not both (`from` names the file, for the message).
pub fn tracker_of(
    inline: Option<TrackerOptions>,
    file: Option<&Path>,
    from: &Path,
) -> Result<Option<TrackerOptions>, crate::error::DataError> {
    match (inline, file) {
        (Some(_), Some(_)) => Err(crate::error::DataError(format!(
            "{}: both [tracker] and tracker_file: give the tracker once (the file, or the table)",
            from.display()
        ))),
        (None, Some(f)) => read_tracker_file(f).map(Some).map_err(|e| {
            crate::error::DataError(format!(
                "{}: {} (tracker_file is relative to this file's folder)",
                from.display(),
                e.0
            ))
        }),
        (t, None) => Ok(t),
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
        if let Some(m) = &self.mpe {
            m.check()?;
        }
        if self.position_mm.is_some_and(|p| p.iter().any(|v| !(v.abs() < 1e7))) {
            return Err(format!(
                "position_mm = {:?} must be three numbers of mm",
                self.position_mm.unwrap_or_default()
            ));
        }
        if self.smr_centring_um.is_some_and(|u| !(u.is_finite() && u >= 0.0)) {
            return Err(format!("smr_centring_um = {:?} must be a number of µm >= 0", self.smr_centring_um));
        }
        if self.mpe.is_none() && (self.position_mm.is_some() || self.smr_centring_um.is_some()) {
            return Err("position_mm and smr_centring_um describe a tracker whose mpe is given: add mpe = { distance_um = .., distance_um_per_m = .., transverse_um = .., transverse_um_per_m = .. }".into());
        }
        Ok(())
    }
}

fn read_csv(bytes: &[u8], name: &str) -> Result<DataFrame, String> {
    CsvReadOptions::default()
        .with_has_header(true)
        .into_reader_with_file_handle(std::io::Cursor::new(bytes))
        .finish()
        .map_err(|e| format!("{name}: not a readable CSV: {e}"))
}

/// `x[mm]` -> (`x`, `mm`), the name lower-cased.
fn split_header(h: &str) -> (String, String) {
    let (name, unit) = crate::units::split_header(h);
    (name.to_ascii_lowercase(), unit)
}

/// The `time` column as ms stamps; `first_line` is the file line of the frame's first row.
fn times(df: &DataFrame, name: &str, first_line: usize) -> Result<Vec<i64>, String> {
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
                    r + first_line,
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

/// Convert the two logs; the tracker log is read to its end in chunks. Errors are fatal
/// (a file cannot be read); window problems are rejects.
pub fn convert(tracker: impl Read, axes: &[u8], machine: &Machine, opts: &TrackerOptions) -> Result<Converted, String> {
    let mut warnings = Vec::new();
    let (events, joint_units) = read_events(axes, machine)?;
    let mut rejects = Vec::new();
    let windows = dwell_windows(&events, opts, &mut rejects);
    let (stats, samples) = window_stats(tracker, &windows, CHUNK_BYTES)?;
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
    let adf = read_csv(axes, AXES_LOG)?;
    let at = times(&adf, AXES_LOG, 2)?;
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

/// Bytes of the tracker log parsed at a time (whole lines; a longer line is read whole).
const CHUNK_BYTES: usize = 8 << 20;

/// The running count, mean and sum of squared deviations of one quantity (Welford's
/// update, stable over millions of samples); NaN (a null cell) is not counted.
#[derive(Debug, Clone, Copy, Default)]
struct Running {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Running {
    fn push(&mut self, v: f64) {
        if v.is_nan() {
            return;
        }
        self.n += 1;
        let d = v - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (v - self.mean);
    }

    fn mean(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { self.mean }
    }

    /// The sample standard deviation (n - 1), NaN under two values.
    fn std(&self) -> f64 {
        if self.n < 2 { f64::NAN } else { (self.m2 / (self.n - 1) as f64).sqrt() }
    }
}

/// One dwell window's samples: how many, and the running x, y, z (mm) and
/// temperature, pressure, humidity.
#[derive(Debug, Clone, Copy, Default)]
struct WindowStats {
    n: usize,
    xyz: [Running; 3],
    env: [Running; 3],
}

/// The window a sample at `t` belongs to: the one that started last at or before `t`,
/// if `t` is not past its end. `windows` are by start.
fn window_of(windows: &[(usize, i64, i64)], t: i64) -> Option<usize> {
    let after = windows.partition_point(|w| w.1 <= t);
    let w = after.checked_sub(1)?;
    (t <= windows[w].2).then_some(w)
}

/// The tracker log's chunks of whole lines, each with the header line in front, so
/// polars parses each as a CSV of its own; `first_line` is the file line of a chunk's
/// first sample.
struct Chunks<R> {
    reader: R,
    /// Bytes read at a time.
    size: usize,
    header: Vec<u8>,
    pending: Vec<u8>,
    line: usize,
    done: bool,
}

impl<R: Read> Chunks<R> {
    /// The reader at its header line; an empty file is an error.
    fn new(mut reader: R, size: usize) -> Result<Self, String> {
        let mut pending = Vec::new();
        let header = loop {
            if let Some(i) = memchr::memchr(b'\n', &pending) {
                let rest = pending.split_off(i + 1);
                break std::mem::replace(&mut pending, rest);
            }
            if read_more(&mut reader, &mut pending, size)? == 0 {
                break std::mem::take(&mut pending);
            }
        };
        if header.iter().all(u8::is_ascii_whitespace) {
            return Err(format!(
                "{TRACKER_LOG}: not a readable CSV: the file is empty (it needs a header line: time,x[mm],y[mm],z[mm],...)"
            ));
        }
        Ok(Chunks { reader, size, header, pending, line: 2, done: false })
    }

    /// The next chunk (header + whole lines) and its first line, None at the end.
    fn next_chunk(&mut self) -> Result<Option<(Vec<u8>, usize)>, String> {
        while !self.done {
            let cut = (self.pending.len() >= self.size).then(|| memchr::memrchr(b'\n', &self.pending)).flatten();
            let body = match cut {
                Some(i) => {
                    let rest = self.pending.split_off(i + 1);
                    std::mem::replace(&mut self.pending, rest)
                }
                None => {
                    if read_more(&mut self.reader, &mut self.pending, self.size)? > 0 {
                        continue;
                    }
                    self.done = true;
                    std::mem::take(&mut self.pending)
                }
            };
            if body.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            let first = self.line;
            self.line += memchr::memchr_iter(b'\n', &body).count();
            let mut chunk = Vec::with_capacity(self.header.len() + body.len() + 1);
            chunk.extend_from_slice(&self.header);
            if !chunk.ends_with(b"\n") {
                chunk.push(b'\n');
            }
            chunk.extend_from_slice(&body);
            return Ok(Some((chunk, first)));
        }
        Ok(None)
    }
}

/// Append up to `size` bytes from `reader` to `buf`; the count read (0 at the end).
fn read_more(reader: &mut impl Read, buf: &mut Vec<u8>, size: usize) -> Result<usize, String> {
    let before = buf.len();
    reader
        .take(size as u64)
        .read_to_end(buf)
        .map_err(|e| format!("{TRACKER_LOG}: cannot read: {}", crate::error::io_reason(&e)))?;
    Ok(buf.len() - before)
}

/// Every tracker sample added to the window it falls in, `chunk` bytes at a time; and
/// how many samples the log has.
fn window_stats(
    tracker: impl Read,
    windows: &[(usize, i64, i64)],
    chunk: usize,
) -> Result<(Vec<WindowStats>, usize), String> {
    let mut chunks = Chunks::new(tracker, chunk)?;
    let header = String::from_utf8_lossy(&chunks.header).trim_end_matches(['\r', '\n']).to_string();
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let wanted = ["time", "x", "y", "z", "temp", "pressure", "humidity"];
    let used: Vec<&str> = names.iter().copied().filter(|c| wanted.contains(&split_header(c).0.as_str())).collect();
    // said from the header, also for a log without a sample
    for want in ["time", "x", "y", "z"] {
        if !used.iter().any(|c| split_header(c).0 == want) {
            return Err(match want {
                "time" => format!("{TRACKER_LOG}: no `time` column"),
                _ => format!("{TRACKER_LOG}: no column {want}[mm]"),
            });
        }
    }
    // every chunk the same types: a column that happens to be empty in one chunk would
    // otherwise be read as text there; a cell that is not a number is a null
    let schema: Schema = used
        .iter()
        .map(|&c| {
            let dtype = if split_header(c).0 == "time" { DataType::String } else { DataType::Float64 };
            Field::new(c.into(), dtype)
        })
        .collect();
    let columns: Vec<PlSmallStr> = used.iter().map(|&c| PlSmallStr::from(c)).collect();
    let mut stats = vec![WindowStats::default(); windows.len()];
    let mut samples = 0;
    while let Some((chunk, first_line)) = chunks.next_chunk()? {
        let df = CsvReadOptions::default()
            .with_has_header(true)
            .with_columns(Some(columns.clone().into()))
            .with_schema_overwrite(Some(Arc::new(schema.clone())))
            .with_ignore_errors(true)
            .into_reader_with_file_handle(std::io::Cursor::new(&chunk[..]))
            .finish()
            .map_err(|e| format!("{TRACKER_LOG}: not a readable CSV: {e}"))?;
        add_samples(&df, first_line, windows, &mut stats)?;
        samples += df.height();
    }
    Ok((stats, samples))
}

/// One chunk's samples added to their windows.
fn add_samples(
    df: &DataFrame,
    first_line: usize,
    windows: &[(usize, i64, i64)],
    stats: &mut [WindowStats],
) -> Result<(), String> {
    let t = times(df, TRACKER_LOG, first_line)?;
    let values = |s: Option<Series>| -> Vec<f64> {
        s.and_then(|s| s.f64().ok().map(|ca| ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect()))
            .unwrap_or_else(|| vec![f64::NAN; df.height()])
    };
    let mut xyz = Vec::with_capacity(3);
    for c in ["x", "y", "z"] {
        let s = length_column(df, c, TRACKER_LOG)?.ok_or_else(|| format!("{TRACKER_LOG}: no column {c}[mm]"))?;
        xyz.push(values(Some(s)));
    }
    let env: Vec<Vec<f64>> = ["temp", "pressure", "humidity"].iter().map(|c| values(plain_column(df, c))).collect();
    for (r, &tr) in t.iter().enumerate() {
        let Some(w) = window_of(windows, tr) else { continue };
        let s = &mut stats[w];
        s.n += 1;
        for k in 0..3 {
            s.xyz[k].push(xyz[k][r]);
            s.env[k].push(env[k][r]);
        }
    }
    Ok(())
}

/// The windows' points; a window without enough samples, or whose samples spread, is
/// a reject naming its arrive line.
fn window_points(
    stats: &[WindowStats],
    windows: &[(usize, i64, i64)],
    events: &[Event],
    opts: &TrackerOptions,
    rejects: &mut Vec<BadLine>,
) -> Vec<WindowPoint> {
    let mut points = Vec::new();
    for (w, &(ev, _, _)) in windows.iter().enumerate() {
        let e = &events[ev];
        let st = &stats[w];
        if st.n == 0 {
            rejects.push(BadLine {
                line: e.line,
                name: Some(e.pose.clone()),
                reason: format!(
                    "no tracker sample in the dwell window of `{}`: the beam was broken, or the clock offset is wrong",
                    e.pose
                ),
            });
            continue;
        }
        let count = st.n;
        let spread = st.xyz.map(|r| r.std());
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
                xyz: st.xyz.map(|r| r.mean()),
                spread,
                samples: count,
                env: st.env.map(|r| r.mean()),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn stamp(ms: i64) -> String {
        let s = ms / 1000;
        format!("2026-12-13T22:{:02}:{:02}.{:03}Z", s / 60, s % 60, ms % 1000)
    }

    /// A log of `n` samples every 100 ms, x in metres, with a cell that is not a number.
    fn log(n: usize, crlf: bool) -> (Vec<u8>, Vec<[f64; 4]>) {
        let eol = if crlf { "\r\n" } else { "\n" };
        let mut text = format!("time,x[m],y[mm],z[mm],temp{eol}");
        let mut rows = Vec::new();
        for i in 0..n {
            let v = [
                0.001 * (i % 7) as f64 + 1.0,
                2.0 + (i as f64 * 0.37).sin(),
                -3.0 + 0.01 * i as f64,
                20.0 + 0.001 * i as f64,
            ];
            let x = if i == 57 { "abc".to_string() } else { format!("{}", v[0]) };
            text += &format!("{},{x},{},{},{}{eol}", stamp(100 * i as i64), v[1], v[2], v[3]);
            rows.push([if i == 57 { f64::NAN } else { v[0] * 1000.0 }, v[1], v[2], v[3]]);
        }
        (text.into_bytes(), rows)
    }

    fn t(ms: i64) -> i64 {
        crate::time::parse_stamp(&stamp(ms)).unwrap()
    }

    /// Mean and sample std of the values that are numbers, by two passes.
    fn two_pass(v: &[f64]) -> (f64, f64) {
        let v: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
        (mean, var.sqrt())
    }

    #[test]
    fn a_sample_belongs_to_the_window_that_started_last_before_it_until_its_end() {
        let w = [(0, 10, 20), (1, 30, 40)];
        let got: Vec<Option<usize>> = [9, 10, 20, 21, 29, 30, 40, 41].iter().map(|&t| window_of(&w, t)).collect();
        assert_eq!(got, [None, Some(0), Some(0), None, None, Some(1), Some(1), None]);
    }

    #[test]
    fn chunks_of_any_size_give_the_windows_of_the_whole_file() {
        let (bytes, rows) = log(200, false);
        let windows =
            vec![(0, t(1000), t(4000)), (1, t(5050), t(9900)), (2, t(12000), t(19000)), (3, t(30000), t(31000))];
        let ranges = [(10, 40), (51, 99), (120, 190)];
        for chunk in [16, 100, 1000, CHUNK_BYTES] {
            let (stats, samples) = window_stats(&bytes[..], &windows, chunk).unwrap();
            assert_eq!(samples, 200, "chunk {chunk}");
            assert_eq!(stats[3].n, 0, "a window past the log has no sample");
            for (w, &(a, b)) in ranges.iter().enumerate() {
                assert_eq!(stats[w].n, b - a + 1, "chunk {chunk}, window {w}");
                for k in 0..3 {
                    let (mean, std) = two_pass(&rows[a..=b].iter().map(|r| r[k]).collect::<Vec<_>>());
                    assert!((stats[w].xyz[k].mean() - mean).abs() < 1e-9, "chunk {chunk}, window {w}, axis {k}");
                    assert!((stats[w].xyz[k].std() - std).abs() < 1e-9, "chunk {chunk}, window {w}, axis {k}");
                }
                let (temp, _) = two_pass(&rows[a..=b].iter().map(|r| r[3]).collect::<Vec<_>>());
                assert!((stats[w].env[0].mean() - temp).abs() < 1e-9);
                assert!(stats[w].env[1].mean().is_nan(), "pressure is not logged");
            }
        }
        assert_eq!(window_stats(&log(200, true).0[..], &windows, 100).unwrap().0[1].n, 49, "CRLF lines");
    }

    #[test]
    fn a_bad_stamp_is_named_by_its_line_in_whichever_chunk_it_falls() {
        let (bytes, _) = log(50, false);
        let mut text = String::from_utf8(bytes).unwrap();
        text = text.replace(&stamp(3300), "yesterday");
        for chunk in [64, CHUNK_BYTES] {
            let e = window_stats(text.as_bytes(), &[(0, t(0), t(1000))], chunk).unwrap_err();
            assert!(e.contains("line 35: time `yesterday`"), "{e}");
        }
        let e = window_stats(&b""[..], &[], 64).unwrap_err();
        assert!(e.contains("the file is empty"), "{e}");
        let e = window_stats(&b"time,x[mm],z[mm]\n"[..], &[], 64).unwrap_err();
        assert!(e.contains("no column y[mm]"), "a header without y, and no sample: {e}");
    }
}
