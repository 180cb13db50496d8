//! The uncertainty figures: the TCP uncertainty map (the corrected model's expanded
//! uncertainty over the workspace, seen from above and from the side, the measured
//! poses marked) and the tolerance's guard band (each verify pose's error with its U
//! against the limit and the acceptance zone it leaves).

use super::data::Dataset;
use super::plot::{DrawResult, FONT, IDENTIFY, VERIFY, headroom, legend, span, with_zero};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Colour of an uncertainty between `lo` and `hi`: blue (small) to red (large).
fn shade(u: f64, lo: f64, hi: f64) -> RGBColor {
    let t = if hi > lo { ((u - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
    RGBColor((40.0 + 200.0 * t) as u8, (90.0 + 60.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8, (220.0 - 190.0 * t) as u8)
}

/// Two views of the map (x-y and x-z), coloured by U, the identify poses marked.
pub fn tcp_map<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    if d.tcp_map.is_empty() {
        root.draw(&Text::new("no TCP uncertainty map in this dataset (fit it again)", (20, 20), (FONT, 16)))?;
        return Ok(());
    }
    // the map's own range (a plot span's padding would misstate it)
    let us = d.tcp_map.iter().map(|p| p.expanded).fold(f64::INFINITY, f64::min)
        ..d.tcp_map.iter().map(|p| p.expanded).fold(f64::NEG_INFINITY, f64::max);
    let panels = root.split_evenly((1, 2));
    for (panel, (a, b)) in panels.iter().zip([(0usize, 1usize), (0, 2)]) {
        let names = ["x", "y", "z"];
        let xs = headroom(span(d.tcp_map.iter().map(|p| p.position[a])));
        let ys = headroom(span(d.tcp_map.iter().map(|p| p.position[b])));
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{}-{} view: U (k = 2) {:.4} to {:.4} mm, blue to red", names[a], names[b], us.start, us.end),
                (FONT, 17),
            )
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(xs, ys)?;
        chart
            .configure_mesh()
            .x_desc(format!("TCP {} (mm, base frame)", names[a]))
            .y_desc(format!("TCP {} (mm, base frame)", names[b]))
            .label_style((FONT, 13))
            .draw()?;
        // small first, so that the largest are on top where the eye looks
        let mut order: Vec<&crate::dataset::uncertainty_json::TcpRow> = d.tcp_map.iter().collect();
        order.sort_by(|p, q| p.expanded.total_cmp(&q.expanded));
        chart
            .draw_series(order.iter().map(|p| {
                Circle::new((p.position[a], p.position[b]), 4, shade(p.expanded, us.start, us.end).mix(0.8).filled())
            }))?
            .label(format!("{} map points, coloured by U", d.tcp_map.len()))
            .legend(|(x, y)| Circle::new((x + 7, y), 4, shade(0.5, 0.0, 1.0).filled()));
        let measured: Vec<(f64, f64)> =
            d.poses.iter().filter(|p| p.set == crate::dataset::Set::Identify).map(|p| (p.y()[a], p.y()[b])).collect();
        chart
            .draw_series(measured.iter().map(|&p| Cross::new(p, 4, BLACK.stroke_width(1))))?
            .label(format!("{} measured identify poses", measured.len()))
            .legend(|(x, y)| Cross::new((x + 7, y), 4, BLACK.stroke_width(1)));
        if let Some(w) = d.tcp_map.iter().reduce(|p, q| if q.expanded > p.expanded { q } else { p }) {
            chart
                .draw_series(std::iter::once(Circle::new((w.position[a], w.position[b]), 9, VERIFY.stroke_width(2))))?
                .label(format!("largest: {:.4} mm", w.expanded))
                .legend(|(x, y)| Circle::new((x + 7, y), 6, VERIFY.stroke_width(2)));
        }
        legend(&mut chart)?;
    }
    Ok(())
}

/// Each verify pose's error with its U (k = 2), the limit, and the acceptance zone
/// (the limit less the pose's U): conformity is proven below it.
pub fn guard_band<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let Some(c) = d.uncertainty.as_ref().and_then(|u| u.conformity.as_ref()) else {
        root.draw(&Text::new("no tolerance set: nothing judged", (20, 20), (FONT, 16)))?;
        return Ok(());
    };
    // a panel per toleranced figure, one above the other
    let panels = root.split_evenly((c.figures.len().max(1), 1));
    for (panel, f) in panels.iter().zip(&c.figures) {
        guard_panel(panel, f)?;
    }
    Ok(())
}

/// One figure's checks (each pose, or each axis for ISO 230-2 A; the figure itself
/// for ISO 9283) against its limit.
fn guard_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    f: &crate::dataset::uncertainty_json::FigureDecision,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (errs, names): (Vec<(f64, f64)>, Vec<String>) = if f.checks.is_empty() {
        (vec![(f.value_mm, f.expanded_mm)], vec![f.pose.clone()])
    } else {
        f.checks.iter().map(|c| ((c.value_mm, c.expanded_mm), c.pose.clone())).unzip()
    };
    let ys = headroom(with_zero(span(errs.iter().flat_map(|e| [e.0 + e.1, e.0 - e.1]).chain([f.limit_mm]))));
    // room above the checks for the legend, which must cover none of them
    let ys = ys.start..ys.end + 0.7 * (ys.end - ys.start);
    let n = errs.len() as f64;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{}: each check with U (k = 2) against the limit {} mm: {}",
                f.figure,
                f.limit_mm,
                f.decision.as_str()
            ),
            (FONT, 18),
        )
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..n - 0.5, ys)?;
    let label = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            names.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .x_desc(if f.checks.is_empty() { "the figure (its pose)" } else { "verify pose (or axis)" })
        .y_desc(match f.figure.as_str() {
            "volumetric" => "position error |e| (mm)",
            "axis" => "largest axis error (mm)",
            _ => "figure (mm)",
        })
        .x_label_formatter(&label)
        .x_labels(names.len().min(20))
        .label_style((FONT, 13))
        .draw()?;
    chart
        .draw_series(errs.iter().enumerate().map(|(i, e)| {
            Rectangle::new(
                [(i as f64 - 0.4, 0.0), (i as f64 + 0.4, (f.limit_mm - e.1).max(0.0))],
                IDENTIFY.mix(0.12).filled(),
            )
        }))?
        .label("acceptance zone: the limit less the check's U")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], IDENTIFY.mix(0.12).filled()));
    // a check proven neither way is drawn in the limit's colour
    let colour = |e: &(f64, f64)| if e.0 + e.1 <= f.limit_mm { IDENTIFY } else { VERIFY };
    chart
        .draw_series(errs.iter().enumerate().map(|(i, e)| {
            PathElement::new(vec![(i as f64, e.0 - e.1), (i as f64, e.0 + e.1)], colour(e).stroke_width(2))
        }))?
        .label("value ± U (red: not inside the limit with its U)")
        .legend(|(x, y)| PathElement::new(vec![(x + 7, y - 6), (x + 7, y + 6)], IDENTIFY.stroke_width(2)));
    chart.draw_series(errs.iter().enumerate().map(|(i, e)| Circle::new((i as f64, e.0), 3, colour(e).filled())))?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(-0.5, f.limit_mm), (n - 0.5, f.limit_mm)],
            BLACK.stroke_width(2),
        )))?
        .label(format!("limit {} mm", f.limit_mm))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.stroke_width(2)));
    legend(&mut chart)
}
