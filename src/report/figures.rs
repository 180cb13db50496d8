//! The report's figures, each drawn once for any plotters backend and written as PNG
//! and SVG. Text uses the DejaVu Sans font embedded in the binary.

use super::data::Dataset;
use super::plot::{AFTER, BEFORE, DrawResult, FONT, IDENTIFY, VERIFY, dot, headroom, legend, span, with_zero};
use plotters::coord::Shift;
use plotters::prelude::*;

const COMPONENTS: [&str; 6] = ["x", "y", "z", "i", "j", "k"];

/// A figure: its file stem, title, pixel size and which drawing.
pub struct Figure {
    pub stem: &'static str,
    pub title: &'static str,
    pub size: (u32, u32),
    pub kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Poses,
    IdentResiduals,
    VerifyComponents,
    VerifyNorms,
    Parameters,
    Correlation,
    Bootstrap,
    CrossValidation,
    BaseFrame,
    Studentized,
    QQ,
    ModelSelection,
    TcpMap,
    GuardBand,
}

impl Figure {
    /// The figure's pixel size for `d`: taller where it has more panels.
    pub fn size_for(&self, d: &Dataset) -> (u32, u32) {
        match self.kind {
            Kind::Parameters if super::parameter_figures::parameter_groups(d).len() > 2 => (self.size.0, 1100),
            Kind::Bootstrap => (self.size.0, (280 * d.params.len().div_ceil(4) as u32).max(self.size.1)),
            _ => self.size,
        }
    }
}

/// The figures every report draws; [`of`] adds the model selection's for a fit with
/// `identify = "auto"`.
pub fn all() -> Vec<Figure> {
    use Kind::*;
    let f = |stem, title, size, kind| Figure { stem, title, size, kind };
    vec![
        f("poses", "Pose distribution (identify and verify) with tool axes", (1500, 520), Poses),
        f("identification_residuals", "Identification residuals, identified model", (1200, 700), IdentResiduals),
        f(
            "verification_components",
            "Verification errors per component, before and after",
            (1500, 800),
            VerifyComponents,
        ),
        f(
            "verification_norms",
            "Verification position and orientation errors, before and after",
            (1200, 520),
            VerifyNorms,
        ),
        f(
            "parameters",
            "Parameter deviations from nominal, 2 sigma and bootstrap 95 % interval",
            (1300, 620),
            Parameters,
        ),
        f("correlation", "Parameter correlation (|rho| > 0.9 marked)", (900, 820), Correlation),
        f("bootstrap", "Bootstrap distributions with the covariance normal", (1500, 1100), Bootstrap),
        f(
            "cross_validation",
            "Cross-validation: held-out error per fold against the in-sample residual",
            (1200, 520),
            CrossValidation,
        ),
        f(
            "base_frame",
            "Base frame: each axis line's straightness, or the registration of a fitted frame",
            (1200, 520),
            BaseFrame,
        ),
        f(
            "studentized",
            "Gross errors: each pose's studentized statistic against the rejection threshold",
            (1300, 560),
            Studentized,
        ),
        f("qq", "Normal Q-Q plot of the studentized component residuals", (900, 760), QQ),
    ]
}

/// The figures of `d`'s report.
pub fn of(d: &Dataset) -> Vec<Figure> {
    let mut figs = all();
    if d.fit.model_selection.is_some() {
        figs.push(model_selection());
    }
    if !d.tcp_map.is_empty() {
        let f = |stem, title, size, kind| Figure { stem, title, size, kind };
        figs.push(f(
            "tcp_uncertainty",
            "TCP uncertainty map: the corrected model's U (k = 2) over the workspace",
            (1500, 640),
            Kind::TcpMap,
        ));
        if d.uncertainty.as_ref().is_some_and(|u| u.conformity.is_some()) {
            figs.push(f(
                "guard_band",
                "Tolerance (ISO 14253-1): each verify pose's error and U against the limit",
                (1300, 560),
                Kind::GuardBand,
            ));
        }
    }
    figs
}

/// The CV curve of `identify = "auto"`.
pub fn model_selection() -> Figure {
    Figure {
        stem: "model_selection",
        title: "Model selection: cross-validated error against the number of parameters",
        size: (1400, 560),
        kind: Kind::ModelSelection,
    }
}

/// Draw figure `kind` on any backend.
pub fn draw<DB: DrawingBackend>(kind: Kind, area: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    match kind {
        Kind::Poses => poses(area, d),
        Kind::IdentResiduals => ident_residuals(area, d),
        Kind::VerifyComponents => verify_components(area, d),
        Kind::VerifyNorms => verify_norms(area, d),
        Kind::Parameters => super::parameter_figures::parameters(area, d),
        Kind::Correlation => super::parameter_figures::correlation(area, d),
        Kind::Bootstrap => super::parameter_figures::bootstrap(area, d),
        Kind::CrossValidation => cross_validation(area, d),
        Kind::BaseFrame => base_frame(area, d),
        Kind::Studentized => super::diagnostic_figures::studentized(area, d),
        Kind::QQ => super::diagnostic_figures::qq(area, d),
        Kind::ModelSelection => super::selection_figure::cv_curve(area, d),
        Kind::TcpMap => super::uncertainty_figures::tcp_map(area, d),
        Kind::GuardBand => super::uncertainty_figures::guard_band(area, d),
    }
}

fn poses<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let panels = root.split_evenly((1, 3));
    let axes = [(0, 1, "XY"), (0, 2, "XZ"), (1, 2, "YZ")];
    let names = ["x", "y", "z"];
    let all: Vec<[f64; 6]> = d.poses.iter().map(|p| p.y()).collect();
    let y: Vec<&[f64; 6]> = all.iter().collect();
    // arrows a tenth of the largest extent long
    let ext = (0..3).map(|k| {
        let r = span(y.iter().map(|y| y[k]));
        r.end - r.start
    });
    let len = 0.1 * ext.fold(0.0, f64::max);
    for (area, &(a, b, title)) in panels.iter().zip(&axes) {
        let xs = span(y.iter().flat_map(|y| [y[a], y[a] + len * y[3 + a]]));
        let ys = headroom(span(y.iter().flat_map(|y| [y[b], y[b] + len * y[3 + b]])));
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{title} projection"), (FONT, 20))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(xs, ys)?;
        chart
            .configure_mesh()
            .x_desc(format!("{} (mm, base frame)", names[a]))
            .y_desc(format!("{} (mm)", names[b]))
            .label_style((FONT, 13))
            .draw()?;
        for (set, color, label) in [(false, IDENTIFY, "identify"), (true, VERIFY, "verify")] {
            let sel: Vec<&[f64; 6]> = d
                .poses
                .iter()
                .zip(&all)
                .filter(|(p, _)| (p.set == crate::dataset::Set::Verify) == set)
                .map(|(_, y)| y)
                .collect();
            let k = super::plot::stride(sel.len());
            let sel_shown: Vec<&&[f64; 6]> = sel.iter().step_by(k).collect();
            chart.draw_series(sel_shown.iter().map(|y| {
                PathElement::new(vec![(y[a], y[b]), (y[a] + len * y[3 + a], y[b] + len * y[3 + b])], color.mix(0.6))
            }))?;
            chart
                .draw_series(sel_shown.iter().map(|y| Circle::new((y[a], y[b]), 3, color.filled())))?
                .label(format!("{label} ({}){}", sel.len(), super::plot::thinned_note(sel.len())))
                .legend(dot(color));
        }
        legend(&mut chart)?;
    }
    Ok(())
}

/// Per-pose values of several series on one chart, pose index on x.
pub(super) fn index_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    series: &[(&str, RGBColor, Vec<f64>)],
    lines: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let n = series.iter().map(|s| s.2.len()).max().unwrap_or(0);
    let ys = headroom(with_zero(span(series.iter().flat_map(|s| s.2.iter().copied()))));
    // a table of positions measures no orientation: its rows are NaN, not drawn
    let measured = series.iter().any(|s| s.2.iter().any(|v| v.is_finite()));
    let caption = if measured || n == 0 { caption.to_string() } else { format!("{caption}: not measured") };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5).max(0.5), ys)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{x:.0}"))
        .x_desc("pose (index in the set)")
        .y_desc(y_desc)
        .label_style((FONT, 13))
        .draw()?;
    chart.draw_series(std::iter::once(PathElement::new(vec![(-0.5, 0.0), (n as f64 - 0.5, 0.0)], BLACK.mix(0.4))))?;
    for (label, color, v) in series {
        let k = super::plot::stride(v.len());
        let shown = || v.iter().enumerate().step_by(k).map(|(i, y)| (i as f64, *y)).filter(|p| p.1.is_finite());
        if lines {
            chart.draw_series(LineSeries::new(shown(), color.mix(0.5)))?;
        }
        chart
            .draw_series(shown().map(|p| Circle::new(p, 3, color.filled())))?
            .label(format!("{label}{}", super::plot::thinned_note(v.len())))
            .legend(dot(*color));
    }
    legend(&mut chart)?;
    Ok(())
}

const TAB3: [RGBColor; 3] = [RGBColor(31, 119, 180), RGBColor(44, 160, 44), RGBColor(214, 39, 40)];

fn ident_residuals<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let ident: Vec<&[f64; 6]> = d.residuals.iter().filter(|r| !r.verify).map(|r| &r.after).collect();
    let panels = root.split_evenly((2, 1));
    for (p, (k0, unit)) in panels.iter().zip([(0, "mm"), (3, "rad")]) {
        let series: Vec<(&str, RGBColor, Vec<f64>)> =
            (0..3).map(|k| (COMPONENTS[k0 + k], TAB3[k], ident.iter().map(|a| a[k0 + k]).collect())).collect();
        let caption =
            if k0 == 0 { "position residual, measured - model" } else { "tool-axis residual, measured - model" };
        index_chart(p, caption, &format!("residual ({unit})"), &series, false)?;
    }
    Ok(())
}

/// Before (nominal) and after (identified) per verify pose, on one chart.
fn before_after<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    before: Vec<f64>,
    after: Vec<f64>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    index_chart(
        area,
        caption,
        y_desc,
        &[("before (nominal)", BEFORE, before), ("after (identified)", AFTER, after)],
        true,
    )
}

fn verify_components<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let verify: Vec<&crate::dataset::fit_tables::ResidualRow> = d.residuals.iter().filter(|r| r.verify).collect();
    let before: Vec<[f64; 6]> = verify.iter().map(|r| r.before).collect();
    let after: Vec<[f64; 6]> = verify.iter().map(|r| r.after).collect();
    let sel = |v: &Vec<[f64; 6]>, k: usize| -> Vec<f64> { v.iter().map(|e| e[k]).collect() };
    for (k, p) in root.split_evenly((2, 3)).iter().enumerate() {
        let unit = if k < 3 { "mm" } else { "rad" };
        before_after(
            p,
            &format!("d{} (verify poses)", COMPONENTS[k]),
            &format!("error ({unit})"),
            sel(&before, k),
            sel(&after, k),
        )?;
    }
    Ok(())
}

fn verify_norms<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let verify: Vec<&crate::dataset::fit_tables::ResidualRow> = d.residuals.iter().filter(|r| r.verify).collect();
    let norm = |after: bool, k0: usize| -> Vec<f64> {
        verify
            .iter()
            .map(|r| if after { r.after } else { r.before })
            .map(|e| (e[k0].powi(2) + e[k0 + 1].powi(2) + e[k0 + 2].powi(2)).sqrt())
            .collect()
    };
    let panels = root.split_evenly((1, 2));
    for (p, (k0, what, unit)) in panels.iter().zip([(0, "position error", "mm"), (3, "orientation error", "rad")]) {
        before_after(p, what, &format!("{what} ({unit})"), norm(false, k0), norm(true, k0))?;
    }
    Ok(())
}

fn cross_validation<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let in_sample = &d.fit.in_sample;
    let panels = root.split_evenly((1, 2));
    for (area, (what, unit, key)) in
        panels.iter().zip([("position error", "mm", "position_mean"), ("orientation error", "rad", "orientation_mean")])
    {
        let v: Vec<f64> = d
            .folds
            .iter()
            .map(|f| if key == "position_mean" { f.test_position_mean } else { f.test_orientation_mean })
            .collect();
        let base = if key == "position_mean" { in_sample.position_mean } else { in_sample.orientation_mean };
        let n = v.len();
        let ys = headroom(with_zero(span(v.iter().copied().chain([base]))));
        let mut chart = ChartBuilder::on(area)
            .caption(format!("mean {what}"), (FONT, 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5).max(0.5), ys)?;
        chart
            .configure_mesh()
            .x_labels(n.max(1))
            .x_label_formatter(&|x| {
                if (x - x.round()).abs() < 0.01 { format!("{}", x.round() as i64 + 1) } else { String::new() }
            })
            .x_desc("fold")
            .y_desc(format!("mean {what} ({unit})"))
            .label_style((FONT, 13))
            .draw()?;
        chart
            .draw_series(v.iter().enumerate().map(|(i, y)| {
                Rectangle::new([(i as f64 - 0.3, 0.0), (i as f64 + 0.3, *y)], IDENTIFY.mix(0.7).filled())
            }))?
            .label("held out (fold fitted on the others)")
            .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 12, y + 4)], IDENTIFY.mix(0.7).filled()));
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(-0.5, base), (n as f64 - 0.5, base)],
                VERIFY.stroke_width(2),
            )))?
            .label("in sample (full fit, identify poses)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 12, y)], VERIFY.stroke_width(2)));
        for (i, f) in d.folds.iter().enumerate().filter(|(_, f)| !f.converged) {
            chart.draw_series(std::iter::once(Text::new(
                format!("not converged: {}", f.termination),
                (i as f64 - 0.3, ys_mid(&v)),
                (FONT, 12),
            )))?;
        }
        legend(&mut chart)?;
    }
    Ok(())
}

fn ys_mid(v: &[f64]) -> f64 {
    let r = span(v.iter().copied());
    0.5 * (r.start + r.end)
}

/// A frame identified with the model has no lines: what the fit started from is the
/// nominal model registered onto the poses (Kabsch), and its error per pose is the
/// nominal model's own ("before" in the residuals).
fn registration<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let err: Vec<f64> =
        d.residuals.iter().filter(|r| !r.verify).map(|r| crate::dataset::fit_tables::norms(&r.before).0).collect();
    let rms = (err.iter().map(|e| e * e).sum::<f64>() / err.len().max(1) as f64).sqrt();
    index_chart(
        root,
        &format!(
            "frame fit: the nominal model registered onto the identify poses, rms {rms:.4} mm (then identified with the model)"
        ),
        "position error of the registered nominal (mm)",
        &[("identify poses", IDENTIFY, err)],
        false,
    )
}

fn base_frame<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Dataset) -> DrawResult
where
    DB::ErrorType: 'static,
{
    if d.frame.construction == crate::dataset::frame_json::Construction::Fit || d.frame.lines.is_empty() {
        return registration(root, d);
    }
    let lines = &d.frame.lines;
    let n = lines.len().max(1);
    for (area, line) in root.split_evenly((1, n)).iter().zip(lines) {
        let axis = line.axis.as_str();
        let dev: Vec<(f64, f64)> =
            line.deviations.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
        let xs = span(dev.iter().map(|p| p.0));
        let ys = headroom(with_zero(span(dev.iter().map(|p| p.1))));
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("line {axis}: rms {:.4} mm, max {:.4} mm", line.straightness_rms_mm, line.straightness_max_mm),
                (FONT, 18),
            )
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(xs, ys)?;
        chart
            .configure_mesh()
            .x_desc(format!("{axis} axis position (mm)"))
            .y_desc("distance from the fitted line (mm)")
            .label_style((FONT, 13))
            .draw()?;
        chart.draw_series(LineSeries::new(dev.iter().copied(), IDENTIFY.mix(0.5)))?;
        chart
            .draw_series(dev.iter().map(|p| Circle::new(*p, 4, IDENTIFY.filled())))?
            .label(format!("{} points of {axis}", dev.len()))
            .legend(dot(IDENTIFY));
        legend(&mut chart)?;
    }
    Ok(())
}
