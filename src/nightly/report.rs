//! The drift report of a nightly machine: a trend figure per flagged parameter (value
//! per session with its 2 sigma bar and the control limits), an overview of every
//! parameter in units of its combined sigma, and the table of flags.

use super::drift;
use super::history::{self, Row};
use crate::pipeline::Pipeline;
use crate::report::page::{self, Block};
use crate::report::plot as figures;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn trend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[&Row],
    sessions: &[&str],
    l: Option<drift::Limits>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let p = rows.first().map(|r| (r.parameter.clone(), r.unit.clone())).unwrap_or_default();
    let x_of = |s: &str| sessions.iter().position(|t| *t == s).unwrap_or(0) as f64;
    let mut ys: Vec<f64> =
        rows.iter().flat_map(|r| [r.identified - 2.0 * r.std_total, r.identified + 2.0 * r.std_total]).collect();
    if let Some(l) = l {
        ys.extend([l.lower, l.upper]);
    }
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
    if let Some(l) = l {
        for (v, label) in [(l.upper, "control limits (baseline mean +- 3 combined sigma)"), (l.lower, "")] {
            let s = chart.draw_series(std::iter::once(PathElement::new(
                vec![(-0.5, v), (n as f64 - 0.5, v)],
                RED.stroke_width(2),
            )))?;
            if !label.is_empty() {
                s.label(label).legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED.stroke_width(2)));
            }
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(-0.5, l.mean), (n as f64 - 0.5, l.mean)],
                BLACK.mix(0.5),
            )))?
            .label("baseline mean")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.mix(0.5)));
    }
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
        .label("flagged")
        .legend(|(x, y)| Circle::new((x, y), 6, RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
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
    let mut b = vec![Block::Heading(1, format!("Drift report: {machine}"))];
    b.push(Block::Para(format!(
        "{} sessions processed. Control limits: the first {} sessions' mean +- {} combined sigma (the larger of their session-to-session spread and their own std, times sqrt(1 + 1/N)).",
        sessions.len(),
        p.drift.baseline,
        p.drift.limit_sigmas
    )));
    let flags: Vec<&Row> = hist.iter().filter(|r| r.flagged).collect();
    b.push(Block::Heading(2, "Flags".into()));
    if flags.is_empty() {
        b.push(Block::Para("No parameter has left its control limits.".into()));
    } else {
        b.push(Block::Table(
            ["session", "parameter", "identified", "std", "lower limit", "upper limit"].map(String::from).to_vec(),
            flags
                .iter()
                .map(|r| {
                    vec![
                        r.session.clone(),
                        format!("{} ({})", r.parameter, r.unit),
                        format!("{:.5}", r.identified),
                        format!("{:.5}", r.std),
                        format!("{:.5}", r.lower),
                        format!("{:.5}", r.upper),
                    ]
                })
                .collect(),
        ));
    }
    b.push(Block::Heading(2, "Sessions".into()));
    b.push(Block::Table(
        ["session", "verification position error after (mm)", "reduced chi2", "flagged"].map(String::from).to_vec(),
        sessions
            .iter()
            .map(|s| {
                let rows: Vec<&Row> = hist.iter().filter(|r| r.session == *s).collect();
                let first = rows[0];
                let fl: Vec<&str> = rows.iter().filter(|r| r.flagged).map(|r| r.parameter.as_str()).collect();
                vec![
                    s.to_string(),
                    format!("{:.4}", first.verify_position_after),
                    format!("{:.3}", first.reduced_chi2),
                    fl.join(", "),
                ]
            })
            .collect(),
    ));
    if !flagged_params.is_empty() {
        b.push(Block::Heading(2, "Trends of the flagged parameters".into()));
        for q in &flagged_params {
            b.push(Block::Figure(format!("drift_{q}"), format!("{q} per session with its control limits")));
        }
    }
    let blocks = b;
    crate::atomic::replace_dir(out, |dir| -> anyhow::Result<()> {
        let figs = dir.join("figures");
        std::fs::create_dir_all(&figs)?;
        for q in &flagged_params {
            let rows: Vec<&Row> = hist.iter().filter(|r| r.parameter == *q).collect();
            let l = drift::limits(hist, q, p.drift.baseline, p.drift.limit_sigmas);
            figures::render(
                &figs,
                &format!("drift_{q}"),
                (1200, 520),
                None,
                &|a| trend(a, &rows, &sessions, l),
                &|a| trend(a, &rows, &sessions, l),
            )?;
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
