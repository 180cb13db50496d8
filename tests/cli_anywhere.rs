//! meta from anywhere: the installed binary in a folder of the user's own, outside the
//! source checkout, with no environment variables and the built-in machine.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;

/// The binary, in `dir`, with an empty environment.
fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir).env_clear();
    c
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

fn demo() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/raw/demo")
}

#[test]
fn every_command_works_in_an_empty_folder_with_the_built_in_machine() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert!(!d.starts_with(env!("CARGO_MANIFEST_DIR")), "outside the checkout");
    meta_in(d).args(["simulate", "--out", "s", "--identify", "40", "--verify", "8"]).assert().success();
    meta_in(d).args(["ingest", "s", "--out", "p"]).assert().success().stdout(predicate::str::contains("48 poses"));
    meta_in(d).args(["fit", "p", "--bootstrap", "50"]).assert().success().stdout(predicate::str::contains("converged"));
    meta_in(d).args(["report", "p", "--out", "r"]).assert().success();
    assert!(d.join("r/report.html").exists());
    std::fs::write(d.join("t.csv"), "X,Y,Z,A,B\n-100,-200,-50,2,3\n").unwrap();
    meta_in(d)
        .args(["compensate", "p", "--targets", "t.csv"])
        .assert()
        .success()
        .stdout(predicate::str::contains("compensated 1 targets (nominal commands): 1 ok"));
    // the dataset knows its machine: naming it again is fine, by name or as printed
    meta_in(d).args(["report", "p", "--out", "r2", "--machine", "compound5"]).assert().success();
}

#[test]
fn init_then_run_on_a_copied_session_and_the_nightly_pipeline_from_root() {
    let dir = tempfile::tempdir().unwrap();
    let proj = dir.path().join("cell1");
    // the README's sequence: meta init, copy a session into data/raw/<name>, meta run
    meta_in(dir.path())
        .args(["init", "cell1"])
        .assert()
        .success()
        .stdout(predicate::str::contains("wrote").and(predicate::str::contains("pipelines/calibrate.toml")));
    // nothing to process yet: said, and no history named that was not written
    meta_in(&proj)
        .arg("run")
        .assert()
        .success()
        .stdout(predicate::str::contains("0 sessions processed"))
        .stdout(predicate::str::contains("history:").not());
    copy_dir(&demo(), &proj.join("data/raw/session1"));
    meta_in(&proj)
        .arg("run")
        .assert()
        .success()
        .stdout(predicate::str::contains("1 session processed"))
        .stdout(predicate::str::contains("reports/session1/report.md"));
    assert!(proj.join("reports/session1/report.md").exists());
    assert!(proj.join("data/processed/session1/fit.json").exists());
    meta_in(&proj)
        .arg("run")
        .assert()
        .success()
        .stdout(predicate::str::contains("0 sessions processed, 1 already done"));
    // the README's trial session before one of your own is measured
    meta_in(&proj).args(["simulate", "--out", "data/raw/trial"]).assert().success();
    meta_in(&proj)
        .arg("run")
        .assert()
        .success()
        .stdout(predicate::str::contains("1 session processed, 1 already done"));
    assert!(proj.join("reports/trial/report.md").exists());
    // the checkout's example run in a project: the missing file says where it was looked for
    meta_in(&proj)
        .args(["simulate", "--truth", "pipelines/table3-truth.toml", "--out", "data/raw/sim"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("cannot read pipelines/table3-truth.toml: no such file or folder in "))
        .stderr(predicate::str::contains("check the path (a relative one starts from the current folder)"));
    assert!(!proj.join("data/raw/sim").exists());
    // a machine file is not a built-in: init says how to use it
    meta_in(dir.path())
        .args(["init", "cell2", "--machine", "machines/arm.toml"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("not a machine file"))
        .stderr(predicate::str::contains("copy machines/arm.toml into pipelines/machines/"))
        .stderr(predicate::str::contains("or give a machine file's path").not());
    assert!(!dir.path().join("cell2").exists());
    // a second init keeps everything
    meta_in(&proj)
        .arg("init")
        .assert()
        .success()
        .stdout(predicate::str::contains("kept"))
        .stdout(predicate::str::contains("wrote").not());
    // the nightly pipeline by absolute path, from `/`, as cron runs it
    copy_dir(&demo(), &proj.join("data/nightly/2026-12-01"));
    let nightly = proj.join("pipelines/nightly.toml");
    meta_in(Path::new("/"))
        .arg("run")
        .arg(&nightly)
        .assert()
        .success()
        .stdout(predicate::str::contains("nightly"))
        .stdout(predicate::str::contains("1 session processed"));
    assert!(proj.join("data/processed/nightly/history.parquet").exists());
    assert!(proj.join("reports/nightly/drift/drift.md").exists());
    let cron = std::fs::read_to_string(proj.join("pipelines/nightly.cron")).unwrap();
    assert!(cron.contains(&format!("run '{}'", nightly.display())), "{cron}");
}

#[test]
fn machines_are_listed_shown_and_an_unknown_one_names_the_built_ins() {
    let dir = tempfile::tempdir().unwrap();
    meta_in(dir.path()).arg("machines").assert().success().stdout(predicate::str::contains("compound5"));
    let out =
        meta_in(dir.path()).args(["machines", "show", "compound5"]).assert().success().get_output().stdout.clone();
    let text = String::from_utf8(out).unwrap();
    let m = meta::machine::Machine::from_toml(&text, Path::new("shown.toml")).unwrap();
    assert_eq!(m.name, "compound5");
    meta_in(dir.path())
        .args(["simulate", "--out", "s", "--machine", "ur11"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no built-in machine `ur11` (did you mean `ur10`?)"))
        .stderr(predicate::str::contains("built-in machines: compound5"));
    // as `meta machines` prints it, in any case
    meta_in(dir.path()).args(["machines", "show", "UR10"]).assert().success();
    meta_in(dir.path()).args(["simulate", "--out", "u", "--machine", "UR10", "--identify", "40"]).assert().success();
    let e = meta_in(dir.path())
        .args(["ingest", "s", "--machine", "pipelines/compound5.toml"])
        .assert()
        .code(3)
        .get_output()
        .stderr
        .clone();
    let e = String::from_utf8_lossy(&e);
    assert!(e.contains("no machine file pipelines/compound5.toml (relative to "), "{e}");
    assert!(e.contains("give --machine NAME|PATH"), "{e}");
    assert_eq!(e.matches("no such file").count(), 1, "the cause once: {e}");
    meta_in(dir.path()).args(["machines", "show", "nope"]).assert().code(2);
}

#[test]
fn the_version_names_the_commit() {
    let dir = tempfile::tempdir().unwrap();
    meta_in(dir.path())
        .arg("--version")
        .assert()
        .success()
        .stdout(predicate::str::contains(env!("CARGO_PKG_VERSION")).and(predicate::str::contains("commit")));
    meta_in(dir.path()).arg("run").assert().code(3).stderr(predicate::str::contains("meta init"));
}
