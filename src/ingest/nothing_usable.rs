//! A session whose every pose was refused is a data error, not an empty dataset: the
//! message names the cause the refusals share, once, with the hint it implies (every
//! retraction off by one factor of 1000 is a length unit, not 120 moved spindles).

use super::session::Ingested;
use crate::error::DataError;
use std::path::Path;

/// Length units whose factor to mm a retraction ratio can reveal: (name, mm per unit).
const UNITS: [(&str, f64); 5] = [("m", 1000.0), ("cm", 10.0), ("in", 25.4), ("ft", 304.8), ("um", 1e-3)];

/// The error of an ingest that kept no pose.
pub fn error(raw: &Path, ing: &Ingested) -> DataError {
    let n = ing.rejects.len();
    let head = format!("{}: no usable pose: all {n} inputs were rejected", raw.display());
    if let Some(hint) = unit_hint(ing) {
        return DataError(format!("{head}, every pose for its retraction; {hint}"));
    }
    match common_reason(ing) {
        Some((count, example)) => DataError(format!(
            "{head}; {count} of them for the same cause, e.g. {example} (all rejects are in the message above and in rejects.parquet of a run that keeps a pose)"
        )),
        None => DataError(format!("{head}: check that the exports and the axis log belong to the same session")),
    }
}

/// When every refused pose's measured retraction is the commanded one times the same
/// unit factor: which unit the export is probably in.
fn unit_hint(ing: &Ingested) -> Option<String> {
    let poses_refused = ing.retractions.len();
    if poses_refused == 0 || poses_refused * 2 < ing.rejects.len() {
        return None;
    }
    let mut ratios: Vec<f64> =
        ing.retractions.iter().filter(|(_, c)| *c > 0.0).map(|(m, c)| m / c).filter(|r| *r > 0.0).collect();
    if ratios.len() < poses_refused.div_ceil(2) {
        return None;
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    // measured in mm that are really `unit`: measured = commanded / (mm per unit)
    let (unit, _) = UNITS.iter().find(|(_, mm)| (median * mm - 1.0).abs() < 0.02)?;
    Some(format!(
        "the measured retractions are the commanded ones divided by {:.1} (median {median:.6}): the export's length unit is {unit}, not the {} it was read in; name it in the export's AXES line (// AXES = CARTESIAN: X, Y, Z ({unit})) or export in mm",
        1.0 / median,
        ing.unit
    ))
}

/// The reason most rejects share, with numbers taken out to compare them: (how many,
/// one of them as it reads).
fn common_reason(ing: &Ingested) -> Option<(usize, String)> {
    let shape = |r: &str| -> String { r.chars().filter(|c| !c.is_ascii_digit() && *c != '.' && *c != '-').collect() };
    let mut counts: std::collections::BTreeMap<String, (usize, String)> = Default::default();
    for r in &ing.rejects {
        let e = counts.entry(shape(&r.reason)).or_insert((0, format!("{} ({}): {}", r.name, r.source, r.reason)));
        e.0 += 1;
    }
    counts.into_values().max_by_key(|(c, _)| *c).filter(|(c, _)| *c * 2 > ing.rejects.len())
}
