//! The figure of `meta verify`: each pose's position error on the new session, the
//! nominal model and the calibration (both with the frames named identified again).

use super::plot::{AFTER, BEFORE};
use crate::fit::reverify::Reverified;
use std::path::Path;

/// The figure's file stem, beside `verify.json`.
pub const STEM: &str = "verify";

/// Write `verify.png` and `verify.svg` into `dir` (the new session's dataset).
pub fn write(dir: &Path, model: &str, v: &Reverified) -> anyhow::Result<()> {
    super::register_font()?;
    let norm = |r: &[f64; 6]| crate::identify::error_norms(r).0;
    let before: Vec<f64> = v.before.iter().map(norm).collect();
    let after: Vec<f64> = v.after.iter().map(norm).collect();
    let caption = format!(
        "position error RMS {:.4} mm nominal -> {:.4} mm with the calibration of {model}",
        v.rms.before, v.rms.after
    );
    let series = [
        ("nominal model, frames identified again", BEFORE, before),
        ("calibration, frames identified again", AFTER, after),
    ];
    let title = "A calibration checked on another session: position error per pose";
    super::plot::render(
        dir,
        STEM,
        (1300, 560),
        Some(title),
        &|a| super::figures::index_chart(a, &caption, "position error (mm)", &series, false),
        &|a| super::figures::index_chart(a, &caption, "position error (mm)", &series, false),
    )
}
