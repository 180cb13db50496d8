//! The model selection of `identify = "auto"`: each candidate model's cross-validated
//! score against its number of parameters, the one-standard-error band of the best,
//! and the model taken; beside it, the held-out position error of each candidate.

use super::data::Dataset;
use super::plot::{AFTER, DrawResult, FONT, IDENTIFY, VERIFY, dot, headroom, legend, span, with_zero};
use crate::dataset::fit_json::ModelSelection;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The two panels, or a line saying why there is no curve.
pub fn cv_curve<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let Some(sel) = &d.fit.model_selection else {
        root.draw(&Text::new("identify is not \"auto\": no model was selected", (20, 20), (FONT, 16)))?;
        return Ok(());
    };
    let panels = root.split_evenly((1, 2));
    score_panel(&panels[0], sel)?;
    position_panel(&panels[1], sel)
}

/// x range of the candidate sizes, padded by half a parameter.
fn sizes(sel: &ModelSelection) -> std::ops::Range<f64> {
    let r = span(sel.candidates.iter().map(|c| c.size as f64));
    (r.start - 0.5).min(sel.chosen as f64 - 0.5)..(r.end + 0.5).max(sel.chosen as f64 + 0.5)
}

fn score_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, sel: &ModelSelection) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let pts: Vec<(f64, f64, f64)> = sel
        .candidates
        .iter()
        .filter(|c| c.score.is_finite())
        .map(|c| (c.size as f64, c.score, if c.se_to_best.is_finite() { c.se_to_best } else { 0.0 }))
        .collect();
    // the rule: a candidate qualifies when its score less one paired standard error
    // of its difference to the best reaches the best's score
    let band = sel.candidates.iter().find(|c| c.size == sel.best).map(|b| b.score).filter(|v| v.is_finite());
    let ys = headroom(with_zero(span(pts.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]).chain(band))));
    let xs = sizes(sel);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{}-fold CV score; {} of {} parameters taken", sel.folds, sel.chosen, sel.order.len()),
            (FONT, 18),
        )
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(xs.clone(), ys)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{x:.0}"))
        .x_desc("parameters in the model (pivoted-QR order, frames first)")
        .y_desc("held-out weighted squared residual per residual")
        .label_style((FONT, 13))
        .draw()?;
    chart
        .draw_series(pts.iter().map(|&(x, y, se)| PathElement::new(vec![(x, y - se), (x, y + se)], IDENTIFY.mix(0.5))))?
        .label("one paired standard error of the difference to the best")
        .legend(|(x, y)| PathElement::new(vec![(x + 7, y - 6), (x + 7, y + 6)], IDENTIFY.mix(0.5)));
    chart.draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), IDENTIFY.mix(0.6)))?;
    chart
        .draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 3, IDENTIFY.filled())))?
        .label(format!("{} candidate models", pts.len()))
        .legend(dot(IDENTIFY));
    if let Some(v) = band {
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(xs.start, v), (xs.end, v)], VERIFY.stroke_width(1))))?
            .label(format!("the best score ({} parameters): the smallest model reaching it is taken", sel.best))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], VERIFY.stroke_width(1)));
    }
    if let Some(c) = sel.candidates.iter().find(|c| c.size == sel.chosen).filter(|c| c.score.is_finite()) {
        chart
            .draw_series(std::iter::once(Circle::new((c.size as f64, c.score), 7, VERIFY.stroke_width(2))))?
            .label(format!("taken: {} parameters", c.size))
            .legend(|(x, y)| Circle::new((x + 7, y), 6, VERIFY.stroke_width(2)));
    }
    legend(&mut chart)
}

fn position_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, sel: &ModelSelection) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let pts: Vec<(f64, f64)> =
        sel.candidates.iter().filter(|c| c.position_rms.is_finite()).map(|c| (c.size as f64, c.position_rms)).collect();
    let ys = headroom(with_zero(span(pts.iter().map(|p| p.1))));
    let mut chart = ChartBuilder::on(area)
        .caption("held-out position error of each candidate", (FONT, 18))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(sizes(sel), ys)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{x:.0}"))
        .x_desc("parameters in the model")
        .y_desc("held-out position error RMS, mean over folds (mm)")
        .label_style((FONT, 13))
        .draw()?;
    chart.draw_series(LineSeries::new(pts.iter().copied(), AFTER.mix(0.6)))?;
    chart
        .draw_series(pts.iter().map(|p| Circle::new(*p, 3, AFTER.filled())))?
        .label("candidate models")
        .legend(dot(AFTER));
    if let Some(p) = pts.iter().find(|p| p.0 == sel.chosen as f64) {
        chart
            .draw_series(std::iter::once(Circle::new(*p, 7, VERIFY.stroke_width(2))))?
            .label(format!("taken: {:.3} mm", p.1))
            .legend(|(x, y)| Circle::new((x + 7, y), 6, VERIFY.stroke_width(2)));
    }
    legend(&mut chart)
}
