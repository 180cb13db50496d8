//! `meta report`: a calibration's figures (PNG and SVG) and one page (`report.md`,
//! `report.html`) from a processed dataset folder.

pub mod data;
pub mod diagnostic_figures;
pub mod figures;
pub mod iso_table;
pub mod layout;
pub mod page;
pub mod parameter_figures;
pub mod plan_report;
pub mod plot;
pub mod selection_figure;
pub mod standards_section;
pub mod uncertainty_figures;
pub mod uncertainty_section;
pub mod verify_figure;

#[cfg(test)]
mod layout_tests;

use crate::fit::verify::change;
use data::Dataset;
use page::Block;
use plotters::prelude::FontStyle;
use std::path::Path;

/// DejaVu Sans (license in `assets/fonts`), so that no system font is needed.
pub static FONT_TTF: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Register the embedded font with plotters (once per process).
pub fn register_font() -> anyhow::Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        [FontStyle::Normal, FontStyle::Bold, FontStyle::Italic]
            .iter()
            .all(|s| plotters::style::register_font("sans-serif", *s, FONT_TTF).is_ok())
    });
    if ok { Ok(()) } else { Err(anyhow::anyhow!("the embedded font could not be loaded")) }
}

fn num(v: f64, digits: usize) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e6) {
        format!("{v:.*e}", digits.saturating_sub(1))
    } else {
        format!("{v:.digits$}")
    }
}

/// What a metrologist must not miss in this calibration: the fit's warnings (one
/// set, computed by the fit) and the ingest's rejects.
pub fn warnings(d: &Dataset) -> Vec<String> {
    let mut w = d.fit.warnings.clone();
    if !d.rejects.is_empty() {
        w.push(format!("{} inputs were rejected (listed below): check that they are not a pattern", d.rejects.len()));
    }
    w
}

/// What the parameters table's `std` is: the covariance std, scaled where the reduced
/// chi2 says the sigmas do not describe the scatter.
fn std_note(d: &Dataset) -> String {
    let scale = d.params.iter().find(|p| p.std > 0.0).map_or(1.0, |p| p.std_reported / p.std);
    let what = if (scale - 1.0).abs() > 1e-9 {
        format!(
            "std is the fit's covariance std (the paper's) scaled by sqrt(reduced chi2) = {}: the reduced chi2 is far from 1, so the sigmas do not describe the scatter of the poses, and the unscaled std (params.parquet, `std`) would understate the uncertainty by that factor.",
            num(scale, 3)
        )
    } else {
        "std is the fit's covariance std (the paper's; the reduced chi2 is near 1, so the sigmas describe the scatter)."
            .to_string()
    };
    format!(
        "{what} The std from the frame is what the base frame's own uncertainty (its line fits) adds, which the covariance cannot see: a new session scatters by both combined. The bootstrap resamples the poses with the frame fixed, so it checks the first only."
    )
}

pub fn blocks(d: &Dataset) -> Vec<Block> {
    let fit = &d.fit;
    let mut b = vec![Block::Heading(1, format!("Calibration report: {}", d.name))];
    b.push(Block::Para(format!(
        "Machine {}, {} identify and {} verify poses, {} rejected. Written by meta {} from the outputs of meta ingest and meta fit.",
        d.machine.name,
        fit.poses_identify,
        fit.poses_verify,
        d.rejects.len(),
        crate::version::VERSION
    )));
    b.push(Block::List(summary(d)));
    let w = warnings(d);
    b.push(Block::Heading(2, "Warnings".into()));
    if w.is_empty() {
        b.push(Block::Para(
            "None: chi2, cross-validation, correlations, bootstrap and pose placement are as expected.".into(),
        ));
    } else {
        b.push(Block::List(w));
    }
    parameters(d, &mut b);
    if let Some(v) = &fit.verification {
        b.push(Block::Heading(2, "Verification (Table 4)".into()));
        b.push(table4(v));
    }
    gross_errors(d, &mut b);
    frame_and_identifiability(d, &mut b);
    model_selection(d, &mut b);
    uncertainty_section::section(d, &mut b);
    standards_section::section(d, &mut b);
    iso_table::section(d, &mut b);
    folds_and_rejects(d, &mut b);
    b.push(Block::Heading(2, "Figures".into()));
    for fig in figures::of(d) {
        b.push(Block::Figure(fig.stem.into(), fig.title.into()));
    }
    b.push(Block::Para(format!("Written by meta {}.", crate::version::long())));
    b
}

/// The report's first lines: the verification, the identification, the
/// cross-validation, in a sentence each.
fn summary(d: &Dataset) -> Vec<String> {
    let fit = &d.fit;
    let mut summary = Vec::new();
    if let Some(v) = &fit.verification {
        let (pb, pa) = (v.before.position_mean, v.after.position_mean);
        let (ob, oa) = (v.before.orientation_mean, v.after.orientation_mean);
        let fitted = crate::identify::axis_measured(&fit.settings.sigma);
        summary.push(format!(
            "Verification position error {} -> {} mm ({}), {}.",
            num(pb, 4),
            num(pa, 4),
            change(pb, pa),
            crate::fit::verify::orientation_clause(fitted, ob, oa, |v| num(v, 4)),
        ));
    } else {
        summary.push("No verify poses: the result is not verified on unseen points.".into());
    }
    summary.push(format!(
        "Identification ({}): {} after {} iterations, reduced chi2 {}.",
        if fit.settings.loss == crate::identify::robust::Loss::None {
            "weighted least squares".to_string()
        } else {
            format!("robust {} loss by IRLS, sandwich covariance", fit.settings.loss.as_str())
        },
        fit.termination_note,
        fit.iterations,
        num(fit.reduced_chi2, 3)
    ));
    if let Some(cv) = &fit.cv {
        summary.push(format!(
            "Cross-validation ({} folds): held-out position error {} +- {} mm against {} mm in sample ({:.2}x).",
            cv.folds,
            num(cv.position_mean, 4),
            num(cv.position_spread, 4),
            num(cv.in_sample_position_mean, 4),
            cv.position_ratio
        ));
    }
    summary.extend(uncertainty_section::summary(d));
    summary.extend(standards_section::summary(d));
    summary
}

/// Table 3: each parameter with its std, from the frame and the bootstrap.
fn parameters(d: &Dataset, b: &mut Vec<Block>) {
    let machine = &d.machine;
    b.push(Block::Heading(2, "Parameters (Table 3)".into()));
    b.push(Block::Table(
        [
            "parameter",
            "unit",
            "nominal",
            "identified",
            "std",
            "std/value %",
            "std from the frame",
            "bootstrap 2.5 %",
            "bootstrap 97.5 %",
            "boot/cov std",
        ]
        .map(String::from)
        .to_vec(),
        d.params
            .iter()
            .map(|p| {
                vec![
                    p.name.clone(),
                    p.unit.clone(),
                    num(p.nominal, 4),
                    num(p.identified, 4),
                    num(p.std_reported, 5),
                    num(p.std_pct, 3),
                    num(p.std_frame, 5),
                    num(p.ci_low, 4),
                    num(p.ci_high, 4),
                    num(p.boot_std_ratio, 2),
                ]
            })
            .collect(),
    ));
    b.push(Block::Para(std_note(d)));
    let fixed: Vec<&str> =
        machine.params.iter().filter(|p| !d.params.iter().any(|q| q.name == p.name)).map(|p| p.name.as_str()).collect();
    if !fixed.is_empty() {
        b.push(Block::Para(format!("Held at nominal (not identified): {}.", fixed.join(", "))));
    }
}

/// The paper's Table 4: each error before and after.
fn table4(v: &crate::dataset::fit_json::Verification) -> Block {
    Block::Table(
        ["error", "unit", "before", "after", "reduction %"].map(String::from).to_vec(),
        v.table4
            .iter()
            .map(|r| vec![r.error.clone(), r.unit.clone(), num(r.before, 4), num(r.after, 4), num(r.reduction_pct, 1)])
            .collect(),
    )
}

/// The search for gross errors: its threshold, what it rejected, the verify poses it
/// flagged (and Table 4 without them).
fn gross_errors(d: &Dataset, b: &mut Vec<Block>) {
    let fit = &d.fit;
    b.push(Block::Heading(2, "Gross errors".into()));
    let rj = &fit.rejection;
    let mut items = vec![if !rj.enabled {
        "The search for gross errors was off (--no-reject): every pose is in the fit.".to_string()
    } else {
        format!(
            "Each pose's externally studentized statistic against the threshold {} (a family-wise error of {} over the poses, Bonferroni; figure below): {} of {} identify poses rejected.",
            num(rj.threshold, 3),
            rj.alpha,
            rj.rejected.len(),
            fit.poses_identify + rj.rejected.len()
        )
    }];
    for r in &rj.rejected {
        items.push(format!("Pose {} rejected: studentized {:.1} > {:.1}.", r.pose, r.studentized, r.threshold));
    }
    if let (Some(before), Some(after)) = (&fit.verification_before_rejection, &fit.verification) {
        items.push(format!(
            "Verification position error with the rejected poses in the fit {} mm, without them {} mm.",
            num(before.after.position_mean, 4),
            num(after.after.position_mean, 4)
        ));
    }
    if !rj.flagged_verify.is_empty() {
        items.push(format!(
            "Verify poses far from the identified model (studentized above {}): {}. Table 4 without them follows; nothing is dropped from the one above.",
            num(rj.verify_threshold, 3),
            rj.flagged_verify.join(", ")
        ));
    }
    b.push(Block::List(items));
    if let Some(v) = &fit.verification_unflagged {
        b.push(table4(v));
    }
}

/// The base frame's construction and lines, and the Jacobian's condition.
fn frame_and_identifiability(d: &Dataset, b: &mut Vec<Block>) {
    let (fit, frame) = (&d.fit, &d.frame);
    b.push(Block::Heading(2, "Base frame".into()));
    let mut items = vec![
        format!("Construction: {} ({}).", frame.construction.as_str(), frame.construction_note),
        format!("X-Y squareness: {} deg.", num(frame.squareness_deg, 4)),
    ];
    for l in &frame.lines {
        items.push(format!(
            "Line {}: {} points, straightness rms {} mm, max {} mm.",
            l.axis,
            l.points,
            num(l.straightness_rms_mm, 4),
            num(l.straightness_max_mm, 4)
        ));
    }
    b.push(Block::List(items));

    b.push(Block::Heading(2, "Identifiability".into()));
    let sv = &fit.identifiability.singular_values;
    b.push(Block::Para(format!(
        "Condition number of the weighted Jacobian: {} (singular values {} .. {}); undetermined directions: {}.",
        num(fit.identifiability.condition_number, 1),
        num(sv.last().copied().unwrap_or(f64::NAN), 3),
        num(sv.first().copied().unwrap_or(f64::NAN), 3),
        fit.identifiability.undetermined
    )));
}

/// What `identify = "auto"` chose, and what it held and why.
fn model_selection(d: &Dataset, b: &mut Vec<Block>) {
    let Some(sel) = &d.fit.model_selection else { return };
    b.push(Block::Heading(2, "Model selection".into()));
    let score = |size: usize| sel.candidates.iter().find(|c| c.size == size);
    let rms = |size: usize| score(size).map_or(f64::NAN, |c| c.position_rms);
    b.push(Block::Para(format!(
        "identify = \"auto\": {} candidate models, nested along the pivoted-QR order of the parameters (the frames first), each scored by {}-fold cross-validation on the identify poses. The best predicts with {} parameters (held-out position RMS {} mm); the smallest within one paired standard error of it has {} (held-out {} mm) and is the one fitted.",
        sel.candidates.len(),
        sel.folds,
        sel.best,
        num(rms(sel.best), 4),
        sel.chosen,
        num(rms(sel.chosen), 4)
    )));
    let mut rows: Vec<Vec<String>> = sel
        .held_structural
        .iter()
        .map(|n| vec![n.clone(), "the poses cannot separate it from the parameters before it (structural)".into()])
        .collect();
    rows.extend(sel.held_by_prediction.iter().map(|n| {
        vec![n.clone(), "adding it does not predict the held-out poses better than one standard error".into()]
    }));
    if rows.is_empty() {
        b.push(Block::Para("Nothing was held: every parameter is in the model.".into()));
    } else {
        b.push(Block::Table(["held at its nominal", "why"].map(String::from).to_vec(), rows));
    }
}

/// The cross-validation's folds and the rejected points (the first 50).
fn folds_and_rejects(d: &Dataset, b: &mut Vec<Block>) {
    if !d.folds.is_empty() {
        b.push(Block::Heading(2, "Cross-validation".into()));
        b.push(Block::Table(
            ["fold", "termination", "held-out position mean (mm)", "held-out orientation mean (rad)"]
                .map(String::from)
                .to_vec(),
            d.folds
                .iter()
                .map(|f| {
                    vec![
                        (f.fold + 1).to_string(),
                        f.termination.clone(),
                        num(f.test_position_mean, 4),
                        num(f.test_orientation_mean, 4),
                    ]
                })
                .collect(),
        ));
    }

    b.push(Block::Heading(2, "Rejected".into()));
    if d.rejects.is_empty() {
        b.push(Block::Para("Nothing was rejected.".into()));
    } else {
        let shown = 50;
        b.push(Block::Table(
            ["source", "line", "name", "reason"].map(String::from).to_vec(),
            d.rejects
                .iter()
                .take(shown)
                .map(|r| {
                    vec![
                        r.source.clone(),
                        r.line.map(|l| l.to_string()).unwrap_or_default(),
                        r.name.clone(),
                        r.reason.clone(),
                    ]
                })
                .collect(),
        ));
        if d.rejects.len() > shown {
            b.push(Block::Para(format!("... and {} more in {}.", d.rejects.len() - shown, crate::dataset::REJECTS)));
        }
    }
}

/// Draw every figure into `dir/figures` (PNG and SVG).
pub fn draw_figures(dir: &Path, d: &Dataset) -> anyhow::Result<()> {
    register_font()?;
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs)?;
    for fig in figures::of(d) {
        plot::render(&figs, fig.stem, fig.size_for(d), Some(fig.title), &|a| figures::draw(fig.kind, a, d), &|a| {
            figures::draw(fig.kind, a, d)
        })?;
    }
    Ok(())
}

/// A report in memory: the page as Markdown and as HTML (the figures inline), and each
/// figure's SVG by its stem.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub markdown: String,
    pub html: String,
    pub figures: Vec<(String, String)>,
    /// What a metrologist must not miss.
    pub warnings: Vec<String>,
}

/// The report of `d`, drawn in memory (SVG only).
pub fn render(d: &Dataset) -> anyhow::Result<Rendered> {
    register_font()?;
    let blocks = blocks(d);
    let mut figures = Vec::new();
    for fig in figures::of(d) {
        let svg = plot::svg(fig.size_for(d), Some(fig.title), &|a| figures::draw(fig.kind, a, d))?;
        figures.push((fig.stem.to_string(), svg));
    }
    let svg_of = |stem: &str| figures.iter().find(|(s, _)| s == stem).map(|(_, v)| v.clone());
    let html = page::html(&format!("Calibration report: {}", d.name), &blocks, &svg_of);
    Ok(Rendered { markdown: page::markdown(&blocks), html, figures, warnings: warnings(d) })
}

/// A report folder: its page, its HTML and its figures are meta's.
pub const KIND: crate::atomic::Kind =
    crate::atomic::Kind { what: "report", owned: &["report.md", "report.html", "figures"], proof: &["report.md"] };

/// Write the whole report into `out` (replaced whole: a report is never half old).
pub fn write(out: &Path, d: &Dataset) -> anyhow::Result<Vec<String>> {
    crate::atomic::replace_dir(out, KIND, |dir| fill(dir, d))?;
    Ok(warnings(d))
}

/// Write the report's files into the (new, empty) folder `dir`.
pub fn fill(dir: &Path, d: &Dataset) -> anyhow::Result<()> {
    let blocks = blocks(d);
    draw_figures(dir, d)?;
    crate::atomic::write(&dir.join("report.md"), page::markdown(&blocks).as_bytes())?;
    let svg_of = |stem: &str| std::fs::read_to_string(dir.join("figures").join(format!("{stem}.svg"))).ok();
    let title = format!("Calibration report: {}", d.name);
    crate::atomic::write(&dir.join("report.html"), page::html(&title, &blocks, &svg_of).as_bytes())?;
    Ok(())
}

/// The report stage: the report of the fitted dataset `dataset` into `out`; returns
/// its warnings and the number of figures drawn. `explicit` is a machine given on the command line, which must be the
/// dataset's own.
pub fn report_dataset(
    dataset: &Path,
    out: &Path,
    explicit: Option<&crate::machine::Machine>,
    progress: &dyn crate::progress::Progress,
) -> anyhow::Result<(Vec<String>, usize)> {
    progress.stage(&format!("report {}", out.display()));
    crate::atomic::check_apart(&[("report folder", out), ("dataset", dataset)])?;
    let d = data::load(dataset, explicit)?;
    let warnings = write(out, &d).map_err(|e| e.context(format!("writing the report to {}", out.display())))?;
    Ok((warnings, figures::of(&d).len()))
}
