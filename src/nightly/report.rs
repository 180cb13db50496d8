//! The drift report of a nightly machine: the T^2 and MEWMA charts with their limits,
//! the table of alarms with the parameters behind each, and a trend figure per
//! parameter named in an alarm (value per session with its 2 sigma bar, its EWMA
//! line and its shift chart's limits).

use super::history::{self, Judged, Row};
use super::spc::Alarm;
use crate::pipeline::Pipeline;
use crate::report::page::{self, Block};
use crate::report::plot as figures;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Pixel sizes of a parameter's trend and of the T^2 and MEWMA charts.
const SIZE_TREND: (u32, u32) = (1400, 520);
const SIZE_CHART: (u32, u32) = (1400, 420);

/// The time axis of a drift figure: every session at its measured time, in days.
fn time_axis(first: &[&Row]) -> std::collections::HashMap<String, f64> {
    first.iter().map(|r| (r.session.clone(), figures::days(r.time_ms))).collect()
}

/// A chart on `$area` whose x is the sessions' time `$x` (days), with thinned date
/// ticks: readable at one session and at a thousand. (A macro: the y coordinate is
/// linear for a trend and logarithmic for T^2 and the MEWMA.)
macro_rules! time_chart {
    ($area:expr, $caption:expr, $x:expr, $y:expr, $y_desc:expr) => {{
        let x: std::ops::Range<f64> = $x;
        let mut chart = ChartBuilder::on($area)
            .caption($caption, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(x.clone(), $y)?;
        let labels = figures::label_count($area.dim_in_pixel().0.saturating_sub(100), 11, 12);
        chart
            .configure_mesh()
            .x_labels(labels)
            .x_label_formatter(&|v| figures::date_label(*v, &x))
            .x_desc("session (measured, UTC)")
            .y_desc($y_desc)
            .label_style(("sans-serif", 12))
            .draw()?;
        chart
    }};
}

fn trend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, rows: &[&Row], first: &[&Row]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    use figures::Swatch;
    let p = rows.first().map(|r| (r.parameter.clone(), r.unit.clone())).unwrap_or_default();
    let t = time_axis(first);
    let x_of = |s: &str| t.get(s).copied().unwrap_or(f64::NAN);
    let mut rows: Vec<&Row> = rows.to_vec();
    rows.sort_by(|a, b| x_of(&a.session).total_cmp(&x_of(&b.session)));
    let limits: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|r| r.lower.is_finite() && r.upper.is_finite())
        .map(|r| (x_of(&r.session), r.lower, r.upper))
        .collect();
    let mut ys: Vec<f64> =
        rows.iter().flat_map(|r| [r.identified - 2.0 * r.std_total, r.identified + 2.0 * r.std_total]).collect();
    ys.extend(limits.iter().flat_map(|l| [l.1, l.2]));
    let entries = [
        ("identified, +-2 sigma (the charts' std)".to_string(), Swatch::Dot(BLUE)),
        (format!("EWMA (lambda {})", super::spc::LAMBDA), Swatch::Line(GREEN)),
        ("shift chart limits, given the others".to_string(), Swatch::Line(RED)),
        ("named in an alarm".to_string(), Swatch::Ring(RED)),
    ];
    let plot = figures::side_legend(area, 300, &entries)?;
    let xr = figures::time_span(t.values().copied());
    let mut chart = time_chart!(
        &plot,
        format!("{} ({})", p.0, p.1),
        xr,
        figures::span(ys),
        format!("identified {} ({})", p.0, p.1)
    );
    // the shift chart's limits move with the session: they are about the value the
    // other parameters predict of this one (a regression-adjusted chart)
    for k in [1usize, 2] {
        let path: Vec<(f64, f64)> = limits.iter().map(|l| (l.0, if k == 1 { l.1 } else { l.2 })).collect();
        chart.draw_series(std::iter::once(PathElement::new(path, RED.stroke_width(2))))?;
    }
    // the EWMA of the values (lambda of the trend charts), from the first session on
    let mut e = f64::NAN;
    let line: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| {
            e = if e.is_finite() {
                super::spc::LAMBDA * r.identified + (1.0 - super::spc::LAMBDA) * e
            } else {
                r.identified
            };
            (x_of(&r.session), e)
        })
        .collect();
    chart.draw_series(std::iter::once(PathElement::new(line, GREEN.stroke_width(2))))?;
    // the bars' caps shrink with the number of sessions, so that they stay apart
    let cap = (600 / rows.len().max(1)).clamp(1, 8) as u32;
    chart.draw_series(rows.iter().map(|r| {
        ErrorBar::new_vertical(
            x_of(&r.session),
            r.identified - 2.0 * r.std_total,
            r.identified,
            r.identified + 2.0 * r.std_total,
            BLUE.stroke_width(if rows.len() > 200 { 1 } else { 2 }),
            cap,
        )
    }))?;
    chart.draw_series(
        rows.iter()
            .filter(|r| r.flagged)
            .map(|r| Circle::new((x_of(&r.session), r.identified), 9, RED.stroke_width(3))),
    )?;
    Ok(())
}

/// A chart statistic per session (T^2 or MEWMA) with its limit, log scale.
fn chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    first: &[&Row],
    pick: fn(&Row) -> (f64, f64),
    title: &str,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    use figures::Swatch;
    let mut pts: Vec<(f64, f64, f64, bool)> = first
        .iter()
        .filter_map(|r| {
            let (v, l) = pick(r);
            (v.is_finite() && l.is_finite()).then_some((
                figures::days(r.time_ms),
                v.max(1e-3),
                l,
                r.alarm != Judged::Charts(Alarm::None),
            ))
        })
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let top = pts.iter().map(|p| p.1.max(p.2)).fold(1.0f64, f64::max) * 2.0;
    let entries = [
        ("limit".to_string(), Swatch::Line(RED)),
        ("session".to_string(), Swatch::Dot(BLUE)),
        ("out of control".to_string(), Swatch::Ring(RED)),
    ];
    let plot = figures::side_legend(area, 180, &entries)?;
    let xr = figures::time_span(first.iter().map(|r| figures::days(r.time_ms)));
    let mut c = time_chart!(&plot, title, xr, (0.1f64..top).log_scale(), title);
    c.draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.2)), RED.stroke_width(2)))?;
    c.draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), BLUE.stroke_width(1)))?;
    let r = if pts.len() > 200 { 2 } else { 4 };
    c.draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), r, BLUE.filled())))?;
    c.draw_series(pts.iter().filter(|p| p.3 && p.1 > p.2).map(|p| Circle::new((p.0, p.1), 9, RED.stroke_width(3))))?;
    Ok(())
}

/// The table of the sessions that raised an alarm, with the parameters behind each,
/// and the table of every session.
fn alarms_and_sessions(hist: &[Row], first: &[&Row], b: &mut Vec<Block>) {
    let alarms: Vec<&&Row> = first.iter().filter(|r| r.alarm.is_alarm()).collect();
    b.push(Block::Heading(2, "Alarms".into()));
    if alarms.is_empty() {
        b.push(Block::Para("No session is out of control.".into()));
    } else {
        b.push(Block::Table(
            ["session", "alarm", "T2 (limit)", "MEWMA (limit)", "behind it (z, EWMA)", "reference"]
                .map(String::from)
                .to_vec(),
            alarms
                .iter()
                .map(|r| {
                    let named: Vec<String> = hist
                        .iter()
                        .filter(|x| x.session == r.session && x.flagged)
                        .map(|x| format!("{} ({:+.1}, {:+.1})", x.parameter, x.z, x.ewma))
                        .collect();
                    vec![
                        r.session.clone(),
                        r.alarm.as_str().to_string(),
                        format!("{:.1} ({:.1})", r.t2, r.t2_limit),
                        format!("{:.1} ({:.1})", r.mewma, r.mewma_limit),
                        named.join(", "),
                        r.reference.clone(),
                    ]
                })
                .collect(),
        ));
    }
    b.push(Block::Heading(2, "Sessions".into()));
    b.push(Block::Table(
        ["session", "verification position error after (mm)", "reduced chi2", "judged", "named"]
            .map(String::from)
            .to_vec(),
        first
            .iter()
            .map(|r| {
                let fl: Vec<&str> =
                    hist.iter().filter(|x| x.session == r.session && x.flagged).map(|x| x.parameter.as_str()).collect();
                vec![
                    r.session.clone(),
                    format!("{:.4}", r.verify_position_after),
                    format!("{:.3}", r.reduced_chi2),
                    r.alarm.as_str().to_string(),
                    fl.join(", "),
                ]
            })
            .collect(),
    ));
}

/// A drift report folder.
pub const KIND: crate::atomic::Kind =
    crate::atomic::Kind { what: "drift report", owned: &["drift.md", "drift.html", "figures"], proof: &["drift.md"] };

/// Write the drift report of `hist` into `out` (replaced whole).
pub fn write(out: &Path, hist: &[Row], p: &Pipeline) -> anyhow::Result<()> {
    crate::report::register_font()?;
    let sessions = history::sessions(hist);
    let mut params: Vec<&str> = Vec::new();
    for r in hist {
        if !params.contains(&r.parameter.as_str()) {
            params.push(&r.parameter);
        }
    }
    let flagged_params: Vec<&str> =
        params.iter().copied().filter(|q| hist.iter().any(|r| r.parameter == *q && r.flagged)).collect();
    let machine = hist.first().map(|r| r.machine.as_str()).unwrap_or("?");
    // the first row of each session carries its session-wide columns
    let first: Vec<&Row> = sessions.iter().filter_map(|s| hist.iter().find(|r| r.session == *s)).collect();
    let mut b = vec![Block::Heading(1, format!("Drift report: {machine}"))];
    let reference = first.iter().rev().find(|r| !r.reference.is_empty()).map_or("none yet", |r| r.reference.as_str());
    b.push(Block::Para(format!(
        "{} processed. The in-control reference (the latest: {reference}) is the mean and session-to-session covariance of the first {} sessions (outliers among them screened out), shrunk toward the fits' covariance. Each later session is judged by Hotelling T2 and a chart per parameter (a shift), a MEWMA and an EWMA per parameter (a trend), with limits calibrated by simulation for at most one false alarm in {} nights.",
        crate::text::count(sessions.len(), "session", "sessions"),
        p.drift.baseline,
        p.drift.arl0
    )));
    // the sessions since the last judged one are the baseline being gathered (none
    // when the latest session was judged)
    let gathered = first.iter().rev().take_while(|r| !r.reference.contains("..")).count();
    if (1..p.drift.baseline).contains(&gathered) {
        b.push(Block::Para(format!(
            "The baseline is not complete: {gathered} of its {} sessions so far. No session is judged until it is, and the charts below start after it.",
            p.drift.baseline
        )));
    }
    b.push(Block::Figure("t2".into(), "Hotelling T2 per session against its limit".into()));
    b.push(Block::Figure("mewma".into(), "MEWMA per session against its limit".into()));
    alarms_and_sessions(hist, &first, &mut b);
    if !flagged_params.is_empty() {
        b.push(Block::Heading(2, "Trends of the parameters named in alarms".into()));
        for q in &flagged_params {
            b.push(Block::Figure(format!("drift_{q}"), format!("{q} per session, its EWMA and its limits")));
        }
    }
    let blocks = b;
    crate::atomic::replace_dir(out, KIND, |dir| -> anyhow::Result<()> {
        let figs = dir.join("figures");
        std::fs::create_dir_all(&figs)?;
        for q in &flagged_params {
            let rows: Vec<&Row> = hist.iter().filter(|r| r.parameter == *q).collect();
            figures::render(&figs, &format!("drift_{q}"), SIZE_TREND, None, &|a| trend(a, &rows, &first), &|a| {
                trend(a, &rows, &first)
            })?;
        }
        let t2 = |r: &Row| (r.t2, r.t2_limit);
        let mewma = |r: &Row| (r.mewma, r.mewma_limit);
        for (stem, pick, title) in [
            ("t2", t2 as fn(&Row) -> (f64, f64), "Hotelling T2 (shift)"),
            ("mewma", mewma as fn(&Row) -> (f64, f64), "MEWMA (trend)"),
        ] {
            figures::render(&figs, stem, SIZE_CHART, None, &|a| chart(a, &first, pick, title), &|a| {
                chart(a, &first, pick, title)
            })?;
        }
        crate::atomic::write(&dir.join("drift.md"), page::markdown(&blocks).as_bytes())?;
        let svg_of = |stem: &str| std::fs::read_to_string(figs.join(format!("{stem}.svg"))).ok();
        crate::atomic::write(
            &dir.join("drift.html"),
            page::html(&format!("Drift report: {machine}"), &blocks, &svg_of).as_bytes(),
        )?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A history of `n` nightly sessions of two parameters, judged from the fourth on,
    /// with a step in L4 at the last third.
    fn history(n: usize) -> Vec<Row> {
        let start = crate::time::civil_ms(2026, 1, 1, 2, 30, 0).unwrap();
        let mut rows = Vec::new();
        for i in 0..n {
            let step = if i >= 2 * n / 3 && n > 3 { 0.2 } else { 0.0 };
            for (name, unit, nominal, std) in [("L4", "mm", 376.86, 0.03), ("alpha3", "deg", 89.988, 0.02)] {
                let judged = i >= 3;
                let wiggle = 0.5 * std * ((i as f64) * 1.7).sin();
                rows.push(Row {
                    machine: "compound5".into(),
                    session: format!("s{i:05}"),
                    time_ms: start + i as i64 * 86_400_000,
                    parameter: name.into(),
                    unit: unit.into(),
                    identified: nominal + wiggle + if name == "L4" { step } else { 0.0 },
                    std,
                    std_total: std,
                    flagged: name == "L4" && step > 0.0,
                    lower: if judged { nominal - 3.0 * std } else { f64::NAN },
                    upper: if judged { nominal + 3.0 * std } else { f64::NAN },
                    t2: if judged { 2.0 + 40.0 * step } else { f64::NAN },
                    t2_limit: if judged { 25.0 } else { f64::NAN },
                    mewma: if judged { 1.0 + 30.0 * step } else { f64::NAN },
                    mewma_limit: if judged { 15.0 } else { f64::NAN },
                    alarm: if !judged {
                        Judged::Baseline
                    } else if step > 0.0 {
                        Judged::Charts(Alarm::Shift)
                    } else {
                        Judged::Charts(Alarm::None)
                    },
                    ..Row::default()
                });
            }
        }
        rows
    }

    #[test]
    fn drift_figures_stay_readable_from_one_session_to_a_thousand() {
        crate::report::register_font().unwrap();
        for n in [1, 10, 100, 1000] {
            let hist = history(n);
            let sessions = history::sessions(&hist);
            let first: Vec<&Row> = sessions.iter().filter_map(|s| hist.iter().find(|r| r.session == *s)).collect();
            let rows: Vec<&Row> = hist.iter().filter(|r| r.parameter == "L4").collect();
            let t2 = |r: &Row| (r.t2, r.t2_limit);
            let mut problems = crate::report::layout::problems(SIZE_TREND, None, &|a| trend(a, &rows, &first)).unwrap();
            problems
                .extend(crate::report::layout::problems(SIZE_CHART, None, &|a| chart(a, &first, t2, "T2")).unwrap());
            assert!(problems.is_empty(), "{n} sessions:\n{}", problems.join("\n"));
        }
    }
}
