//! `meta plan` as users meet it: a plan that beats random poses, written as an
//! axes.csv, and its bad inputs.

use assert_cmd::Command;
use predicates::prelude::*;

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn a_plan_beats_random_poses_and_is_an_axes_csv() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plan");
    meta()
        .args(["plan", "--poses", "40", "--candidates", "2000", "--verify", "10", "--out"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("planned 40 poses of compound5"))
        .stdout(predicate::str::contains("sequenced: axis travel"));
    let csv = std::fs::read_to_string(out.join("plan.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "pose,X[mm],Y[mm],Z[mm],A[deg],B[deg],retract[mm],set");
    assert_eq!(lines.iter().filter(|l| l.ends_with(",identify")).count(), 40);
    assert_eq!(lines.iter().filter(|l| l.ends_with(",verify")).count(), 10);
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("plan.json")).unwrap()).unwrap();
    let (planned, random) = (json["planned_max_ratio"].as_f64().unwrap(), json["random_max_ratio"].as_f64().unwrap());
    assert!(planned < random, "planned {planned} vs random {random}");
    assert!(json["travel_time_s"].as_f64().unwrap() < json["travel_time_unsequenced_s"].as_f64().unwrap());
    // the same seed, the same plan
    let again = dir.path().join("again");
    meta()
        .args(["plan", "--poses", "40", "--candidates", "2000", "--verify", "10", "--out"])
        .arg(&again)
        .assert()
        .success();
    assert_eq!(std::fs::read(again.join("plan.csv")).unwrap(), csv.as_bytes());
    // the plan is measured: simulate learns --poses, and the session ingests and fits
    let raw = dir.path().join("session");
    meta()
        .args(["simulate", "--truth", "pipelines/table3-truth.toml", "--poses"])
        .arg(out.join("plan.csv"))
        .arg("--out")
        .arg(&raw)
        .assert()
        .success()
        .stdout(predicate::str::contains("(40 identify + 10 verify poses"));
    let processed = dir.path().join("processed");
    meta().arg("ingest").arg(&raw).arg("--out").arg(&processed).assert().success();
    meta()
        .arg("fit")
        .arg(&processed)
        .args(["--folds", "0", "--bootstrap", "0"])
        .assert()
        .success()
        .stdout(predicate::str::contains("identified 16 parameters from 40 poses: converged"));
}

#[test]
fn the_ur10_is_planned_for_positions_only_holding_what_positions_cannot_see() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ur10");
    meta()
        .args(["plan", "--machine", "ur10", "--poses", "60", "--positions-only", "--candidates", "2000", "--out"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("planned 60 poses of ur10"))
        .stdout(predicate::str::contains("tool_rx, tool_ry, tool_rz held at nominal"));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("plan.json")).unwrap()).unwrap();
    assert!(json["planned_max_ratio"].as_f64().unwrap() < json["random_max_ratio"].as_f64().unwrap());
    // positions only: no retraction in the plan
    let csv = std::fs::read_to_string(out.join("plan.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().ends_with(",,identify"), "{}", csv.lines().nth(1).unwrap());
}

#[test]
fn bad_plans_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p");
    let plan = |args: &[&str]| {
        let mut c = meta();
        c.arg("plan").args(args).arg("--out").arg(&out);
        c.assert()
    };
    plan(&["--poses", "0"]).code(2);
    plan(&["--poses", "10", "--stroke", "X=0:-280"]).code(2).stderr(predicate::str::contains("LO <= HI"));
    plan(&["--poses", "10", "--speed", "X=-1"]).code(2);
    plan(&["--poses", "990", "--candidates", "1000"])
        .code(3)
        .stderr(predicate::str::contains("more than the 1000 candidates"));
    plan(&["--poses", "10", "--stroke", "X=-99999:0"])
        .code(3)
        .stderr(predicate::str::contains("leaves the joint's range"));
    plan(&["--poses", "2", "--candidates", "500"]).code(3).stderr(predicate::str::contains("plan more poses"));
}
