//! The `meta` command line as users meet it: words, exit codes, files.

use assert_cmd::Command;
use predicates::prelude::*;

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn simulate_writes_a_session_and_fits_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim");
    meta()
        .args([
            "simulate",
            "--truth",
            "pipelines/table3-truth.toml",
            "--identify",
            "40",
            "--verify",
            "8",
            "--seed",
            "5",
        ])
        .arg("--out")
        .arg(&out)
        .arg("--fit")
        .assert()
        .success()
        .stdout(predicate::str::contains("wrote compound5 (40 identify + 8 verify poses"))
        .stdout(predicate::str::contains("converged"))
        .stdout(predicate::str::contains("verification on 8 poses"));
    for f in ["points.txt", "axes.csv", "truth.toml"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // same seed, same files
    let first = std::fs::read(out.join("points.txt")).unwrap();
    meta()
        .args([
            "simulate",
            "--truth",
            "pipelines/table3-truth.toml",
            "--identify",
            "40",
            "--verify",
            "8",
            "--seed",
            "5",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    assert_eq!(first, std::fs::read(out.join("points.txt")).unwrap());
    // the session's own truth.toml given back: the same session
    let again = dir.path().join("again");
    meta()
        .args(["simulate", "--truth"])
        .arg(out.join("truth.toml"))
        .args(["--identify", "40", "--verify", "8", "--seed", "5", "--out"])
        .arg(&again)
        .assert()
        .success();
    assert_eq!(first, std::fs::read(again.join("points.txt")).unwrap());
}

#[test]
fn a_set_that_cannot_be_identified_is_refused_with_the_cure() {
    let dir = tempfile::tempdir().unwrap();
    meta()
        .args(["simulate", "--free", "a1,a2,a3,d4", "--fit", "--out"])
        .arg(dir.path().join("s"))
        .assert()
        .code(3)
        .stderr(predicate::str::contains("cannot determine"))
        .stderr(predicate::str::contains("identify = false"))
        .stderr(predicate::str::contains("--fix"));
    // the paper's cure is accepted
    meta()
        .args(["simulate", "--free", "a1,a2,a3,d4", "--fix", "a1,a2,a3,d4", "--fit", "--out"])
        .arg(dir.path().join("s"))
        .assert()
        .success();
}

#[test]
fn a_bad_machine_file_is_a_data_error_naming_link_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string("pipelines/machines/compound5.toml")
        .unwrap()
        .replace("d = \"Y + L2\"", "d = \"Y + L9\"");
    std::fs::write(&bad, text).unwrap();
    meta()
        .args(["simulate", "--out"])
        .arg(dir.path().join("s"))
        .arg("--machine")
        .arg(&bad)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("bad.toml"))
        .stderr(predicate::str::contains("link \"1-2\", field `d`"))
        .stderr(predicate::str::contains("unknown symbol `L9`"));
    meta()
        .args(["simulate", "--out"])
        .arg(dir.path().join("s"))
        .args(["--machine", "no/such/file.toml"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("no/such/file.toml"));
}

#[test]
fn bad_flags_are_usage_errors() {
    meta().args(["simulate", "--out", "x", "--names", "sideways"]).assert().code(2);
    meta().args(["frobnicate"]).assert().code(2);
    // bad values are refused by the flag parsers, before anything runs
    for bad in [
        &["--stroke", "X=0:-280"][..],
        &["--stroke", "X=a:0"],
        &["--noise", "-0.1"],
        &["--retract", "0"],
        &["--beam-breaks", "1.5"],
    ] {
        meta().args(["simulate", "--out", "x"]).args(bad).assert().code(2);
    }
    meta().arg("--help").assert().success().stdout(predicate::str::contains("Exit codes"));
}

#[test]
fn a_robot_that_simulate_writes_is_one_ingest_reads() {
    // the UR10 has no two prismatic joints for axis lines: simulate says in the
    // session's dataset.toml that its frame is identified with the model, and ingest
    // and fit take it as written
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = |args: &[&str]| {
        let mut c = Command::cargo_bin("meta").unwrap();
        c.current_dir(d).args(args).assert().success();
    };
    sim(&["simulate", "--machine", "ur10", "--identify", "60", "--verify", "10", "--out", "s"]);
    let toml = std::fs::read_to_string(d.join("s/dataset.toml")).unwrap();
    assert!(toml.contains("frame = \"fit\""), "{toml}");
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(d)
        .args(["ingest", "s", "--machine", "ur10", "--out", "p"])
        .assert()
        .success()
        .stdout(predicate::str::contains("70 poses (60 identify, 10 verify), 0 rejected; frame fit"));
    sim(&["fit", "p", "--folds", "0", "--bootstrap", "0"]);
    // and the tracker-log writer the same
    sim(&["simulate", "--machine", "ur10", "--identify", "40", "--verify", "8", "--tracker-log", "--out", "t"]);
    sim(&["ingest", "t", "--machine", "ur10", "--out", "tp"]);
}
