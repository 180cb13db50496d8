//! The axis log (`axes.csv`): the axis positions the machine held for each measured
//! point. Header `pose,X[mm],Y[mm],Z[mm],A[deg],B[deg],retract[mm],set`; units in
//! brackets (`A[rad]`, `X[m]` too; none means mm / deg); `retract` and `set` optional.

use super::sa::BadLine;
pub use crate::dataset::Set;
use crate::machine::{JointKind, Machine};
use std::io::Read;

#[derive(Debug, Clone, PartialEq)]
pub struct AxisRow {
    /// 1-based line number.
    pub line: usize,
    pub id: compact_str::CompactString,
    /// Joint values in the machine's chain order (mm, deg).
    pub q: Vec<f64>,
    /// Commanded retraction (mm).
    pub retract: Option<f64>,
    pub set: Option<Set>,
}

#[derive(Debug, Clone)]
pub struct AxisLog {
    pub rows: Vec<AxisRow>,
    pub bad_lines: Vec<BadLine>,
    pub warnings: Vec<String>,
    pub has_set_column: bool,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AxisLogError {
    #[error("{source_name}: cannot be read: {message}")]
    Io { source_name: String, message: String },
    #[error("{source_name}: the axis log is empty: it needs a header `pose,X[mm],...` and one row per measured point")]
    Empty { source_name: String },
    #[error("{source_name}: binary data: the axis log must be a CSV text file")]
    Binary { source_name: String },
    /// Not UTF-8 or ASCII text (the reason says to save it as UTF-8).
    #[error("{reason}")]
    Encoding { reason: String },
    #[error("{source_name}, line {line}: {message}")]
    Header { source_name: String, line: usize, message: String },
}

impl crate::error::Classified for AxisLogError {
    fn kind(&self) -> crate::error::Kind {
        match self {
            AxisLogError::Io { .. }
            | AxisLogError::Empty { .. }
            | AxisLogError::Binary { .. }
            | AxisLogError::Encoding { .. }
            | AxisLogError::Header { .. } => crate::error::Kind::Data,
        }
    }
}

/// Converted axis values are kept to 1e-9 of their unit: far below any CNC's
/// resolution, and it makes `A[rad]` and `A[deg]` logs of the same program agree to
/// the last bit.
/// A joint value of the log's text in the machine's unit (`factor` from the column's
/// unit), or why it is none: what a row of the axis log reads, and what the typed
/// rows of an unattended session's log are made of.
pub fn joint_value(text: &str, factor: f64, name: &str) -> Result<f64, String> {
    match super::sa::parse_f64(text).ok_or(()) {
        Ok(v) if v.is_finite() => Ok(clean(v * factor)),
        Ok(_) => Err(format!("{name} = `{text}` is not a finite number")),
        Err(_) if text.is_empty() => Err(format!("{name} is missing")),
        Err(_) => Err(format!("{name} = `{text}` is not a number")),
    }
}

fn clean(v: f64) -> f64 {
    let r = (v * 1e9).round() / 1e9;
    if r.is_finite() { r } else { v }
}

#[derive(Debug, Clone, Copy)]
enum Column {
    Joint(usize, f64),
    Retract(f64),
    Set,
    Pose,
    Ignored,
}

// Long: one pass over the log's lines with the header's column map.
pub fn parse(mut reader: impl Read, source_name: &str, machine: &Machine) -> Result<AxisLog, AxisLogError> {
    let mut bytes = Vec::new();
    reader
        .read_to_end(&mut bytes)
        .map_err(|e| AxisLogError::Io { source_name: source_name.into(), message: e.to_string() })?;
    let src = source_name.to_string();
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(&bytes);
    if let Some(reason) = crate::text::utf16_refusal(bytes, &src) {
        return Err(AxisLogError::Encoding { reason });
    }
    if bytes.contains(&0) {
        return Err(AxisLogError::Binary { source_name: src });
    }
    let text = String::from_utf8_lossy(bytes);
    // a Latin-1 unit or name: read with replacement characters, and said
    let lossy = match &text {
        std::borrow::Cow::Owned(_) => crate::text::latin1_note(bytes, &src),
        std::borrow::Cow::Borrowed(_) => None,
    };
    let mut lines = super::numbered_lines(&text).into_iter().filter(|(_, l)| !l.trim().is_empty());
    let (header_line, header) = lines.next().ok_or_else(|| AxisLogError::Empty { source_name: src.clone() })?;
    let herr = |message: String| AxisLogError::Header { source_name: src.clone(), line: header_line, message };

    let mut columns = Vec::new();
    let mut seen = vec![false; machine.joints.len()];
    let mut warnings: Vec<String> =
        lossy.into_iter().map(|n| format!("{n} (read with replacement characters)")).collect();
    let mut has_pose = false;
    let mut has_set_column = false;
    for h in header.split(',') {
        let (name, unit) = crate::units::split_header(h);
        let lower = name.to_ascii_lowercase();
        let col = if lower == "pose" || lower == "point" || lower == "name" {
            has_pose = true;
            Column::Pose
        } else if lower == "retract" {
            Column::Retract(crate::units::joint_factor(true, &unit).ok_or_else(|| {
                herr(format!("unknown unit `{unit}` of retract: {}", crate::units::joint_unit_hint(true)))
            })?)
        } else if lower == "set" {
            has_set_column = true;
            Column::Set
        } else if let Some(j) = machine.joint_index(&name) {
            if seen[j] {
                return Err(herr(format!("axis {name} appears twice in the header")));
            }
            seen[j] = true;
            let prismatic = machine.joints[j].kind == JointKind::Prismatic;
            let f = crate::units::joint_factor(prismatic, &unit).ok_or_else(|| {
                let what = if prismatic { "linear" } else { "rotary" };
                herr(format!(
                    "unknown unit `{unit}` of {what} axis {name}: {}",
                    crate::units::joint_unit_hint(prismatic)
                ))
            })?;
            Column::Joint(j, f)
        } else {
            warnings.push(format!("{src}, line {header_line}: column `{}` is not used", h.trim()));
            Column::Ignored
        };
        columns.push(col);
    }
    if !has_pose {
        return Err(herr("no `pose` column: the first column names the pose or point of each row".into()));
    }
    let missing: Vec<&str> = (0..seen.len()).filter(|&j| !seen[j]).map(|j| machine.joints[j].name.as_str()).collect();
    if !missing.is_empty() {
        return Err(herr(format!(
            "no column for axis {} of machine {}: the log needs one column per axis, e.g. {}[mm]",
            missing.join(", "),
            machine.name,
            missing[0]
        )));
    }

    // Rows are independent: read in parallel chunks, merged in file order.
    use rayon::prelude::*;
    let lines: Vec<(usize, &str)> = lines.collect();
    let read: Vec<Result<AxisRow, BadLine>> = lines
        .par_iter()
        .with_min_len(4096)
        .map_init(Vec::new, |fields, &(line, content)| read_row(line, content, &columns, machine, fields))
        .collect();
    let mut rows = Vec::with_capacity(read.len());
    let mut bad_lines = Vec::new();
    for r in read {
        match r {
            Ok(row) => rows.push(row),
            Err(b) => bad_lines.push(b),
        }
    }
    Ok(AxisLog { rows, bad_lines, warnings, has_set_column })
}

fn read_row<'a>(
    line: usize,
    content: &'a str,
    columns: &[Column],
    machine: &Machine,
    fields: &mut Vec<&'a str>,
) -> Result<AxisRow, BadLine> {
    fields.clear();
    super::sa::split_on(content, b',', fields);
    let mut id = None;
    let mut q = vec![f64::NAN; machine.joints.len()];
    let mut retract = None;
    let mut set = None;
    let mut problem = None;
    if fields.len() < columns.len() {
        problem = Some(format!("{} fields where the header has {}", fields.len(), columns.len()));
    }
    for (col, text) in columns.iter().zip(fields.iter()) {
        let num = |what: &str| -> Result<f64, String> {
            match super::sa::parse_f64(text).ok_or(()) {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(format!("{what} = `{text}` is not a finite number")),
                Err(_) if text.is_empty() => Err(format!("{what} is missing")),
                Err(_) => Err(format!("{what} = `{text}` is not a number")),
            }
        };
        match col {
            Column::Pose => id = Some(compact_str::CompactString::from(*text)).filter(|s| !s.is_empty()),
            Column::Joint(j, f) => match num(&machine.joints[*j].name) {
                Ok(v) => q[*j] = clean(v * f),
                Err(e) => {
                    problem.get_or_insert(e);
                }
            },
            Column::Retract(f) if !text.is_empty() => match num("retract") {
                Ok(v) => retract = Some(clean(v * f)),
                Err(e) => {
                    problem.get_or_insert(e);
                }
            },
            Column::Set => {
                let is = |names: &[&str]| names.iter().any(|n| text.eq_ignore_ascii_case(n));
                set = if text.is_empty() {
                    None
                } else if is(&["identify", "identification", "id"]) {
                    Some(Set::Identify)
                } else if is(&["verify", "verification"]) {
                    Some(Set::Verify)
                } else {
                    problem
                        .get_or_insert(format!("set `{}` is neither identify nor verify", text.to_ascii_lowercase()));
                    None
                }
            }
            _ => {}
        }
    }
    match (id, problem) {
        (None, _) => Err(BadLine { line, name: None, reason: "the pose name is empty".into() }),
        (Some(name), Some(reason)) => Err(BadLine { line, name: Some(name.to_string()), reason }),
        (Some(id), None) => Ok(AxisRow { line, id, q, retract, set }),
    }
}
