//! Defects a new user met, each as the user met it: the command, the exit code and the
//! words that must (and must not) be there.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;

fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir);
    c
}

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn column(dir: &Path, name: &str) -> Vec<f64> {
    let path = dir.join("params.parquet");
    meta::table::f64_column(&meta::table::read_parquet(&path).unwrap(), name, &path).unwrap()
}

#[test]
fn the_report_stands_behind_the_scaled_std_when_the_sigmas_are_too_small() {
    // sigmas 10x too small: the reduced chi2 is about 100 and (J'WJ)^-1 understates the
    // scatter tenfold; the report, its figure and the bootstrap check all use the std
    // scaled by sqrt(chi2)
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    meta_in(repo()).args(["ingest", "data/raw/demo", "--out"]).arg(d.join("p")).assert().success();
    meta_in(d)
        .args([
            "fit",
            "p",
            "--folds",
            "0",
            "--bootstrap",
            "300",
            "--sigma",
            "0.003,0.007,0.005,0.00003,0.00005,0.00001",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains("std*sqrtchi2"));
    meta_in(d).args(["report", "p", "--out", "r"]).assert().success();
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("p/fit.json")).unwrap()).unwrap();
    let chi2 = fit["reduced_chi2"].as_f64().unwrap();
    assert!(chi2 > 50.0, "reduced chi2 {chi2}");
    let (std, reported, boot) =
        (column(&d.join("p"), "std"), column(&d.join("p"), "std_reported"), column(&d.join("p"), "boot_std"));
    for c in 0..std.len() {
        assert!((reported[c] / (std[c] * chi2.sqrt()) - 1.0).abs() < 1e-9, "std_reported is std * sqrt(chi2)");
        // the bootstrap (the scatter the poses show) agrees with the reported std, not
        // with the unscaled one
        let r = boot[c] / reported[c];
        assert!((0.67..1.5).contains(&r), "parameter {c}: bootstrap / reported std {r}");
    }
    // the report's table shows the reported std, and says why
    let md = std::fs::read_to_string(d.join("r/report.md")).unwrap();
    let row = md.lines().find(|l| l.starts_with("| L4 |")).unwrap();
    let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
    let shown: f64 = cells[4].parse().unwrap();
    let l4 = meta::table::str_column(
        &meta::table::read_parquet(&d.join("p/params.parquet")).unwrap(),
        "name",
        &d.join("p/params.parquet"),
    )
    .unwrap()
    .iter()
    .position(|n| n == "L4")
    .unwrap();
    assert!((shown / reported[l4] - 1.0).abs() < 1e-3, "report std {shown}, std_reported {}", reported[l4]);
    assert!(md.contains("scaled by sqrt(reduced chi2)"), "the report says the std is scaled");
}

#[test]
fn a_session_with_every_pose_rejected_is_a_data_error_naming_the_unit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    meta_in(d).args(["simulate", "--unit", "m", "--no-header", "--out", "s"]).assert().success();
    meta_in(d)
        .args(["ingest", "s", "--out", "p"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("no usable pose"))
        .stderr(predicate::str::contains("the export's length unit is m"));
    assert!(!d.join("p").exists(), "no empty dataset is written");
}

#[test]
fn a_file_that_is_not_an_export_is_skipped_and_listed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = d.join("s");
    std::fs::create_dir_all(&s).unwrap();
    for e in std::fs::read_dir(repo().join("data/raw/demo")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), s.join(e.file_name())).unwrap();
    }
    std::fs::write(s.join("notes.txt"), "Measured by A. on the night shift.\nSMR cleaned, tracker warmed up 2 h.\n")
        .unwrap();
    meta_in(d)
        .args(["ingest", "s", "--out", "p"])
        .assert()
        .success()
        .stdout(predicate::str::contains("120 poses"))
        .stderr(predicate::str::contains("notes.txt skipped: not a Spatial Analyzer export"));
}

#[test]
fn a_compensation_in_the_dataset_survives_its_reprocessing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (processed, reports) = (d.join("processed"), d.join("reports"));
    let run = |bootstrap: &str| {
        meta_in(repo())
            .args(["run", "pipelines/demo.toml", "--bootstrap", bootstrap, "--processed"])
            .arg(&processed)
            .arg("--reports")
            .arg(&reports)
            .assert()
            .success();
    };
    run("50");
    std::fs::write(d.join("t.csv"), "X,Y,Z,A,B\n-100,-200,-50,2,3\n").unwrap();
    meta_in(d).arg("compensate").arg(&processed).args(["--targets", "t.csv"]).assert().success();
    let mine = std::fs::read(processed.join("compensated.csv")).unwrap();
    std::fs::write(reports.join("notes.md"), "the operator's notes").unwrap();
    // the pipeline changed: the session is processed again
    run("60");
    assert_eq!(std::fs::read(processed.join("compensated.csv")).unwrap(), mine, "the user's result is kept");
    assert_eq!(std::fs::read_to_string(reports.join("notes.md")).unwrap(), "the operator's notes");
    assert!(std::fs::read_to_string(processed.join("run.toml")).unwrap().contains("bootstrap = 60"));
}

#[test]
fn a_machine_file_in_latin1_says_save_as_utf8() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut bytes = std::fs::read(repo().join("pipelines/machines/compound5.toml")).unwrap();
    bytes.splice(0..0, b"# measured at 20 \xb0C\n".iter().copied());
    std::fs::write(d.join("m.toml"), bytes).unwrap();
    meta_in(d)
        .args(["simulate", "--machine", "m.toml", "--out", "s"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("m.toml, line 1: byte 0xB0 is not UTF-8"))
        .stderr(predicate::str::contains("save it as UTF-8"));
    let utf16: Vec<u8> =
        b"\xff\xfe".iter().copied().chain("mode = \"single\"\n".encode_utf16().flat_map(u16::to_le_bytes)).collect();
    std::fs::write(d.join("p.toml"), utf16).unwrap();
    meta_in(d).args(["run", "p.toml"]).assert().code(3).stderr(predicate::str::contains("p.toml is UTF-16"));
}

#[test]
fn outputs_meta_did_not_make_or_that_are_its_inputs_are_refused_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    meta_in(d).args(["simulate", "--out", "s", "--identify", "40", "--verify", "8"]).assert().success();
    let before: Vec<String> = std::fs::read_dir(d.join("s"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    meta_in(d)
        .args(["ingest", "s", "--out", "s"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("the output").and(predicate::str::contains("is the session")));
    let after: Vec<String> = std::fs::read_dir(d.join("s"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(before, after, "the raw session is untouched");
    std::fs::create_dir_all(d.join("thesis/photos")).unwrap();
    std::fs::write(d.join("thesis/thesis.txt"), "years of work").unwrap();
    meta_in(d)
        .args(["ingest", "s", "--out", "thesis"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("meta did not write"));
    assert_eq!(std::fs::read_to_string(d.join("thesis/thesis.txt")).unwrap(), "years of work");
    meta_in(d).args(["ingest", "s", "--out", "p"]).assert().success();
    meta_in(d).args(["fit", "p", "--bootstrap", "0", "--folds", "0"]).assert().success();
    meta_in(d).args(["report", "p", "--out", "p"]).assert().code(2).stderr(predicate::str::contains("is the dataset"));
    assert!(d.join("p/poses.parquet").exists() && d.join("p/fit.json").exists(), "the dataset is untouched");
    meta_in(d)
        .args(["report", "p", "--out", "p/report"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("lies inside the dataset"));
    // a pipeline whose processed folder is the raw root
    std::fs::write(
        d.join("bad.toml"),
        "mode = \"sessions\"\nmachine = \"compound5\"\nraw = \"raw\"\nprocessed = \"raw\"\nreports = \"reports\"\n",
    )
    .unwrap();
    std::fs::create_dir_all(d.join("raw")).unwrap();
    std::fs::rename(d.join("s"), d.join("raw/s")).unwrap();
    meta_in(d).args(["run", "bad.toml"]).assert().code(2).stderr(predicate::str::contains("is the raw root"));
    assert!(d.join("raw/s/truth.toml").exists());
}
