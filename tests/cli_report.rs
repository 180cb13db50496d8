//! `meta report` as users meet it: every figure in both formats, readable, and the
//! page's figures checked against the simulated truth.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

const FIGURES: [&str; 12] = [
    "poses",
    "identification_residuals",
    "verification_components",
    "verification_norms",
    "parameters",
    "correlation",
    "bootstrap",
    "cross_validation",
    "base_frame",
    "studentized",
    "qq",
    "tcp_uncertainty",
];

/// Simulate, ingest, fit and report a small session of seed 5; returns the report folder.
fn pipeline(root: &Path) -> PathBuf {
    let raw = root.join("raw/s5");
    let processed = root.join("processed/s5");
    let report = root.join("reports/s5");
    meta()
        .args([
            "simulate",
            "--truth",
            "pipelines/table3-truth.toml",
            "--identify",
            "60",
            "--verify",
            "12",
            "--seed",
            "5",
            "--out",
        ])
        .arg(&raw)
        .assert()
        .success();
    meta().arg("ingest").arg(&raw).arg("--out").arg(&processed).assert().success();
    meta().args(["fit", "--bootstrap", "60", "--folds", "3", "--seed", "1"]).arg(&processed).assert().success();
    meta()
        .arg("report")
        .arg(&processed)
        .arg("--out")
        .arg(&report)
        .assert()
        .success()
        .stdout(predicate::str::contains("report.md").and(predicate::str::contains("12 figures as PNG and SVG")));
    report
}

#[test]
fn every_figure_exists_in_both_formats_and_is_not_blank() {
    let dir = tempfile::tempdir().unwrap();
    let report = pipeline(dir.path());
    for f in FIGURES {
        let png = report.join("figures").join(format!("{f}.png"));
        let img = image::open(&png).unwrap_or_else(|e| panic!("{f}.png does not decode: {e}")).to_rgb8();
        let dark = img.pixels().filter(|p| p.0.iter().map(|&c| c as u32).sum::<u32>() < 600).count();
        let share = dark as f64 / (img.width() * img.height()) as f64;
        assert!(share > 0.01, "{f}.png is nearly blank ({share:.4} of pixels drawn)");
        let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(colours.len() > 8, "{f}.png has only {} colours", colours.len());
        let svg = std::fs::read_to_string(report.join("figures").join(format!("{f}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("<text"), "{f}.svg has no text elements");
    }
    // the text is real text, words a reader searches for
    let svg = std::fs::read_to_string(report.join("figures/verification_norms.svg")).unwrap();
    assert!(svg.contains("position error (mm)") && svg.contains("before (nominal)"));
    let html = std::fs::read_to_string(report.join("report.html")).unwrap();
    assert_eq!(html.matches("<svg").count(), FIGURES.len(), "every SVG inline");
    assert!(!html.contains("<?xml"));
}

/// The rows of the Markdown table under `heading` in `md`, as cells.
fn table(md: &str, heading: &str) -> Vec<Vec<String>> {
    let at = md.find(heading).unwrap_or_else(|| panic!("no `{heading}` in the report"));
    md[at..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

#[test]
fn the_report_page_states_the_fit_against_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let report = pipeline(dir.path());
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    for f in FIGURES {
        assert!(md.contains(&format!("figures/{f}.svg")), "{f} not linked");
    }
    // the sections in the order a reader needs them
    let order =
        ["# Calibration report: s5", "## Warnings", "## Parameters", "## Verification (Table 4)", "## Gross errors"];
    let at: Vec<usize> = order.iter().map(|h| md.find(h).unwrap_or_else(|| panic!("no {h}"))).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "sections out of order: {order:?}");
    // every identified parameter within 4 of its std of the simulated truth: the fit's
    // and the base frame's combined, which a session scatters by
    let truth: toml::Table = toml::from_str(&std::fs::read_to_string("pipelines/table3-truth.toml").unwrap()).unwrap();
    let rows = table(&md, "## Parameters");
    assert_eq!(rows.len(), 16, "the 16 identified parameters");
    for r in &rows {
        let (name, identified) = (&r[0], r[3].parse::<f64>().unwrap());
        let std = r[4].parse::<f64>().unwrap().hypot(r[6].parse::<f64>().unwrap());
        let t = truth["parameters"][name.as_str()].as_float().unwrap();
        assert!((identified - t).abs() < 4.0 * std, "{name}: identified {identified}, truth {t}, std {std}");
    }
    // Table 4: the position error falls to the noise floor of the simulated tracker
    let t4 = table(&md, "## Verification (Table 4)");
    let row = |name: &str| t4.iter().find(|r| r[0] == name).unwrap_or_else(|| panic!("no row {name}")).clone();
    let pos = row("position error mean");
    let (before, after) = (pos[2].parse::<f64>().unwrap(), pos[3].parse::<f64>().unwrap());
    assert!(before > 0.12 && after < 0.12 && after < 0.7 * before, "{before} -> {after}");
    assert!(md.contains("Written by meta ") && md.contains(meta::version::COMMIT));
}

#[test]
fn a_dataset_without_a_fit_is_a_data_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    meta().args(["ingest", "data/raw/demo", "--out"]).arg(&out).assert().success();
    meta()
        .arg("report")
        .arg(&out)
        .arg("--out")
        .arg(dir.path().join("r"))
        .assert()
        .code(3)
        .stderr(predicate::str::contains("fit.json").and(predicate::str::contains("meta fit")));
    assert!(!dir.path().join("r").exists(), "nothing written");
}
