//! The figures of the identified parameters: deviations with their intervals, the
//! correlation heat map, the bootstrap histograms.

use super::data::Dataset;
use super::plot::{
    AFTER, BOOT, DrawResult, FONT, category_label, dot, draw_turned_names, headroom, legend, names_fit, span,
    turned_names_height, with_zero,
};
use crate::dataset::fit_tables::ParamRow;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The panels of the parameters figure: the chain's parameters by unit, and apart
/// from them those of `frame` links (a base registered in tracker coordinates sits
/// metres from nominal and would flatten every D-H deviation beside it).
pub fn parameter_groups(d: &Dataset) -> Vec<(String, Vec<&ParamRow>)> {
    let frames = d.machine.frame_parameters();
    let is_frame = |p: &ParamRow| d.machine.param_index(&p.name).is_some_and(|i| frames.contains(&i));
    let mut out = Vec::new();
    for (frame, what) in [(false, "chain"), (true, "base and tool frames")] {
        for unit in ["deg", "mm"] {
            let ps: Vec<&ParamRow> = d.params.iter().filter(|p| p.unit == unit && is_frame(p) == frame).collect();
            if !ps.is_empty() {
                out.push((format!("{what}, {unit}"), ps));
            }
        }
    }
    out
}

pub fn parameters<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let groups = parameter_groups(d);
    let rows = if groups.len() > 2 { 2 } else { 1 };
    let panels = root.split_evenly((rows, groups.len().div_ceil(rows).max(1)));
    for (area, (what, ps)) in panels.iter().zip(&groups) {
        parameter_panel(area, what, ps)?;
    }
    Ok(())
}

fn parameter_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, what: &str, ps: &[&ParamRow]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let unit = ps.first().map_or("", |p| p.unit.as_str());
    let dev = |p: &ParamRow| p.identified - p.nominal;
    let ys = headroom(with_zero(span(ps.iter().flat_map(|p| {
        [dev(p) - 2.0 * p.std_reported, dev(p) + 2.0 * p.std_reported, p.ci_low - p.nominal, p.ci_high - p.nominal]
    }))));
    let names: Vec<String> = ps.iter().map(|p| p.name.clone()).collect();
    let font = 13;
    let fit = names_fit(&names, area.dim_in_pixel().0.saturating_sub(100), font);
    let mut chart = ChartBuilder::on(area)
        .caption(format!("parameters: {what}"), (FONT, 18))
        .margin(10)
        .x_label_area_size(if fit { 45 } else { turned_names_height(&names, font) })
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(ps.len() as f64 - 0.5).max(0.5), ys.clone())?;
    let label = |x: &f64| category_label(&names, *x);
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(format!("identified - nominal ({unit})")).label_style((FONT, font));
    if fit {
        mesh.x_labels(ps.len().max(1)).x_label_formatter(&label).x_desc("parameter");
    } else {
        mesh.x_labels(0);
    }
    mesh.draw()?;
    if !fit {
        draw_turned_names(area, &chart, &names, ys.start, font)?;
    }
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(-0.5, 0.0), (ps.len() as f64 - 0.5, 0.0)],
        BLACK.mix(0.4),
    )))?;
    chart
        .draw_series(ps.iter().enumerate().map(|(i, p)| {
            ErrorBar::new_vertical(
                i as f64 - 0.12,
                dev(p) - 2.0 * p.std_reported,
                dev(p),
                dev(p) + 2.0 * p.std_reported,
                AFTER.stroke_width(2),
                8,
            )
        }))?
        .label("identified, +-2 sigma (the report's std)")
        .legend(dot(AFTER));
    let boot: Vec<(usize, &&ParamRow)> = ps.iter().enumerate().filter(|(_, p)| p.ci_low.is_finite()).collect();
    chart
        .draw_series(boot.iter().map(|(i, p)| {
            ErrorBar::new_vertical(
                *i as f64 + 0.12,
                p.ci_low - p.nominal,
                p.boot_mean - p.nominal,
                p.ci_high - p.nominal,
                BOOT.stroke_width(2),
                8,
            )
        }))?
        .label("bootstrap mean, 2.5..97.5 %")
        .legend(dot(BOOT));
    legend(&mut chart)?;
    Ok(())
}

/// Blue (-1) through white (0) to red (+1).
fn diverging(v: f64) -> RGBColor {
    let t = v.clamp(-1.0, 1.0);
    let mix = |a: f64, b: f64, s: f64| (a + (b - a) * s).round() as u8;
    if t < 0.0 {
        RGBColor(mix(255.0, 33.0, -t), mix(255.0, 102.0, -t), mix(255.0, 172.0, -t))
    } else {
        RGBColor(mix(255.0, 178.0, t), mix(255.0, 24.0, t), mix(255.0, 43.0, t))
    }
}

pub fn correlation<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let m = d.params.len();
    let names: Vec<String> = d.params.iter().map(|p| p.name.clone()).collect();
    let (main, key) = root.split_horizontally(root.dim_in_pixel().0 - 110);
    let fmt = |x: &f64| category_label(&names, x - 0.5);
    let mut chart = ChartBuilder::on(&main)
        .caption("correlation of the identified parameters", (FONT, 18))
        .margin(10)
        .x_label_area_size(60)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..m as f64, m as f64..0.0)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(2 * m + 1)
        .y_labels(2 * m + 1)
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .label_style((FONT, 12))
        .draw()?;
    for (r, row) in d.correlation.iter().enumerate().take(m) {
        for c in 0..m {
            let v = row.get(c).copied().unwrap_or(f64::NAN);
            let (x, y) = (c as f64, r as f64);
            chart.draw_series(std::iter::once(Rectangle::new([(x, y), (x + 1.0, y + 1.0)], diverging(v).filled())))?;
            if r != c && v.abs() > crate::fit::thresholds::CORRELATION_LIMIT {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.06, y + 0.06), (x + 0.94, y + 0.94)],
                    BLACK.stroke_width(2),
                )))?;
                chart.draw_series(std::iter::once(Text::new(format!("{v:.2}"), (x + 0.12, y + 0.35), (FONT, 11))))?;
            }
        }
    }
    // colour key
    let mut k = ChartBuilder::on(&key)
        .margin(10)
        .margin_top(40)
        .y_label_area_size(40)
        .caption("rho", (FONT, 16))
        .build_cartesian_2d(0.0..1.0, -1.0..1.0)?;
    k.configure_mesh().disable_mesh().disable_x_axis().y_labels(5).label_style((FONT, 12)).draw()?;
    k.draw_series((0..100).map(|i| {
        let v = -1.0 + i as f64 * 0.02;
        Rectangle::new([(0.0, v), (1.0, v + 0.02)], diverging(v + 0.01).filled())
    }))?;
    Ok(())
}

pub fn bootstrap<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let m = d.params.len();
    let cols = 4;
    let rows = m.div_ceil(cols).max(1);
    for (p, (area, vals)) in d.params.iter().zip(root.split_evenly((rows, cols)).iter().zip(&d.bootstrap)) {
        let xs = span(
            vals.iter().copied().chain([p.identified - 4.0 * p.std_reported, p.identified + 4.0 * p.std_reported]),
        );
        let bins = 30;
        let w = (xs.end - xs.start) / bins as f64;
        let mut counts = vec![0usize; bins];
        for v in vals {
            let b = (((v - xs.start) / w).floor() as isize).clamp(0, bins as isize - 1) as usize;
            counts[b] += 1;
        }
        // the covariance normal, scaled to counts per bin
        let normal = |x: f64| {
            vals.len() as f64 * w * (-0.5 * ((x - p.identified) / p.std_reported).powi(2)).exp()
                / (p.std_reported * (2.0 * std::f64::consts::PI).sqrt())
        };
        let peak = counts.iter().copied().max().unwrap_or(0) as f64;
        let top = peak.max(normal(p.identified)).max(1.0) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{} ({}), ratio {:.2}", p.name, p.unit, p.boot_std_ratio), (FONT, 14))
            .margin(6)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(xs.clone(), 0.0..top)?;
        chart.configure_mesh().x_labels(4).y_labels(4).y_desc("replicates").label_style((FONT, 10)).draw()?;
        chart
            .draw_series(counts.iter().enumerate().map(|(b, &c)| {
                let x0 = xs.start + b as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, c as f64)], BOOT.mix(0.6).filled())
            }))?
            .label("bootstrap")
            .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 12, y + 4)], BOOT.mix(0.6).filled()));
        chart
            .draw_series(LineSeries::new(
                (0..=200).map(|i| xs.start + i as f64 * (xs.end - xs.start) / 200.0).map(|x| (x, normal(x))),
                AFTER.stroke_width(2),
            ))?
            .label("covariance normal")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 12, y)], AFTER.stroke_width(2)));
        if p.name == d.params[0].name {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .label_font((FONT, 11))
                .draw()?;
        }
    }
    Ok(())
}
