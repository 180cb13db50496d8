//! The drift report of a nightly machine: the T^2 and MEWMA charts with their limits,
//! the table of alarms with the parameters behind each, and a trend figure per
//! parameter named in an alarm (value per session with its 2 sigma bar, its EWMA
//! line and its shift chart's limits).

use super::history::{self, Row};
use crate::pipeline::Pipeline;
use crate::report::page::{self, Block};
use crate::report::plot as figures;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn trend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, rows: &[&Row], sessions: &[&str]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let p = rows.first().map(|r| (r.parameter.clone(), r.unit.clone())).unwrap_or_default();
    let x_of = |s: &str| sessions.iter().position(|t| *t == s).unwrap_or(0) as f64;
    let limits: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|r| r.lower.is_finite() && r.upper.is_finite())
        .map(|r| (x_of(&r.session), r.lower, r.upper))
        .collect();
    let mut ys: Vec<f64> =
        rows.iter().flat_map(|r| [r.identified - 2.0 * r.std_total, r.identified + 2.0 * r.std_total]).collect();
    ys.extend(limits.iter().flat_map(|l| [l.1, l.2]));
    let yr = figures::span(ys);
    let yr = yr.start..yr.end + 0.3 * (yr.end - yr.start);
    let n = sessions.len();
    let names: Vec<String> = sessions.iter().map(|s| s.to_string()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{} ({})", p.0, p.1), ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5).max(0.5), yr)?;
    chart
        .configure_mesh()
        .x_labels(n.max(1))
        .x_label_formatter(&|x| figures::category_label(&names, *x))
        .x_desc("session")
        .y_desc(format!("identified {} ({})", p.0, p.1))
        .label_style(("sans-serif", 12))
        .draw()?;
    // the shift chart's limits move with the session: they are about the value the
    // other parameters predict of this one (a regression-adjusted chart)
    for (k, label) in [(1usize, "shift chart limits, given the other parameters"), (2, "")] {
        let path: Vec<(f64, f64)> = limits.iter().map(|l| (l.0, if k == 1 { l.1 } else { l.2 })).collect();
        if path.is_empty() {
            break;
        }
        let s = chart.draw_series(std::iter::once(PathElement::new(path, RED.stroke_width(2))))?;
        if !label.is_empty() {
            s.label(label).legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED.stroke_width(2)));
        }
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
    chart
        .draw_series(std::iter::once(PathElement::new(line, GREEN.stroke_width(2))))?
        .label(format!("EWMA (lambda {})", super::spc::LAMBDA))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], GREEN.stroke_width(2)));
    chart
        .draw_series(rows.iter().map(|r| {
            let x = x_of(&r.session);
            ErrorBar::new_vertical(
                x,
                r.identified - 2.0 * r.std_total,
                r.identified,
                r.identified + 2.0 * r.std_total,
                BLUE.stroke_width(2),
                8,
            )
        }))?
        .label("identified, +-2 sigma (fit and base frame)")
        .legend(|(x, y)| Circle::new((x, y), 4, BLUE.filled()));
    chart
        .draw_series(
            rows.iter()
                .filter(|r| r.flagged)
                .map(|r| Circle::new((x_of(&r.session), r.identified), 9, RED.stroke_width(3))),
        )?
        .label("named in an alarm")
        .legend(|(x, y)| Circle::new((x, y), 6, RED.stroke_width(2)));
    figures::legend(&mut chart)
}

/// A chart statistic per session (T^2 or MEWMA) with its limit, log scale.
fn chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    first: &[&Row],
    sessions: &[&str],
    pick: fn(&Row) -> (f64, f64),
    title: &str,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let n = sessions.len();
    let names: Vec<String> = sessions.iter().map(|s| s.to_string()).collect();
    let pts: Vec<(f64, f64, f64, bool)> = first
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let (v, l) = pick(r);
            (v.is_finite() && l.is_finite()).then_some((i as f64, v.max(1e-3), l, r.alarm != "none"))
        })
        .collect();
    let top = pts.iter().map(|p| p.1.max(p.2)).fold(1.0f64, f64::max) * 2.0;
    let mut c = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(60)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5).max(0.5), (0.1f64..top).log_scale())?;
    c.configure_mesh()
        .x_labels(n.max(1))
        .x_label_formatter(&|x| figures::category_label(&names, *x))
        .x_desc("session")
        .label_style(("sans-serif", 12))
        .draw()?;
    c.draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.2)), RED.stroke_width(2)))?
        .label("limit")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED.stroke_width(2)));
    c.draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), BLUE.stroke_width(1)))?;
    c.draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 4, BLUE.filled())))?
        .label("session")
        .legend(|(x, y)| Circle::new((x, y), 4, BLUE.filled()));
    c.draw_series(pts.iter().filter(|p| p.3 && p.1 > p.2).map(|p| Circle::new((p.0, p.1), 9, RED.stroke_width(3))))?;
    figures::legend(&mut c)
}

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
        "{} sessions processed. The in-control reference (the latest: {reference}) is the mean and session-to-session covariance of the first {} sessions (outliers among them screened out), shrunk toward the fits' covariance. Each later session is judged by Hotelling T2 and a chart per parameter (a shift), a MEWMA and an EWMA per parameter (a trend), with limits calibrated by simulation for at most one false alarm in {} nights.",
        sessions.len(),
        p.drift.baseline,
        p.drift.arl0
    )));
    b.push(Block::Figure("t2".into(), "Hotelling T2 per session against its limit".into()));
    b.push(Block::Figure("mewma".into(), "MEWMA per session against its limit".into()));
    let alarms: Vec<&&Row> = first.iter().filter(|r| r.alarm == "shift" || r.alarm == "trend").collect();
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
                        r.alarm.clone(),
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
                    r.alarm.clone(),
                    fl.join(", "),
                ]
            })
            .collect(),
    ));
    if !flagged_params.is_empty() {
        b.push(Block::Heading(2, "Trends of the parameters named in alarms".into()));
        for q in &flagged_params {
            b.push(Block::Figure(format!("drift_{q}"), format!("{q} per session, its EWMA and its limits")));
        }
    }
    let blocks = b;
    crate::atomic::replace_dir(out, |dir| -> anyhow::Result<()> {
        let figs = dir.join("figures");
        std::fs::create_dir_all(&figs)?;
        for q in &flagged_params {
            let rows: Vec<&Row> = hist.iter().filter(|r| r.parameter == *q).collect();
            figures::render(&figs, &format!("drift_{q}"), (1200, 520), None, &|a| trend(a, &rows, &sessions), &|a| {
                trend(a, &rows, &sessions)
            })?;
        }
        let t2 = |r: &Row| (r.t2, r.t2_limit);
        let mewma = |r: &Row| (r.mewma, r.mewma_limit);
        for (stem, pick, title) in [
            ("t2", t2 as fn(&Row) -> (f64, f64), "Hotelling T2 (shift)"),
            ("mewma", mewma as fn(&Row) -> (f64, f64), "MEWMA (trend)"),
        ] {
            figures::render(&figs, stem, (1200, 420), None, &|a| chart(a, &first, &sessions, pick, title), &|a| {
                chart(a, &first, &sessions, pick, title)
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
