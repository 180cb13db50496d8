//! The paper's Table 4: per component x y z i j k the average and the range of the
//! error `measured - model`, and the position and orientation error norms (mean,
//! standard deviation), before (nominal model) and after (identified model).

use crate::identify::error_norms;

pub use crate::dataset::fit_tables::COMPONENTS;

pub use crate::dataset::fit_json::{ErrorStats, Table4Row};

/// Error statistics of the residuals `r` of one model on one set of poses.
pub fn stats(r: &[[f64; 6]]) -> ErrorStats {
    let n = r.len();
    let mut average = [0.0; 6];
    let mut range = [0.0; 6];
    for c in 0..6 {
        let v = r.iter().map(|e| e[c]);
        average[c] = mean(v.clone());
        // a NaN (an orientation not measured) would be passed over by max and min
        range[c] = if n == 0 || v.clone().any(f64::is_nan) {
            f64::NAN
        } else {
            v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
        };
    }
    let (pos, ori): (Vec<f64>, Vec<f64>) = r.iter().map(error_norms).unzip();
    ErrorStats {
        poses: n,
        average,
        range,
        position_mean: mean(pos.iter().copied()),
        position_std: std(&pos),
        position_max: max(&pos),
        orientation_mean: mean(ori.iter().copied()),
        orientation_std: std(&ori),
        orientation_max: max(&ori),
    }
}

/// Before, after, and the reduction in percent: `(|before| - |after|) / |before|`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Table4 {
    pub before: ErrorStats,
    pub after: ErrorStats,
}

pub fn reduction_pct(before: f64, after: f64) -> f64 {
    (before.abs() - after.abs()) / before.abs() * 100.0
}

/// A change of an error in words: `44.5 % less`, or `44.5 % more` when it grew.
pub fn change(before: f64, after: f64) -> String {
    let r = reduction_pct(before, after);
    if !r.is_finite() {
        "-".into()
    } else if r >= 0.0 {
        format!("{r:.1} % less")
    } else {
        format!("{:.1} % more", -r)
    }
}

impl Table4 {
    pub fn new(before: &[[f64; 6]], after: &[[f64; 6]]) -> Table4 {
        Table4 { before: stats(before), after: stats(after) }
    }

    /// The rows in the paper's order.
    pub fn rows(&self) -> Vec<Table4Row> {
        let (b, a) = (&self.before, &self.after);
        let mut rows = Vec::new();
        let mut push = |error: String, unit: &str, before: f64, after: f64| {
            // a session that measures no orientation has none to tabulate
            if unit == "rad" && !before.is_finite() && !after.is_finite() {
                return;
            }
            rows.push(Table4Row {
                error,
                unit: unit.to_string(),
                before,
                after,
                reduction_pct: reduction_pct(before, after),
            })
        };
        for (c, name) in COMPONENTS.iter().enumerate() {
            let unit = if c < 3 { "mm" } else { "rad" };
            push(format!("{name} average"), unit, b.average[c], a.average[c]);
            push(format!("{name} range"), unit, b.range[c], a.range[c]);
        }
        push("position error mean".into(), "mm", b.position_mean, a.position_mean);
        push("position error std".into(), "mm", b.position_std, a.position_std);
        push("orientation error mean".into(), "rad", b.orientation_mean, a.orientation_mean);
        push("orientation error std".into(), "rad", b.orientation_std, a.orientation_std);
        rows
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Sample standard deviation; NaN below two values.
pub fn std(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = mean(v.iter().copied());
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

/// What the verification sentence says before the orientation error when the tool axis
/// was not fitted (positions only: it is verified, not promised).
pub fn orientation_note(axis_fitted: bool) -> &'static str {
    if axis_fitted { "" } else { "not fitted (positions only): " }
}

/// The verification sentence's orientation clause: the error before and after (each
/// written by `number`), or that the session measures none (a table of positions).
pub fn orientation_clause(axis_fitted: bool, before: f64, after: f64, number: impl Fn(f64) -> String) -> String {
    if before.is_nan() && after.is_nan() {
        return "no orientation measured".into();
    }
    format!(
        "{}orientation error {} -> {} rad ({})",
        orientation_note(axis_fitted),
        number(before),
        number(after),
        change(before, after)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_known_errors() {
        let r = [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [3.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 4.0, 3.0, 0.0, 0.0, 0.0]];
        let s = stats(&r);
        assert_eq!(s.average[0], 4.0 / 3.0);
        assert_eq!(s.range[0], 3.0);
        assert_eq!(s.range[1], 4.0);
        // norms 1, 3, 5
        assert_eq!(s.position_mean, 3.0);
        assert_eq!(s.position_std, 2.0);
        assert_eq!(s.position_max, 5.0);
        assert_eq!(s.orientation_mean, 0.0);
    }

    #[test]
    fn reduction_matches_the_papers_table() {
        // Table 4: k average 3.05e-6 -> 3.55e-6 is -16.4 %, x average 0.1192 -> -0.00651 is 94.5 %
        assert!((reduction_pct(3.05e-6, 3.55e-6) + 16.4).abs() < 0.05);
        assert!((reduction_pct(0.1192, -0.00651) - 94.5).abs() < 0.05);
    }

    #[test]
    fn a_worse_error_reads_more_not_negative_less() {
        assert_eq!(change(0.233, 0.337), "44.6 % more");
        assert_eq!(change(0.209, 0.096), "54.1 % less");
    }

    #[test]
    fn no_poses_gives_nan_not_a_panic() {
        let s = stats(&[]);
        assert!(s.position_mean.is_nan() && s.range[0].is_nan());
    }
}
