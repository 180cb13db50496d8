//! Spatial Analyzer "Export ASCII Points" files, in every dialect docs/formats.md lists:
//! `//` comment header (all optional; the AXES line carries the length unit, the
//! format line names the columns), comma-plus-spaces or tab separators, names
//! `Collection, Group, Point` | `Group, Point` | `Point` | none, optional `Ux Uy Uz`
//! and time columns, UTF-8 with or without BOM, LF / CRLF / CR line ends.
//!
//! The parser takes bytes, so tests feed it anything. A file that cannot be read as
//! an export at all (binary, empty, unknown unit) is an error; a line that cannot be
//! read is a rejected line with its reason, and the rest goes on.

use compact_str::{CompactString, ToCompactString};
use std::io::Read;
use std::sync::Arc;

/// Length unit of an export (the units module's, shared by every reader).
pub use crate::units::Length as LengthUnit;

/// A length unit by name (`mm`, `millimeters`, ...).
pub fn unit_named(name: &str) -> Option<LengthUnit> {
    crate::units::length(name)
}

/// One point as read, coordinates already in mm.
#[derive(Debug, Clone, PartialEq)]
pub struct RawPoint {
    /// 1-based line number in the file.
    pub line: usize,
    pub collection: Option<Arc<str>>,
    pub group: Option<Arc<str>>,
    /// Point name (the row number when the export has no names).
    pub name: compact_str::CompactString,
    pub xyz: [f64; 3],
    /// Uncertainties and time stamp, when the export has them (boxed: most exports
    /// have neither, and a million points are moved several times).
    pub extra: Option<Box<PointExtra>>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PointExtra {
    /// 1-sigma uncertainties (mm).
    pub sigma: Option<[f64; 3]>,
    pub time: Option<String>,
}

impl RawPoint {
    pub fn sigma(&self) -> Option<[f64; 3]> {
        self.extra.as_ref().and_then(|e| e.sigma)
    }
}

/// A line that could not be read as a point.
#[derive(Debug, Clone, PartialEq)]
pub struct BadLine {
    pub line: usize,
    pub name: Option<String>,
    pub reason: String,
}

#[derive(Debug, Clone)]
pub struct SaFile {
    pub unit: LengthUnit,
    /// False when no AXES line named the unit (mm was assumed).
    pub unit_declared: bool,
    pub points: Vec<RawPoint>,
    pub bad_lines: Vec<BadLine>,
    pub warnings: Vec<String>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SaError {
    #[error("{source_name}: cannot be read: {message}")]
    Io { source_name: String, message: String },
    #[error("{source_name}: the file is empty: export the points again from Spatial Analyzer")]
    Empty { source_name: String },
    #[error(
        "{source_name}: binary data at byte {offset}: this is not an SA ASCII point export (use Export ASCII Points)"
    )]
    Binary { source_name: String, offset: usize },
    /// Not UTF-8 or ASCII text (the reason says to save it as UTF-8).
    #[error("{reason}")]
    Encoding { reason: String },
    #[error(
        "{source_name}, line {line}: unknown length unit `{unit}`: export in one of {}",
        crate::units::length_names()
    )]
    UnknownUnit { source_name: String, line: usize, unit: String },
    #[error("{source_name}: no point could be read (first problem: line {line}: {reason})")]
    NoPoints { source_name: String, line: usize, reason: String },
}

impl crate::error::Classified for SaError {
    fn kind(&self) -> crate::error::Kind {
        match self {
            // an export that cannot be read is one the session names wrong
            SaError::Io { .. }
            | SaError::Empty { .. }
            | SaError::Binary { .. }
            | SaError::Encoding { .. }
            | SaError::UnknownUnit { .. }
            | SaError::NoPoints { .. } => crate::error::Kind::Data,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Col {
    Collection,
    Group,
    Point,
    X,
    Y,
    Z,
    Ux,
    Uy,
    Uz,
    Time,
    Other,
}

fn column_of(name: &str) -> Col {
    match name.trim().to_ascii_lowercase().as_str() {
        "collection" => Col::Collection,
        "group" => Col::Group,
        "point" | "point name" | "name" => Col::Point,
        "x" => Col::X,
        "y" => Col::Y,
        "z" => Col::Z,
        "ux" | "sx" | "sigma x" => Col::Ux,
        "uy" | "sy" | "sigma y" => Col::Uy,
        "uz" | "sz" | "sigma z" => Col::Uz,
        "time" | "timestamp" | "time stamp" | "date/time" => Col::Time,
        _ => Col::Other,
    }
}

/// Split a data line: a tab, or a comma followed by any spaces. Fields are trimmed.
fn split_fields(line: &str) -> Vec<&str> {
    let mut v = Vec::new();
    split_fields_into(line, &mut v);
    v
}

/// [`split_fields`] into a buffer reused from line to line.
fn split_fields_into<'a>(line: &'a str, out: &mut Vec<&'a str>) {
    out.clear();
    let sep = if memchr::memchr(b'\t', line.as_bytes()).is_some() { b'\t' } else { b',' };
    split_on(line, sep, out)
}

/// Split at an ASCII separator, trimming each field. A byte loop: the fields are
/// short, and `str::split` costs a search set-up per field.
pub(crate) fn split_on<'a>(line: &'a str, sep: u8, out: &mut Vec<&'a str>) {
    let mut start = 0;
    for (i, &c) in line.as_bytes().iter().enumerate() {
        if c == sep {
            // `sep` is ASCII, so `i` is a char boundary.
            out.push(trim_field(&line[start..i]));
            start = i + 1;
        }
    }
    out.push(trim_field(&line[start..]));
}

/// `str::trim`, fast for ASCII: Unicode whitespace (a no-break space from a Latin-1
/// export) is still trimmed.
pub(crate) fn trim_field(s: &str) -> &str {
    let t = s.trim_ascii();
    let b = t.as_bytes();
    if b.first().is_some_and(|c| *c >= 0x80) || b.last().is_some_and(|c| *c >= 0x80) { t.trim() } else { t }
}

/// A decimal number: the fast parser, with the standard library's for anything it
/// does not take. Both round correctly, so the values are the same.
pub(crate) fn parse_f64(t: &str) -> Option<f64> {
    fast_float2::parse::<f64, _>(t).ok().or_else(|| t.parse().ok())
}

/// Parse a decimal number into mm. For power-of-ten units the decimal point is
/// shifted in the text before the conversion to binary, so that the same point
/// exported in mm, cm or m gives the very same f64.
pub fn parse_length(text: &str, unit: LengthUnit) -> Option<f64> {
    let t = trim_field(text);
    if t.is_empty() {
        return None;
    }
    let v: f64 = match unit.pow10 {
        Some(0) => parse_f64(t)?,
        Some(p) => {
            let base = parse_f64(t)?;
            if !base.is_finite() {
                return Some(base);
            }
            shift_decimal(t, p).and_then(|s| parse_f64(&s)).unwrap_or(base * unit.mm)
        }
        None => parse_f64(t)? * unit.mm,
    };
    Some(v)
}

/// `"1.2345"` shifted by 3 -> `"1234.5"`; handles a sign and an exponent.
fn shift_decimal(t: &str, p: i32) -> Option<String> {
    let (mantissa, exp) = match t.find(['e', 'E']) {
        Some(i) => (&t[..i], t[i + 1..].parse::<i32>().ok()?),
        None => (t, 0),
    };
    let (sign, digits) = match mantissa.strip_prefix('-') {
        Some(rest) => ("-", rest),
        None => ("", mantissa.strip_prefix('+').unwrap_or(mantissa)),
    };
    let (int, frac) = digits.split_once('.').unwrap_or((digits, ""));
    if !int.chars().chain(frac.chars()).all(|c| c.is_ascii_digit()) || (int.is_empty() && frac.is_empty()) {
        return None;
    }
    Some(format!("{sign}{int}{frac}e{}", exp + p - frac.len() as i32))
}

/// Read an export from bytes. `source_name` is used in messages.
pub fn parse(mut reader: impl Read, source_name: &str) -> Result<SaFile, SaError> {
    let mut bytes = Vec::new();
    reader
        .read_to_end(&mut bytes)
        .map_err(|e| SaError::Io { source_name: source_name.into(), message: e.to_string() })?;
    parse_bytes(&bytes, source_name)
}

// Long: one pass over the bytes, the hot path of ingest (docs/benchmarks.md): the line's state (its number, the header, the unit, the collection) stays in the loop's locals.
pub fn parse_bytes(bytes: &[u8], source_name: &str) -> Result<SaFile, SaError> {
    let src = source_name.to_string();
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(SaError::Empty { source_name: src });
    }
    if let Some(reason) = crate::text::utf16_refusal(bytes, &src) {
        return Err(SaError::Encoding { reason });
    }
    if let Some(offset) = first_control_byte(bytes) {
        return Err(SaError::Binary { source_name: src, offset });
    }
    let text = match std::str::from_utf8(bytes) {
        Ok(t) => std::borrow::Cow::Borrowed(t),
        Err(e) => {
            // SA on Windows may write Latin-1 names; text with stray bytes is read lossily,
            // but a file that is mostly not text is binary.
            let bad = bytes.iter().filter(|b| **b >= 0x80).count();
            if bad * 10 > bytes.len() {
                return Err(SaError::Binary { source_name: src, offset: e.valid_up_to() });
            }
            String::from_utf8_lossy(bytes)
        }
    };
    // names read with replacement characters: said, since a name then matches nothing
    let lossy = match &text {
        std::borrow::Cow::Owned(_) => crate::text::latin1_note(bytes, &src),
        std::borrow::Cow::Borrowed(_) => None,
    };

    // A serial pass reads the comment lines, whose unit and format line hold for the
    // data lines after them; the data lines are then read in parallel chunks and
    // merged in file order, so the result does not depend on the thread count.
    let mut layouts: Vec<Layout> = vec![Layout { columns: None, unit: crate::units::MM }];
    let mut unit_declared = false;
    let mut warnings = Vec::new();
    if let Some(note) = lossy {
        warnings.push(format!("{note} (read with replacement characters)"));
    }
    let mut data: Vec<DataLine> = Vec::new();

    let numbered = super::numbered_lines(&text);
    let ends_with_newline = text.ends_with(['\n', '\r']);
    let last_line = numbered.last().map(|(n, _)| *n).unwrap_or(0);

    for &(line, content) in &numbered {
        let trimmed = content.trim();
        if trimmed.is_empty() {
            continue;
        }
        let Some(comment) = trimmed.strip_prefix("//") else {
            data.push(DataLine { line, row: data.len() + 1, content, layout: layouts.len() - 1 });
            continue;
        };
        let c = comment.trim();
        let current = layouts[layouts.len() - 1].clone();
        if c.to_ascii_uppercase().starts_with("AXES") {
            if let (Some(open), Some(close)) = (c.rfind('('), c.rfind(')'))
                && open < close
            {
                let u = &c[open + 1..close];
                let unit = unit_named(u).ok_or_else(|| SaError::UnknownUnit {
                    source_name: src.clone(),
                    line,
                    unit: u.trim().to_string(),
                })?;
                unit_declared = true;
                layouts.push(Layout { unit, ..current });
            }
        } else {
            let names = split_fields(c);
            let cols: Vec<Col> = names.iter().map(|f| column_of(f)).collect();
            if cols.contains(&Col::X) && cols.contains(&Col::Y) && cols.contains(&Col::Z) {
                let others: Vec<&str> =
                    names.iter().zip(&cols).filter(|(_, k)| **k == Col::Other).map(|(n, _)| *n).collect();
                if !others.is_empty() {
                    warnings.push(format!(
                        "{src}, line {line}: unknown columns {} are kept aside and not used",
                        others.join(", ")
                    ));
                }
                layouts.push(Layout { columns: Some(cols), ..current });
            }
        }
    }
    let unit = layouts[layouts.len() - 1].unit;

    use rayon::prelude::*;
    // An indexed collect writes each result in its place: no regrowing of a vector
    // of a million points.
    let mut read: Vec<Result<RawPoint, BadLine>> = data
        .par_iter()
        .with_min_len(4096)
        .map_init(
            || (Interner::default(), Vec::new()),
            |(names, fields), d| {
                split_fields_into(d.content, fields);
                let l = &layouts[d.layout];
                read_point(fields, l.columns.as_deref(), l.unit, d.line, d.row, names)
                    .map_err(|(name, reason)| BadLine { line: d.line, name, reason })
            },
        )
        .collect();

    // A last line without a line end may have been cut inside a number: it is
    // suspect when it has fewer decimals than the point line before.
    if let Some(last) = data.last().filter(|d| d.line == last_line && !ends_with_newline) {
        let prev = data.iter().zip(&read).rev().skip(1).find(|(_, r)| r.is_ok()).map(|(d, _)| d.content);
        let n = read.len() - 1;
        match &mut read[n] {
            Ok(p) => {
                let fields = split_fields(last.content);
                let shortened = prev.is_some_and(|prev| {
                    let before = split_fields(prev);
                    before.len() == fields.len()
                        && fields.iter().zip(&before).any(|(f, b)| decimals_of(f) < decimals_of(b))
                });
                if shortened {
                    read[n] = Err(BadLine {
                        line: last.line,
                        name: Some(p.name.to_string()),
                        reason: "the last line has no line end and fewer decimals than the line before: the file looks truncated; export it again".into(),
                    });
                }
            }
            Err(b) => b.reason = format!("{} (the last line has no line end: the file looks truncated)", b.reason),
        }
    }
    let mut points = Vec::with_capacity(read.len());
    let mut bad_lines = Vec::new();
    for r in read {
        match r {
            Ok(p) => points.push(p),
            Err(b) => bad_lines.push(b),
        }
    }
    if !unit_declared {
        warnings.push(format!("{src}: no AXES line names the length unit: mm assumed"));
    }
    if points.is_empty() {
        let (line, reason) =
            bad_lines.first().map(|b| (b.line, b.reason.clone())).unwrap_or((0, "there are only comment lines".into()));
        return Err(SaError::NoPoints { source_name: src, line, reason });
    }
    Ok(SaFile { unit, unit_declared, points, bad_lines, warnings })
}

/// The unit and format line in effect from some line on.
#[derive(Debug, Clone)]
struct Layout {
    columns: Option<Vec<Col>>,
    unit: LengthUnit,
}

struct DataLine<'a> {
    line: usize,
    /// 1-based count of data lines: a point's name when the export has none.
    row: usize,
    content: &'a str,
    layout: usize,
}

/// Collection and group names repeat on every line: each distinct one is stored once.
#[derive(Default)]
struct Interner {
    recent: Vec<Arc<str>>,
}

impl Interner {
    fn get(&mut self, s: &str) -> Option<Arc<str>> {
        if s.is_empty() {
            return None;
        }
        if let Some(a) = self.recent.iter().find(|a| a.as_ref() == s) {
            return Some(a.clone());
        }
        let a: Arc<str> = s.into();
        if self.recent.len() == 16 {
            self.recent.remove(0);
        }
        self.recent.push(a.clone());
        Some(a)
    }
}

/// The offset of the first control byte other than tab, LF and CR. Checked a block
/// at a time with a branch-free fold the compiler vectorises, then searched exactly.
fn first_control_byte(bytes: &[u8]) -> Option<usize> {
    let bad = |b: u8| b < 0x20 && b != b'\t' && b != b'\n' && b != b'\r';
    let mut offset = 0;
    for block in bytes.chunks(4096) {
        if block.iter().fold(false, |acc, &b| acc | bad(b)) {
            return block.iter().position(|&b| bad(b)).map(|i| offset + i);
        }
        offset += block.len();
    }
    None
}

/// Digits after the decimal point of a numeric field (0 for text).
fn decimals_of(field: &str) -> usize {
    match field.split_once('.') {
        Some((_, frac)) => frac.chars().take_while(|c| c.is_ascii_digit()).count(),
        None => 0,
    }
}

type LineError = (Option<String>, String);

fn coord(text: &str, axis: &str, unit: LengthUnit) -> Result<f64, String> {
    match parse_length(text, unit) {
        Some(v) if !v.is_finite() => Err(format!("{axis} = `{text}` is not a finite number")),
        // a tracker measures within tens of metres: beyond 10 km the cell is corrupt
        Some(v) if v.abs() > super::table_session::MAX_COORDINATE_MM => {
            Err(format!("{axis} = `{text}` is {v:.3e} mm from the tracker, beyond any measurement: a corrupt value"))
        }
        Some(v) => Ok(v),
        None if text.is_empty() => Err(format!("{axis} is missing")),
        None => Err(format!("{axis} = `{text}` is not a number")),
    }
}

// Long: the fields of a point's line, one after another.
fn read_point(
    fields: &[&str],
    columns: Option<&[Col]>,
    unit: LengthUnit,
    line: usize,
    row: usize,
    names: &mut Interner,
) -> Result<RawPoint, LineError> {
    let owned = |s: &str| if s.is_empty() { None } else { Some(s.to_string()) };
    match columns {
        Some(cols) => {
            let get = |c: Col| cols.iter().position(|k| *k == c).and_then(|i| fields.get(i).copied());
            let name = match get(Col::Point).filter(|s| !s.is_empty()) {
                Some(n) => CompactString::from(n),
                None if cols.contains(&Col::Point) => {
                    return Err((None, "the point name is empty".into()));
                }
                None => row.to_compact_string(),
            };
            let fail = |reason: String| (Some(name.to_string()), reason);
            if fields.len() < cols.len() {
                let needed = cols.iter().rposition(|c| matches!(c, Col::X | Col::Y | Col::Z)).unwrap_or(0) + 1;
                if fields.len() < needed {
                    return Err(fail(format!("{} fields where the format line names {}", fields.len(), cols.len())));
                }
            }
            let xyz = [
                coord(get(Col::X).unwrap_or(""), "X", unit).map_err(fail)?,
                coord(get(Col::Y).unwrap_or(""), "Y", unit).map_err(fail)?,
                coord(get(Col::Z).unwrap_or(""), "Z", unit).map_err(fail)?,
            ];
            let sigma = match (get(Col::Ux), get(Col::Uy), get(Col::Uz)) {
                (Some(a), Some(b), Some(c)) => Some([
                    coord(a, "Ux", unit).map_err(fail)?,
                    coord(b, "Uy", unit).map_err(fail)?,
                    coord(c, "Uz", unit).map_err(fail)?,
                ]),
                _ => None,
            };
            Ok(RawPoint {
                line,
                collection: get(Col::Collection).and_then(|s| names.get(s)),
                group: get(Col::Group).and_then(|s| names.get(s)),
                name,
                xyz,
                extra: match (sigma, get(Col::Time).and_then(owned)) {
                    (None, None) => None,
                    (sigma, time) => Some(Box::new(PointExtra { sigma, time })),
                },
            })
        }
        None => {
            // No format line: the text fields before the last three numbers are names.
            if fields.len() < 3 {
                let name = if fields.len() > 1 { owned(fields[0]) } else { None };
                return Err((name, format!("{} fields: a point needs a name and X, Y, Z", fields.len())));
            }
            let k = fields.len() - 3;
            if k > 3 {
                return Err((
                    owned(fields[k - 1]),
                    format!("{} fields: at most Collection, Group, Point before X, Y, Z", fields.len()),
                ));
            }
            let (collection, group, name) = match k {
                3 => (names.get(fields[0]), names.get(fields[1]), owned(fields[2])),
                2 => (None, names.get(fields[0]), owned(fields[1])),
                1 => (None, None, owned(fields[0])),
                _ => (None, None, Some(row.to_string())),
            };
            let name = name.ok_or((None, "the point name is empty".to_string()))?;
            let fail = |reason: String| (Some(name.clone()), reason);
            let name = CompactString::from(name.as_str());
            let xyz = [
                coord(fields[k], "X", unit).map_err(fail)?,
                coord(fields[k + 1], "Y", unit).map_err(fail)?,
                coord(fields[k + 2], "Z", unit).map_err(fail)?,
            ];
            Ok(RawPoint { line, collection, group, name, xyz, extra: None })
        }
    }
}

#[cfg(test)]
mod tests;
