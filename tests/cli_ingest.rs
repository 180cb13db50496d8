//! `meta ingest` as users meet it.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn simulate(out: &Path, extra: &[&str]) {
    meta()
        .args(["simulate", "--truth", "pipelines/table3-truth.toml", "--identify", "30", "--verify", "6", "--out"])
        .arg(out)
        .args(extra)
        .assert()
        .success();
}

#[test]
fn ingest_writes_the_four_outputs_and_reruns_identically() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw/s1");
    let out = dir.path().join("processed/s1");
    simulate(&raw, &[]);
    meta()
        .arg("ingest")
        .arg(&raw)
        .arg("--out")
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("36 poses (30 identify, 6 verify), 0 rejected"))
        .stdout(predicate::str::contains("frame first-joint"));
    let files = ["poses.parquet", "points.parquet", "rejects.parquet", "frame.json"];
    let first: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(out.join(f)).unwrap()).collect();
    meta().arg("ingest").arg(&raw).arg("--out").arg(&out).assert().success();
    for (f, bytes) in files.iter().zip(&first) {
        assert_eq!(&std::fs::read(out.join(f)).unwrap(), bytes, "{f} differs on rerun");
    }
    let frame = std::fs::read_to_string(out.join("frame.json")).unwrap();
    for key in [
        "\"construction\": \"first-joint\"",
        "squareness_deg",
        "straightness_rms_mm",
        "blake3",
        "\"length_unit\": \"mm\"",
    ] {
        assert!(frame.contains(key), "frame.json lacks {key}");
    }
    meta()
        .arg("ingest")
        .arg(&raw)
        .arg("--out")
        .arg(dir.path().join("paper"))
        .args(["--frame", "paper"])
        .assert()
        .success()
        .stdout(predicate::str::contains("frame paper"));
}

#[test]
fn pose_problems_are_counted_on_stderr_and_the_rest_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("s");
    simulate(&raw, &[]);
    let points = std::fs::read_to_string(raw.join("points.txt")).unwrap();
    let kept: String = points.lines().filter(|l| !l.contains("P',  007,")).map(|l| format!("{l}\n")).collect();
    std::fs::write(raw.join("points.txt"), kept).unwrap();
    meta()
        .arg("ingest")
        .arg(&raw)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .success()
        .stdout(predicate::str::contains("35 poses"))
        .stderr(predicate::str::contains("1 rejected"))
        .stderr(predicate::str::contains("007: tip without retracted tip"));
}

#[test]
fn a_fatal_problem_stops_with_exit_3_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("s");
    simulate(&raw, &[]);
    let points = std::fs::read_to_string(raw.join("points.txt")).unwrap();
    std::fs::write(raw.join("points.txt"), points.replace("(mm)", "(furlong)")).unwrap();
    let out = dir.path().join("out");
    meta()
        .arg("ingest")
        .arg(&raw)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("points.txt, line 3: unknown length unit `furlong`"));
    assert!(!out.exists(), "nothing may be written on a fatal error");
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    meta()
        .arg("ingest")
        .arg(&empty)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("axes.csv"));
}

#[test]
fn dataset_toml_overrides_the_role_names() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("s");
    simulate(&raw, &[]);
    let points = std::fs::read_to_string(raw.join("points.txt")).unwrap();
    std::fs::write(raw.join("points.txt"), points.replace(",  P',  ", ",  RETRACTED,  ")).unwrap();
    std::fs::write(raw.join("dataset.toml"), "[roles]\nretracted = \"RETRACTED\"\n").unwrap();
    meta()
        .arg("ingest")
        .arg(&raw)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .success()
        .stdout(predicate::str::contains("36 poses"));
}
