//! Drift of each parameter across nightly sessions: control limits from a baseline
//! window (the first N sessions), mean +- k combined sigma, and a flag when a later
//! session's value leaves them.
//!
//! The combined sigma is the spread expected of one new session around the baseline
//! mean: the larger of the baseline's session-to-session spread and the sessions' own
//! std (covariance and base frame, `std_total`), inflated by sqrt(1 + 1/N) for the uncertainty of the mean itself.
//! With pure measurement noise and N = 5 the limits sit at about 3.3 std, so a shift
//! of 5 std is flagged about 19 times in 20 and a false alarm is about 1 in 1000 per
//! parameter and session.

use super::history::Row;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub mean: f64,
    pub combined_sigma: f64,
    pub lower: f64,
    pub upper: f64,
}

/// Limits of `parameter` from the first `baseline` sessions of `history`, or None
/// while there are fewer.
pub fn limits(history: &[Row], parameter: &str, baseline: usize, k: f64) -> Option<Limits> {
    let sessions = super::history::sessions(history);
    if sessions.len() < baseline {
        return None;
    }
    let base = &sessions[..baseline];
    let rows: Vec<&Row> =
        history.iter().filter(|r| r.parameter == parameter && base.contains(&r.session.as_str())).collect();
    if rows.len() < 2 {
        return None;
    }
    let n = rows.len() as f64;
    let mean = rows.iter().map(|r| r.identified).sum::<f64>() / n;
    let between = (rows.iter().map(|r| (r.identified - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let within = (rows.iter().map(|r| r.std_total * r.std_total).sum::<f64>() / n).sqrt();
    let combined_sigma = between.max(within) * (1.0 + 1.0 / n).sqrt();
    Some(Limits { mean, combined_sigma, lower: mean - k * combined_sigma, upper: mean + k * combined_sigma })
}

pub fn outside(value: f64, l: &Limits) -> bool {
    !(value >= l.lower && value <= l.upper)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(session: &str, v: f64, std: f64) -> Row {
        Row {
            machine: "m".into(),
            session: session.into(),
            key: String::new(),
            time_ms: 0,
            parameter: "L1".into(),
            unit: "mm".into(),
            identified: v,
            std,
            std_total: std,
            flagged: false,
            lower: f64::NAN,
            upper: f64::NAN,
            verify_position_before: 0.0,
            verify_position_after: 0.0,
            verify_orientation_after: 0.0,
            reduced_chi2: 1.0,
            temperature: None,
            written_by: String::new(),
            rejected: 0,
        }
    }

    #[test]
    fn limits_come_from_the_baseline_only() {
        let mut h: Vec<Row> = (0..4).map(|i| row(&format!("n{i}"), 10.0 + 0.01 * i as f64, 0.1)).collect();
        assert!(limits(&h, "L1", 5, 3.0).is_none(), "baseline not complete");
        h.push(row("n4", 10.0, 0.1));
        let l = limits(&h, "L1", 5, 3.0).unwrap();
        // spread 0.016 < std 0.1: the std rules, inflated by sqrt(1.2)
        assert!((l.combined_sigma - 0.1 * 1.2f64.sqrt()).abs() < 1e-12);
        h.push(row("n5", 99.0, 0.1));
        assert_eq!(limits(&h, "L1", 5, 3.0).unwrap(), l, "later sessions do not move the limits");
        assert!(outside(10.0 + 0.5, &l) && !outside(10.0 + 0.3, &l) && outside(f64::NAN, &l));
    }
}
