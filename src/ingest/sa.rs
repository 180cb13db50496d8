//! Spatial Analyzer "Export ASCII Points" files, in every dialect formats.md lists:
//! `//` comment header (all optional; the AXES line carries the length unit, the
//! format line names the columns), comma-plus-spaces or tab separators, names
//! `Collection, Group, Point` | `Group, Point` | `Point` | none, optional `Ux Uy Uz`
//! and time columns, UTF-8 with or without BOM, LF / CRLF / CR line ends.
//!
//! The parser takes bytes, so tests feed it anything. A file that cannot be read as
//! an export at all (binary, empty, unknown unit) is an error; a line that cannot be
//! read is a rejected line with its reason, and the rest goes on.

use std::io::Read;

/// Length unit of an export, as mm per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthUnit {
    pub name: &'static str,
    pub mm: f64,
    /// Power of ten of mm per unit, when it is one (exact decimal conversion).
    pub pow10: Option<i32>,
}

pub const UNITS: [LengthUnit; 5] = [
    LengthUnit { name: "mm", mm: 1.0, pow10: Some(0) },
    LengthUnit { name: "m", mm: 1000.0, pow10: Some(3) },
    LengthUnit { name: "cm", mm: 10.0, pow10: Some(1) },
    LengthUnit { name: "in", mm: 25.4, pow10: None },
    LengthUnit { name: "ft", mm: 304.8, pow10: None },
];

pub fn unit_named(name: &str) -> Option<LengthUnit> {
    let n = name.trim().to_ascii_lowercase();
    let n = match n.as_str() {
        "millimeters" | "millimetres" | "millimeter" | "millimetre" => "mm",
        "meters" | "metres" | "meter" | "metre" => "m",
        "centimeters" | "centimetres" => "cm",
        "inch" | "inches" | "\"" => "in",
        "feet" | "foot" => "ft",
        other => other,
    }
    .to_string();
    UNITS.iter().copied().find(|u| u.name == n)
}

/// One point as read, coordinates already in mm.
#[derive(Debug, Clone, PartialEq)]
pub struct RawPoint {
    /// 1-based line number in the file.
    pub line: usize,
    pub collection: Option<String>,
    pub group: Option<String>,
    /// Point name (the row number when the export has no names).
    pub name: String,
    pub xyz: [f64; 3],
    /// 1-sigma uncertainties (mm) when the export has them.
    pub sigma: Option<[f64; 3]>,
    pub time: Option<String>,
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
    #[error("{source_name}, line {line}: unknown length unit `{unit}`: export in mm, m, cm, in or ft")]
    UnknownUnit { source_name: String, line: usize, unit: String },
    #[error("{source_name}: no point could be read (first problem: line {line}: {reason})")]
    NoPoints { source_name: String, line: usize, reason: String },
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
    if line.contains('\t') {
        line.split('\t').map(str::trim).collect()
    } else {
        line.split(',').map(str::trim).collect()
    }
}

/// Parse a decimal number into mm. For power-of-ten units the decimal point is
/// shifted in the text before the conversion to binary, so that the same point
/// exported in mm, cm or m gives the very same f64.
pub fn parse_length(text: &str, unit: LengthUnit) -> Option<f64> {
    let t = text.trim();
    if t.is_empty() {
        return None;
    }
    let v: f64 = match unit.pow10 {
        Some(0) => t.parse().ok()?,
        Some(p) => {
            let base: f64 = t.parse().ok()?;
            if !base.is_finite() {
                return Some(base);
            }
            shift_decimal(t, p).and_then(|s| s.parse().ok()).unwrap_or(base * unit.mm)
        }
        None => t.parse::<f64>().ok()? * unit.mm,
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

pub fn parse_bytes(bytes: &[u8], source_name: &str) -> Result<SaFile, SaError> {
    let src = source_name.to_string();
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(SaError::Empty { source_name: src });
    }
    if let Some(offset) = bytes.iter().position(|&b| b == 0 || (b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r'))) {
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

    let mut unit = UNITS[0];
    let mut unit_declared = false;
    let mut columns: Option<Vec<Col>> = None;
    let mut warnings = Vec::new();
    let mut points = Vec::new();
    let mut bad_lines = Vec::new();
    let mut row = 0usize;
    let mut prev_line: Option<&str> = None;

    let numbered = super::numbered_lines(&text);
    let ends_with_newline = text.ends_with(['\n', '\r']);
    let last_line = numbered.last().map(|(n, _)| *n).unwrap_or(0);

    for &(line, content) in &numbered {
        let trimmed = content.trim();
        if trimmed.is_empty() {
            continue;
        }
        if let Some(comment) = trimmed.strip_prefix("//") {
            let c = comment.trim();
            if c.to_ascii_uppercase().starts_with("AXES") {
                if let (Some(open), Some(close)) = (c.rfind('('), c.rfind(')')) {
                    if open < close {
                        let u = &c[open + 1..close];
                        unit = unit_named(u).ok_or_else(|| SaError::UnknownUnit {
                            source_name: src.clone(),
                            line,
                            unit: u.trim().to_string(),
                        })?;
                        unit_declared = true;
                    }
                }
            } else {
                let cols: Vec<Col> = split_fields(c).iter().map(|f| column_of(f)).collect();
                if cols.contains(&Col::X) && cols.contains(&Col::Y) && cols.contains(&Col::Z) {
                    let others = split_fields(c)
                        .iter()
                        .zip(&cols)
                        .filter(|(_, k)| **k == Col::Other)
                        .map(|(n, _)| n.to_string())
                        .collect::<Vec<_>>();
                    if !others.is_empty() {
                        warnings.push(format!(
                            "{src}, line {line}: unknown columns {} are kept aside and not used",
                            others.join(", ")
                        ));
                    }
                    columns = Some(cols);
                }
            }
            continue;
        }
        row += 1;
        let fields = split_fields(content);
        let truncated = line == last_line && !ends_with_newline;
        // A last line without a line end may have been cut inside a number: it is
        // suspect when it has fewer decimals than the line before.
        let shortened = truncated
            && prev_line.is_some_and(|prev: &str| {
                let before = split_fields(prev);
                before.len() == fields.len() && fields.iter().zip(&before).any(|(f, b)| decimals_of(f) < decimals_of(b))
            });
        match read_point(&fields, columns.as_deref(), unit, line, row) {
            Ok(p) if shortened => bad_lines.push(BadLine {
                line,
                name: Some(p.name),
                reason: "the last line has no line end and fewer decimals than the line before: the file looks truncated; export it again".into(),
            }),
            Ok(p) => {
                prev_line = Some(content);
                points.push(p)
            }
            Err((name, mut reason)) => {
                if truncated {
                    reason = format!("{reason} (the last line has no line end: the file looks truncated)");
                }
                bad_lines.push(BadLine { line, name, reason });
            }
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

/// Digits after the decimal point of a numeric field (0 for text).
fn decimals_of(field: &str) -> usize {
    match field.split_once('.') {
        Some((_, frac)) => frac.chars().take_while(|c| c.is_ascii_digit()).count(),
        None => 0,
    }
}

type LineError = (Option<String>, String);

fn read_point(
    fields: &[&str],
    columns: Option<&[Col]>,
    unit: LengthUnit,
    line: usize,
    row: usize,
) -> Result<RawPoint, LineError> {
    let coord = |text: &str, axis: &str, name: &Option<String>| -> Result<f64, LineError> {
        match parse_length(text, unit) {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err((name.clone(), format!("{axis} = `{text}` is not a finite number"))),
            None if text.is_empty() => Err((name.clone(), format!("{axis} is missing"))),
            None => Err((name.clone(), format!("{axis} = `{text}` is not a number"))),
        }
    };
    let non_empty = |s: &str| if s.is_empty() { None } else { Some(s.to_string()) };
    match columns {
        Some(cols) => {
            let get = |c: Col| cols.iter().position(|k| *k == c).and_then(|i| fields.get(i).copied());
            let collection = get(Col::Collection).and_then(non_empty);
            let group = get(Col::Group).and_then(non_empty);
            let name = match get(Col::Point).and_then(non_empty) {
                Some(n) => n,
                None if cols.contains(&Col::Point) => {
                    return Err((None, "the point name is empty".into()));
                }
                None => row.to_string(),
            };
            let named = Some(name.clone());
            if fields.len() < cols.len() {
                let needed = cols.iter().rposition(|c| matches!(c, Col::X | Col::Y | Col::Z)).unwrap_or(0) + 1;
                if fields.len() < needed {
                    return Err((named, format!("{} fields where the format line names {}", fields.len(), cols.len())));
                }
            }
            let x = coord(get(Col::X).unwrap_or(""), "X", &named)?;
            let y = coord(get(Col::Y).unwrap_or(""), "Y", &named)?;
            let z = coord(get(Col::Z).unwrap_or(""), "Z", &named)?;
            let sigma = match (get(Col::Ux), get(Col::Uy), get(Col::Uz)) {
                (Some(a), Some(b), Some(c)) => {
                    Some([coord(a, "Ux", &named)?, coord(b, "Uy", &named)?, coord(c, "Uz", &named)?])
                }
                _ => None,
            };
            Ok(RawPoint {
                line,
                collection,
                group,
                name,
                xyz: [x, y, z],
                sigma,
                time: get(Col::Time).and_then(non_empty),
            })
        }
        None => {
            // No format line: the text fields before the last three numbers are names.
            if fields.len() < 3 {
                let name = if fields.len() > 1 { non_empty(fields[0]) } else { None };
                return Err((name, format!("{} fields: a point needs a name and X, Y, Z", fields.len())));
            }
            let k = fields.len() - 3;
            if k > 3 {
                return Err((
                    non_empty(fields[k - 1]),
                    format!("{} fields: at most Collection, Group, Point before X, Y, Z", fields.len()),
                ));
            }
            let names: Vec<Option<String>> = fields[..k].iter().map(|s| non_empty(s)).collect();
            let (collection, group, name) = match k {
                3 => (names[0].clone(), names[1].clone(), names[2].clone()),
                2 => (None, names[0].clone(), names[1].clone()),
                1 => (None, None, names[0].clone()),
                _ => (None, None, Some(row.to_string())),
            };
            let name = name.ok_or((None, "the point name is empty".to_string()))?;
            let named = Some(name.clone());
            let x = coord(fields[k], "X", &named)?;
            let y = coord(fields[k + 1], "Y", &named)?;
            let z = coord(fields[k + 2], "Z", &named)?;
            Ok(RawPoint { line, collection, group, name, xyz: [x, y, z], sigma: None, time: None })
        }
    }
}

#[cfg(test)]
mod tests;
