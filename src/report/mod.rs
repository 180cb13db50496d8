//! `meta report`: a calibration's figures (PNG and SVG) and one page (`report.md`,
//! `report.html`) from a processed dataset folder.

pub mod data;
pub mod drift;
pub mod figures;
pub mod page;
pub mod parameter_figures;

use crate::machine::Machine;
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

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// What a metrologist must not miss in this calibration.
pub fn warnings(d: &Dataset, machine: &Machine) -> Vec<String> {
    let mut w = Vec::new();
    let fit = &d.fit;
    let red = f(&fit["reduced_chi2"]);
    if !(0.5..=2.0).contains(&red) {
        w.push(format!(
            "reduced chi2 is {red:.3}, far from 1: the sigmas do not describe the measurement noise (or the model misses an error); the stds below are scaled by a wrong factor"
        ));
    }
    if fit["converged"] == serde_json::Value::Bool(false) {
        w.push(format!("the identification did not converge: {}", fit["termination_note"].as_str().unwrap_or("?")));
    }
    if let Some(cv) = fit.get("cv").filter(|c| !c.is_null()) {
        let ratio = f(&cv["position_ratio"]).max(f(&cv["orientation_ratio"]));
        if cv["overfitting"] == serde_json::Value::Bool(true) {
            w.push(format!("cross-validation error is {ratio:.2}x the in-sample residual: the model overfits; fix some parameters or measure more poses"));
        }
    }
    let m = d.params.len();
    for r in 0..m {
        for c in r + 1..m {
            let rho = d.correlation[r].get(c).copied().unwrap_or(0.0);
            if rho.abs() > 0.9 {
                w.push(format!(
                    "{} and {} are correlated (rho = {rho:.3}): their values trade off; only their combination is well determined",
                    d.params[r].name, d.params[c].name
                ));
            }
        }
    }
    for p in &d.params {
        if p.ratio.is_finite() && !(0.67..=1.5).contains(&p.ratio) {
            w.push(format!(
                "{}: bootstrap std is {:.2}x the covariance std: the linearised uncertainty is not reliable for it",
                p.name, p.ratio
            ));
        }
    }
    // poses within 1 % of an axis' range end
    let mut near = Vec::new();
    for (pose, q) in d.poses.iter().map(|p| (&p.pose, &p.obs.q)) {
        for (j, v) in machine.joints.iter().zip(q) {
            let (lo, hi) = j.range;
            let margin = 0.01 * (hi - lo);
            if hi > lo && (v - lo < margin || hi - v < margin) {
                near.push(format!("{pose} ({} = {v})", j.name));
                break;
            }
        }
    }
    if !near.is_empty() {
        let shown: Vec<&str> = near.iter().take(8).map(String::as_str).collect();
        w.push(format!(
            "{} poses are within 1 % of an axis' range end, where the axes may behave differently: {}{}",
            near.len(),
            shown.join(", "),
            if near.len() > 8 { ", ..." } else { "" }
        ));
    }
    if !d.rejects.is_empty() {
        w.push(format!("{} inputs were rejected (listed below): check that they are not a pattern", d.rejects.len()));
    }
    w
}

pub fn blocks(d: &Dataset, machine: &Machine) -> Vec<Block> {
    let fit = &d.fit;
    let frame = &d.frame;
    let mut b = vec![Block::Heading(1, format!("Calibration report: {}", d.name))];
    b.push(Block::Para(format!(
        "Machine {}, {} identify and {} verify poses, {} rejected. Written by meta {} from the outputs of meta ingest and meta fit.",
        machine.name,
        fit["poses_identify"],
        fit["poses_verify"],
        d.rejects.len(),
        env!("CARGO_PKG_VERSION")
    )));
    let mut summary = Vec::new();
    if let Some(v) = fit.get("verification").filter(|v| !v.is_null()) {
        let (pb, pa) = (f(&v["before"]["position_mean"]), f(&v["after"]["position_mean"]));
        let (ob, oa) = (f(&v["before"]["orientation_mean"]), f(&v["after"]["orientation_mean"]));
        summary.push(format!(
            "Verification position error {} -> {} mm ({:.1} % less), orientation error {} -> {} rad ({:.1} % less).",
            num(pb, 4),
            num(pa, 4),
            (pb - pa) / pb * 100.0,
            num(ob, 4),
            num(oa, 4),
            (ob - oa) / ob * 100.0
        ));
    } else {
        summary.push("No verify poses: the result is not verified on unseen points.".into());
    }
    summary.push(format!(
        "Identification: {} after {} iterations, reduced chi2 {}.",
        fit["termination_note"].as_str().unwrap_or("?"),
        fit["iterations"],
        num(f(&fit["reduced_chi2"]), 3)
    ));
    if let Some(cv) = fit.get("cv").filter(|c| !c.is_null()) {
        summary.push(format!(
            "Cross-validation ({} folds): held-out position error {} +- {} mm against {} mm in sample ({:.2}x).",
            cv["folds"],
            num(f(&cv["position_mean"]), 4),
            num(f(&cv["position_spread"]), 4),
            num(f(&cv["in_sample_position_mean"]), 4),
            f(&cv["position_ratio"])
        ));
    }
    b.push(Block::List(summary));

    let w = warnings(d, machine);
    b.push(Block::Heading(2, "Warnings".into()));
    if w.is_empty() {
        b.push(Block::Para(
            "None: chi2, cross-validation, correlations, bootstrap and pose placement are as expected.".into(),
        ));
    } else {
        b.push(Block::List(w));
    }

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
                    num(p.std, 5),
                    num(p.std_pct, 3),
                    num(p.std_frame, 5),
                    num(p.ci_low, 4),
                    num(p.ci_high, 4),
                    num(p.ratio, 2),
                ]
            })
            .collect(),
    ));
    b.push(Block::Para(
        "std is the fit's covariance std (the paper's). The std from the frame is what the base frame's own uncertainty (its line fits) adds, which the covariance cannot see: a new session scatters by both combined. The bootstrap resamples the poses with the frame fixed, so it checks the first only.".into(),
    ));
    let fixed: Vec<&str> =
        machine.params.iter().filter(|p| !d.params.iter().any(|q| q.name == p.name)).map(|p| p.name.as_str()).collect();
    if !fixed.is_empty() {
        b.push(Block::Para(format!("Held at nominal (not identified): {}.", fixed.join(", "))));
    }

    if let Some(v) = fit.get("verification").filter(|v| !v.is_null()) {
        b.push(Block::Heading(2, "Verification (Table 4)".into()));
        let rows = v["table4"].as_array().cloned().unwrap_or_default();
        b.push(Block::Table(
            ["error", "unit", "before", "after", "reduction %"].map(String::from).to_vec(),
            rows.iter()
                .map(|r| {
                    vec![
                        r["error"].as_str().unwrap_or("").to_string(),
                        r["unit"].as_str().unwrap_or("").to_string(),
                        num(f(&r["before"]), 4),
                        num(f(&r["after"]), 4),
                        num(f(&r["reduction_pct"]), 1),
                    ]
                })
                .collect(),
        ));
    }

    b.push(Block::Heading(2, "Base frame".into()));
    let mut items = vec![
        format!(
            "Construction: {} ({}).",
            frame["construction"].as_str().unwrap_or("?"),
            frame["construction_note"].as_str().unwrap_or("")
        ),
        format!("X-Y squareness: {} deg.", num(f(&frame["squareness_deg"]), 4)),
    ];
    for l in frame["lines"].as_array().cloned().unwrap_or_default() {
        items.push(format!(
            "Line {}: {} points, straightness rms {} mm, max {} mm.",
            l["axis"].as_str().unwrap_or("?"),
            l["points"],
            num(f(&l["straightness_rms_mm"]), 4),
            num(f(&l["straightness_max_mm"]), 4)
        ));
    }
    b.push(Block::List(items));

    b.push(Block::Heading(2, "Identifiability".into()));
    let sv: Vec<f64> =
        fit["identifiability"]["singular_values"].as_array().map(|a| a.iter().map(f).collect()).unwrap_or_default();
    b.push(Block::Para(format!(
        "Condition number of the weighted Jacobian: {} (singular values {} .. {}); undetermined directions: {}.",
        num(f(&fit["identifiability"]["condition_number"]), 1),
        num(sv.last().copied().unwrap_or(f64::NAN), 3),
        num(sv.first().copied().unwrap_or(f64::NAN), 3),
        fit["identifiability"]["undetermined"]
    )));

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
                        num(f.position_mean, 4),
                        num(f.orientation_mean, 4),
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
            b.push(Block::Para(format!("... and {} more in rejects.parquet.", d.rejects.len() - shown)));
        }
    }

    b.push(Block::Heading(2, "Figures".into()));
    for fig in figures::all() {
        b.push(Block::Figure(fig.stem.into(), fig.title.into()));
    }
    b
}

/// Draw every figure into `dir/figures` (PNG and SVG).
pub fn draw_figures(dir: &Path, d: &Dataset) -> anyhow::Result<()> {
    register_font()?;
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs)?;
    for fig in figures::all() {
        figures::render(&figs, fig.stem, fig.size, Some(fig.title), &|a| figures::draw(fig.kind, a, d), &|a| {
            figures::draw(fig.kind, a, d)
        })?;
    }
    Ok(())
}

/// Write the whole report into `out` (replaced whole: a report is never half old).
pub fn write(out: &Path, d: &Dataset, machine: &Machine) -> anyhow::Result<Vec<String>> {
    let blocks = blocks(d, machine);
    crate::atomic::replace_dir(out, |dir| -> anyhow::Result<()> {
        draw_figures(dir, d)?;
        crate::atomic::write(&dir.join("report.md"), page::markdown(&blocks).as_bytes())?;
        let svg_of = |stem: &str| std::fs::read_to_string(dir.join("figures").join(format!("{stem}.svg"))).ok();
        let title = format!("Calibration report: {}", d.name);
        crate::atomic::write(&dir.join("report.html"), page::html(&title, &blocks, &svg_of).as_bytes())?;
        Ok(())
    })?;
    Ok(warnings(d, machine))
}
