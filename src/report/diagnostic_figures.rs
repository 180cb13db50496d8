//! The figures of the gross-error search: each pose's studentized statistic against
//! the rejection threshold, and the normal Q-Q plot of the studentized component
//! residuals of the poses in the fit.

use super::data::Dataset;
use super::plot::{DrawResult, FONT, IDENTIFY, VERIFY, dot, headroom, legend, span, with_zero};
use plotters::coord::Shift;
use plotters::prelude::*;

const REJECTED: RGBColor = RGBColor(0, 0, 0);

/// sqrt of the externally studentized pose statistic per pose, with the thresholds.
pub fn studentized<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let r = &d.residuals;
    let thr = d.fit.rejection.threshold;
    let vthr = d.fit.rejection.verify_threshold;
    let n = r.len();
    let ys = headroom(with_zero(span(r.iter().map(|p| p.studentized).chain([thr, vthr]))));
    let mut chart = ChartBuilder::on(root)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5).max(0.5), ys)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{x:.0}"))
        .x_desc("pose (index in poses.parquet)")
        .y_desc("studentized pose statistic (sqrt, externally)")
        .label_style((FONT, 13))
        .draw()?;
    for (v, label, color) in
        [(thr, "rejection threshold (identify)", IDENTIFY), (vthr, "flag threshold (verify)", VERIFY)]
    {
        if v.is_finite() {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(-0.5, v), (n as f64 - 0.5, v)],
                    color.stroke_width(2),
                )))?
                .label(format!("{label}: {v:.2}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], color.stroke_width(2)));
        }
    }
    type Pick = Box<dyn Fn(&crate::dataset::fit_tables::ResidualRow) -> bool>;
    let groups: [(&str, RGBColor, Pick); 3] = [
        ("identify, in the fit", IDENTIFY, Box::new(|p| p.in_fit)),
        ("verify", VERIFY, Box::new(|p| p.verify)),
        ("rejected as a gross error", REJECTED, Box::new(|p| p.rejected)),
    ];
    for (label, color, pick) in groups {
        let pts: Vec<(f64, f64)> = r
            .iter()
            .enumerate()
            .filter(|(_, p)| pick(p) && p.studentized.is_finite())
            .map(|(i, p)| (i as f64, p.studentized))
            .collect();
        // every k-th of a large session, but every pose over the threshold
        let k = super::plot::stride(pts.len());
        let shown = pts.iter().enumerate().filter(|(i, p)| i % k == 0 || p.1 > thr.min(vthr)).map(|(_, p)| *p);
        chart
            .draw_series(shown.map(|p| Circle::new(p, 4, color.filled())))?
            .label(format!("{label} ({}){}", pts.len(), super::plot::thinned_note(pts.len())))
            .legend(dot(color));
    }
    legend(&mut chart)?;
    Ok(())
}

/// Normal quantile of rank i of n (Blom's plotting position).
fn normal_quantile(i: usize, n: usize) -> f64 {
    let p = (i as f64 + 1.0 - 0.375) / (n as f64 + 0.25);
    crate::stats::normal_isf(1.0 - p)
}

/// The studentized component residuals of the poses in the fit against the normal.
pub fn qq<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut z: Vec<f64> =
        d.residuals.iter().filter(|p| p.in_fit).flat_map(|p| p.t[..5].to_vec()).filter(|v| v.is_finite()).collect();
    z.sort_by(f64::total_cmp);
    let n = z.len();
    let pts: Vec<(f64, f64)> = z.iter().enumerate().map(|(i, v)| (normal_quantile(i, n), *v)).collect();
    let xs = span(pts.iter().map(|p| p.0));
    let ys = headroom(span(pts.iter().map(|p| p.1).chain([xs.start, xs.end])));
    let mut chart = ChartBuilder::on(root)
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(xs.clone(), ys)?;
    chart
        .configure_mesh()
        .x_desc("standard normal quantile")
        .y_desc("studentized component residual (x y z, axis across itself)")
        .label_style((FONT, 13))
        .draw()?;
    chart
        .draw_series(std::iter::once(PathElement::new(vec![(xs.start, xs.start), (xs.end, xs.end)], BLACK.mix(0.6))))?
        .label("normal")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.mix(0.6)));
    chart
        // every k-th quantile of a large session, and both tails whole
        .draw_series({
            let (k, n) = (super::plot::stride(pts.len()), pts.len());
            pts.iter()
                .enumerate()
                .filter(move |(i, _)| i % k == 0 || *i < 50 || *i + 50 >= n)
                .map(|(_, p)| Circle::new(*p, 2, IDENTIFY.filled()))
        })?
        .label(format!("{n} components of the poses in the fit"))
        .legend(dot(IDENTIFY));
    legend(&mut chart)?;
    Ok(())
}
