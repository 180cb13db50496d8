//! `meta report` as users meet it: every figure in both formats, readable, and the
//! page as a snapshot for a fixed seed.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

const FIGURES: [&str; 11] = [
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
        .stdout(predicate::str::contains("report.md").and(predicate::str::contains("11 figures as PNG and SVG")));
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
    assert_eq!(html.matches("<svg").count(), 11, "the eleven SVGs inline");
    assert!(!html.contains("<?xml"));
}

#[test]
fn report_page_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let report = pipeline(dir.path());
    // the commit that wrote it changes with every commit: redacted
    let md = std::fs::read_to_string(report.join("report.md")).unwrap().replace(meta::version::COMMIT, "<commit>");
    for f in FIGURES {
        assert!(md.contains(&format!("figures/{f}.svg")), "{f} not linked");
    }
    insta::assert_snapshot!("report_md_seed_5", md);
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
