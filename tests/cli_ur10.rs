//! The real UR10 (Series B of the ipa-robot-accuracy data set, data/raw/ur10-ipa-b):
//! ingested from its table of poses, fitted with the base frame identified with the
//! model, the committed figures reproduced (README, "A real robot").

use assert_cmd::Command;
use predicates::prelude::*;

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn fit(machine: &str) -> String {
    fit_in(&tempfile::tempdir().unwrap(), machine, &[])
}

fn fit_in(dir: &tempfile::TempDir, machine: &str, flags: &[&str]) -> String {
    let out = dir.path().join("ur10");
    meta()
        .args(["ingest", "data/raw/ur10-ipa-b", "--machine", machine, "--out"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("1495 poses (1002 identify, 493 verify), 0 rejected; frame fit"));
    let done = meta().arg("fit").arg(&out).args(["--folds", "0", "--bootstrap", "0"]).args(flags).assert().success();
    String::from_utf8_lossy(&done.get_output().stdout).into_owned()
}

/// The independent fit on the same split (tests/reference/ur10_split_reference.py).
fn reference(key: &str) -> f64 {
    let text = std::fs::read_to_string("tests/reference/ur10_reference.json").unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v[key].as_f64().unwrap_or_else(|| panic!("{key} not in ur10_reference.json"))
}

/// (before, after) of the verification line `meta fit` prints.
fn verification(out: &str) -> (f64, f64) {
    let line = out.lines().find(|l| l.starts_with("verification on")).unwrap_or_else(|| panic!("{out}"));
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
        .filter_map(|w| w.parse().ok())
        .collect();
    // "verification on N poses: position error B -> A mm ..."
    (nums[1], nums[2])
}

/// A copy of the UR10's session in a temporary folder (its `raw` subfolder), its
/// dataset.toml passed through `edit`.
fn edited_copy(edit: impl Fn(&str) -> String) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw");
    std::fs::create_dir(&raw).unwrap();
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/raw/ur10-ipa-b");
    for f in ["measurements_joint_configurations.csv", "dataset.toml"] {
        std::fs::copy(src.join(f), raw.join(f)).unwrap();
    }
    let toml = std::fs::read_to_string(raw.join("dataset.toml")).unwrap();
    std::fs::write(raw.join("dataset.toml"), edit(&toml)).unwrap();
    (dir, raw)
}

fn within(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn the_geometric_model_verifies_as_the_independent_fit_on_the_held_out_third() {
    // without the rejection meta solves the same weighted least squares as scipy's
    // MINPACK on the same split (one of each redundant pair held: the same model)
    let plain = fit_in(&tempfile::tempdir().unwrap(), "ur10", &["--no-reject"]);
    let (before, after) = verification(&plain);
    assert!(within(before, reference("before_verify_mean_mm"), 0.005), "before {before}: {plain}");
    assert!(within(after, reference("geometric_verify_mean_mm"), 0.002), "after {after}: {plain}");
    let out = fit("ur10");
    assert!(out.contains("identified 23 parameters from 1000 poses: converged"), "{out}");
    assert!(out.contains("not fitted (positions only)"), "{out}");
    // the rejection of gross errors does not make the held-out error worse
    let (_, robust) = verification(&out);
    assert!(robust <= after * 1.01 && robust < 0.45, "with the rejection {robust}, without {after}");
    // one of each pair (a5, theta5) and (d5, alpha5): the same model either way
    assert!(
        out.contains("identify = \"auto\": ") && out.contains("held at the start (nominal, the base frame registered)"),
        "{out}"
    );
    // the reduced chi2 is far from 1 (model error >> the tracker's noise): the std
    // scaled by it is shown
    assert!(out.contains("std*sqrtchi2"), "{out}");
}

#[test]
fn the_t_mac_orientation_fitted_as_6_dof_residuals_verifies_within_its_noise() {
    // the same table with its orientation fitted (rotation-vector residuals): the probe's
    // rotation on the flange is identified, the positions verify as well as before, and
    // no verify pose is off by more than 0.2 deg
    let (dir, raw) = edited_copy(|toml| toml.replace("fit_orientation = false", "fit_orientation = true"));
    let out = dir.path().join("ur10");
    meta().arg("ingest").arg(&raw).args(["--machine", "ur10", "--out"]).arg(&out).assert().success();
    let done = meta().arg("fit").arg(&out).args(["--folds", "0", "--bootstrap", "0"]).assert().success();
    let text = String::from_utf8_lossy(&done.get_output().stdout).into_owned();
    assert!(text.contains("identified 28 parameters from 1000 poses: converged"), "{text}");
    let (_, after) = verification(&text);
    assert!(
        after < reference("geometric_verify_mean_mm") * 1.02,
        "positions verify as without the orientation: {text}"
    );
    assert!(!text.contains("not fitted"), "{text}");
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("fit.json")).unwrap()).unwrap();
    let v = &fit["verification"];
    let (ob, oa) =
        (v["before"]["orientation_mean"].as_f64().unwrap(), v["after"]["orientation_mean"].as_f64().unwrap());
    assert!(oa < 0.7 * ob, "the orientation improves: {ob} -> {oa}");
    let worst = v["after"]["orientation_max"].as_f64().unwrap();
    assert!(worst < 0.2f64.to_radians(), "worst verify orientation {worst} rad");
}

#[test]
fn gravity_compliance_terms_verify_as_the_independent_fit() {
    let out = fit_in(&tempfile::tempdir().unwrap(), "pipelines/machines/ur10-compliance.toml", &["--no-reject"]);
    assert!(
        out.contains("identified 26 parameters from 1000 poses: converged")
            || out.contains("identified 26 parameters from 1002 poses: converged"),
        "{out}"
    );
    let (_, after) = verification(&out);
    assert!(within(after, reference("compliance_verify_mean_mm"), 0.002), "after {after}: {out}");
    assert!(after < reference("geometric_verify_mean_mm"), "the compliance terms help");
}

#[test]
fn the_report_shows_the_registration_in_place_of_the_lines() {
    let dir = tempfile::tempdir().unwrap();
    fit_in(&dir, "ur10", &[]);
    let out = dir.path().join("report");
    meta().arg("report").arg(dir.path().join("ur10")).arg("--out").arg(&out).assert().success();
    let svg = std::fs::read_to_string(out.join("figures/base_frame.svg")).unwrap();
    assert!(svg.contains("the nominal model registered onto the identify poses, rms 1.0"), "base_frame.svg");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("not fitted (positions only)"), "{md}");
}

#[test]
fn nightly_runs_take_a_table_session_too() {
    // four nights of the same table: processed, fitted with the frame identified,
    // and judged for drift (none: the nights are the same measurement)
    let dir = tempfile::tempdir().unwrap();
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/raw/ur10-ipa-b");
    for night in ["2026-12-01", "2026-12-02", "2026-12-03", "2026-12-04"] {
        let to = dir.path().join("raw").join(night);
        std::fs::create_dir_all(&to).unwrap();
        for f in ["dataset.toml", "measurements_joint_configurations.csv"] {
            std::fs::copy(src.join(f), to.join(f)).unwrap();
        }
    }
    let pipeline = dir.path().join("nightly.toml");
    std::fs::write(
        &pipeline,
        "mode = \"nightly\"\nmachine = \"ur10\"\nraw = \"raw\"\nprocessed = \"processed\"\nreports = \"reports\"\nfolds = 0\nbootstrap = 0\nframe = \"fit\"\n[drift]\nbaseline = 3\n",
    )
    .unwrap();
    meta()
        .arg("run")
        .arg(&pipeline)
        .assert()
        .success()
        .stdout(predicate::str::contains("4 sessions processed, 0 already done, 0 failed"))
        .stdout(predicate::str::contains("DRIFT").not());
    assert!(dir.path().join("processed/history.parquet").exists());
    assert!(dir.path().join("processed/reference.json").exists());
}

#[test]
fn one_gross_error_of_any_size_in_the_table_is_rejected_and_changes_nothing() {
    // line 229's measurement_x 399.42563 mm made 1 m and 3.6 m off (a typo): the
    // registration of the start is not pulled by it, the search rejects it, and the
    // held-out error is the clean session's
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/raw/ur10-ipa-b");
    let clean = verification(&fit("ur10")).1;
    for typo in ["1399,42563", "3994,2563"] {
        let dir = tempfile::tempdir().unwrap();
        let raw = dir.path().join("raw");
        std::fs::create_dir(&raw).unwrap();
        std::fs::copy(src.join("dataset.toml"), raw.join("dataset.toml")).unwrap();
        let table = std::fs::read_to_string(src.join("measurements_joint_configurations.csv")).unwrap();
        let mut lines: Vec<&str> = table.split('\n').collect();
        let edited = lines[228].replacen("399,42563", typo, 1);
        assert_ne!(edited, lines[228], "line 229 holds the value");
        lines[228] = &edited;
        std::fs::write(raw.join("measurements_joint_configurations.csv"), lines.join("\n")).unwrap();
        let out = dir.path().join("p");
        meta().arg("ingest").arg(&raw).args(["--machine", "ur10", "--out"]).arg(&out).assert().success();
        let done = meta().arg("fit").arg(&out).args(["--folds", "0", "--bootstrap", "0"]).assert().success();
        let text = String::from_utf8_lossy(&done.get_output().stdout).into_owned();
        let after = verification(&text).1;
        assert!(within(after, clean, 0.005), "{typo}: {after} mm against the clean {clean} mm: {text}");
        assert!(text.contains("00229 ("), "{typo}: pose 00229 is named: {text}");
    }
}

#[test]
fn a_table_of_positions_alone_reports_no_orientation_and_the_same_positions() {
    // the UR10's table without its orientation columns (they are not fitted anyway):
    // the same position figures, and no orientation error made up from a placeholder
    let (dir, raw) = edited_copy(|toml| {
        toml.lines()
            .filter(|l| !l.starts_with("orientation") && !l.starts_with("fit_orientation"))
            .map(|l| format!("{l}\n"))
            .collect()
    });
    let out = dir.path().join("positions");
    meta().args(["ingest"]).arg(&raw).args(["--machine", "ur10", "--out"]).arg(&out).assert().success();
    let done = meta().arg("fit").arg(&out).args(["--folds", "2", "--bootstrap", "0"]).assert().success();
    let positions = String::from_utf8_lossy(&done.get_output().stdout).into_owned();
    assert!(positions.contains("no orientation measured"), "{positions}");
    assert!(!positions.contains("orientation error"), "{positions}");
    let with_columns = fit("ur10");
    let (b0, a0) = verification(&with_columns);
    let (b1, a1) = verification(&positions);
    assert!(within(b1, b0, 1e-9) && within(a1, a0, 1e-9), "{b1} -> {a1} against {b0} -> {a0}");
    meta().arg("report").arg(&out).arg("--out").arg(dir.path().join("report")).assert().success();
    let md = std::fs::read_to_string(dir.path().join("report/report.md")).unwrap();
    assert!(md.contains("no orientation measured"), "{md}");
    assert!(!md.contains("| i average | rad"), "Table 4 has no orientation rows:\n{md}");
}
