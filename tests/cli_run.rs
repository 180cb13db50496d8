//! `meta run`: the demo pipeline, and nightly runs with drift, reruns, locks and crashes.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn the_demo_pipeline_runs_ingest_fit_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let (processed, reports) = (dir.path().join("p"), dir.path().join("r"));
    meta()
        .args(["run", "--bootstrap", "100", "--processed"])
        .arg(&processed)
        .arg("--reports")
        .arg(&reports)
        .assert()
        .success()
        .stdout(predicate::str::contains("/data/raw/demo: 120 poses"))
        .stdout(predicate::str::contains("verification on 20 poses: position error"))
        .stdout(predicate::str::contains("report: "));
    assert!(reports.join("report.md").exists() && reports.join("figures/poses.png").exists());
    let resolved = std::fs::read_to_string(processed.join("run.toml")).unwrap();
    assert!(resolved.contains("bootstrap = 100"), "the flag is in the resolved configuration:\n{resolved}");
}

/// A nightly pipeline over `root/raw` writing to `root/processed` and `root/reports`.
#[test]
fn an_input_given_as_a_pipeline_is_refused_with_where_it_goes() {
    for (file, says) in [
        (
            "pipelines/plan-target.toml",
            "it is a plan's target file, the std a plan must reach: give it to `meta plan --target-std FILE`",
        ),
        (
            "pipelines/table3-truth.toml",
            "it is a truth file, the parameter values of a simulated machine: give it to `meta simulate --truth FILE`",
        ),
        ("pipelines/machines/ur10.toml", "it is a machine file: name it in a pipeline's `machine = \"...\"`"),
    ] {
        meta()
            .args(["run", file])
            .assert()
            .code(3)
            .stderr(predicate::str::contains(format!("{file}: not a valid pipeline")))
            .stderr(predicate::str::contains(says));
    }
    // a pipeline's own mistake, or an empty file, gets no such guess
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    for (text, says) in [("mode = \"single\"\nfoldz = 5\n", "unknown field `foldz`"), ("", "not a valid pipeline")] {
        std::fs::write(&bad, text).unwrap();
        meta()
            .arg("run")
            .arg(&bad)
            .assert()
            .code(3)
            .stderr(predicate::str::contains(says))
            .stderr(predicate::str::contains("(it is a").not());
    }
}

fn nightly_pipeline(root: &Path) -> PathBuf {
    let p = root.join("nightly.toml");
    std::fs::write(
        &p,
        format!(
            "mode = \"nightly\"\nmachine = \"compound5\"\nraw = \"{0}/raw\"\nprocessed = \"{0}/processed\"\nreports = \"{0}/reports\"\nfolds = 0\nbootstrap = 0\n[drift]\nbaseline = 5\n",
            root.display()
        ),
    )
    .unwrap();
    p
}

/// Night `n` (1-based) of the Table 3 machine, with `l4_shift` mm added to L4.
fn night(root: &Path, n: usize, l4_shift: f64) {
    let truth =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/table3-truth.toml")).unwrap();
    let l4 = 376.8609;
    assert!(truth.contains(&format!("L4 = {l4}")));
    std::fs::create_dir_all(root).unwrap();
    let t = root.join(format!("truth{n}.toml"));
    std::fs::write(&t, truth.replace(&format!("L4 = {l4}"), &format!("L4 = {}", l4 + l4_shift))).unwrap();
    meta()
        .args(["simulate", "--truth"])
        .arg(&t)
        .args(["--seed", &(100 + n).to_string(), "--out"])
        .arg(root.join(format!("raw/2026-12-{n:02}")))
        .assert()
        .success();
}

fn history(root: &Path) -> polars::prelude::DataFrame {
    meta::table::read_parquet(&root.join("processed/history.parquet")).unwrap()
}

fn flags(root: &Path) -> Vec<(String, String)> {
    let h = history(root);
    let s = h.column("session").unwrap().str().unwrap().clone();
    let p = h.column("parameter").unwrap().str().unwrap().clone();
    let f = h.column("flagged").unwrap().bool().unwrap().clone();
    (0..h.height())
        .filter(|&i| f.get(i) == Some(true))
        .map(|i| (s.get(i).unwrap().to_string(), p.get(i).unwrap().to_string()))
        .collect()
}

#[test]
fn the_drift_report_says_while_the_baseline_is_gathered() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let pipeline = nightly_pipeline(root);
    for n in 1..=3 {
        night(root, n, 0.0);
    }
    meta().arg("run").arg(&pipeline).assert().code(0).stdout(predicate::str::contains("3 sessions processed"));
    let drift = std::fs::read_to_string(root.join("reports/drift/drift.md")).unwrap();
    assert!(
        drift.contains("The baseline is not complete: 3 of its 5 sessions so far. No session is judged"),
        "{drift}"
    );
}

#[test]
fn ten_nights_flag_the_drift_on_night_7_and_a_rerun_does_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let pipeline = nightly_pipeline(root);
    for n in 1..=6 {
        night(root, n, 0.0);
    }
    meta().arg("run").arg(&pipeline).assert().code(0).stdout(predicate::str::contains("6 sessions processed"));
    assert!(flags(root).is_empty(), "no flag in nights 1-6: {:?}", flags(root));
    // L4's std in night 1 sets the size of the drift: 5 of its sigmas
    let h = history(root);
    let par = h.column("parameter").unwrap().str().unwrap().clone();
    let std = h.column("std").unwrap().f64().unwrap().clone();
    let sigma = (0..h.height()).find(|&i| par.get(i) == Some("L4")).and_then(|i| std.get(i)).unwrap();
    for n in 7..=10 {
        night(root, n, 5.0 * sigma);
    }
    let run = meta()
        .arg("run")
        .arg(&pipeline)
        .assert()
        .code(4)
        .stdout(predicate::str::contains("4 sessions processed, 6 already done"));
    // the README quotes this line (`--nocapture`)
    let said = String::from_utf8_lossy(&run.get_output().stdout).to_string();
    println!("{}", said.lines().find(|l| l.starts_with("DRIFT")).unwrap_or(""));
    run.stdout(predicate::str::contains("DRIFT (shift): 2026-12-07: L4 z +"))
        .stdout(predicate::str::contains("behind it: L4"));
    let f = flags(root);
    assert!(f.contains(&("2026-12-07".into(), "L4".into())), "{f:?}");
    assert!(f.iter().all(|(s, _)| s.as_str() >= "2026-12-07"), "nothing flagged before night 7: {f:?}");
    assert_eq!(history(root).height(), 10 * 16);
    let drift = std::fs::read_to_string(root.join("reports/drift/drift.md")).unwrap();
    assert!(drift.contains("| 2026-12-07 | shift |") && drift.contains("L4 (+"), "{drift}");
    assert!(!drift.contains("The baseline is not complete"), "{drift}");
    assert!(root.join("reports/drift/figures/drift_L4.png").exists());
    assert!(
        root.join("reports/drift/figures/t2.svg").exists() && root.join("reports/drift/figures/mewma.png").exists()
    );
    // the reference is frozen beside the history, and the history says what judged
    let reference = std::fs::read_to_string(root.join("processed/reference.json")).unwrap();
    assert!(reference.contains("\"arl0\": 365.0"), "{reference}");
    let h = history(root);
    let alarm = h.column("alarm").unwrap().str().unwrap().clone();
    let judged_by = h.column("reference").unwrap().str().unwrap().clone();
    assert_eq!(alarm.get(0), Some("baseline"));
    let last = h.height() - 1;
    assert_eq!(judged_by.get(last), Some("2026-12-01..2026-12-05"));
    for c in ["t2", "t2_limit", "mewma", "mewma_limit", "contribution", "z", "ewma"] {
        assert!(h.column(c).unwrap().f64().unwrap().get(last).is_some_and(f64::is_finite), "{c}");
    }
    // rerun: nothing new
    let before = std::fs::read(root.join("processed/history.parquet")).unwrap();
    meta()
        .arg("run")
        .arg(&pipeline)
        .assert()
        .code(0)
        .stdout(predicate::str::contains("0 sessions processed, 10 already done"));
    assert_eq!(std::fs::read(root.join("processed/history.parquet")).unwrap(), before);
    // and the machine's report includes the drift report
    meta()
        .arg("report")
        .arg(root.join("processed"))
        .arg("--out")
        .arg(root.join("machine-report"))
        .assert()
        .success()
        .stdout(predicate::str::contains("10 sessions"));
    assert!(root.join("machine-report/drift/drift.html").exists());
}

#[test]
fn a_rebaseline_after_maintenance_starts_a_new_reference_and_keeps_the_old() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let pipeline = nightly_pipeline(root);
    for n in 1..=6 {
        night(root, n, 0.0);
    }
    meta().arg("run").arg(&pipeline).assert().code(0);
    // a maintenance moves L4 by 0.5 mm (many of its std): from night 7 on, that is the
    // machine; the run that knows says so
    for n in 7..=12 {
        night(root, n, 0.5);
    }
    meta()
        .arg("run")
        .arg(&pipeline)
        .args(["--rebaseline", "2026-12-07"])
        .assert()
        .code(0)
        .stdout(predicate::str::contains("re-baseline: a new in-control reference starts at session 2026-12-07"))
        .stdout(predicate::str::contains("6 sessions processed"));
    let h = history(root);
    let s = h.column("session").unwrap().str().unwrap().clone();
    let judged_by = h.column("reference").unwrap().str().unwrap().clone();
    let of = |session: &str| {
        (0..h.height()).find(|&i| s.get(i) == Some(session)).and_then(|i| judged_by.get(i)).unwrap().to_string()
    };
    assert_eq!(of("2026-12-06"), "2026-12-01..2026-12-05");
    assert_eq!(of("2026-12-08"), "baseline from 2026-12-07");
    assert_eq!(of("2026-12-12"), "2026-12-07..2026-12-11");
    assert!(root.join("processed/reference-2026-12-01__2026-12-05.json").exists());
    // a rerun keeps the frozen reference
    let before = std::fs::read(root.join("processed/reference.json")).unwrap();
    meta().arg("run").arg(&pipeline).assert().code(0).stdout(predicate::str::contains("0 sessions processed"));
    assert_eq!(std::fs::read(root.join("processed/reference.json")).unwrap(), before);
    // --rebaseline is for nightly pipelines
    meta().args(["run", "pipelines/demo.toml", "--rebaseline", "x"]).assert().code(2);
    // a start that no session reaches (a typo: day 99) is refused, and the reference
    // stays as it was: it would otherwise judge nothing from then on
    meta()
        .arg("run")
        .arg(&pipeline)
        .args(["--rebaseline", "2026-12-99"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--rebaseline 2026-12-99: no session folder"))
        .stderr(predicate::str::contains("the latest:"));
    assert_eq!(std::fs::read(root.join("processed/reference.json")).unwrap(), before);
}

#[test]
fn a_crash_at_any_stage_then_a_rerun_gives_the_uninterrupted_history() {
    let dir = tempfile::tempdir().unwrap();
    let clean = dir.path().join("clean");
    for n in 1..=3 {
        night(&clean, n, 0.0);
    }
    meta().arg("run").arg(nightly_pipeline(&clean)).assert().success();
    let want = history(&clean);
    // the stage at whose start the run dies (META_CRASH_AT=<stage>:<session>): after
    // the ingest (fit), after the fit (report), after the swap (history)
    for point in ["fit", "report", "history"] {
        let root = dir.path().join(point);
        for n in 1..=3 {
            night(&root, n, 0.0);
        }
        let pipeline = nightly_pipeline(&root);
        meta().arg("run").arg(&pipeline).env("META_CRASH_AT", format!("{point}:2026-12-02")).assert().failure();
        assert_eq!(history(&root).height(), 16, "{point}: only night 1 was committed");
        // the dead run's lock died with it: the rerun takes it at once
        meta()
            .arg("run")
            .arg(&pipeline)
            .assert()
            .success()
            .stdout(predicate::str::contains("2 sessions processed, 1 already done"));
        assert!(history(&root).equals_missing(&want), "{point}: history differs from the uninterrupted run");
    }
}

#[test]
fn a_second_run_refuses_while_the_first_holds_the_lock() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    night(root, 1, 0.0);
    std::fs::create_dir_all(root.join("processed")).unwrap();
    // a run in progress holds the OS lock of the lock file
    let path = root.join("processed/.meta-run.lock");
    std::fs::write(&path, "pid 4242, started 1765000000 s after the epoch\n").unwrap();
    let held = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    held.try_lock().unwrap();
    meta()
        .arg("run")
        .arg(nightly_pipeline(root))
        .assert()
        .code(5)
        .stderr(predicate::str::contains("another meta run (pid 4242"));
    assert!(!root.join("processed/history.parquet").exists());
    drop(held);
    // a lock file whose text names a live pid (1) but that no process locks does not
    // lock: the pid-file lock of old kept such a dead run's lock alive
    std::fs::write(&path, "pid=1\nstarted=1765000000\n").unwrap();
    meta().arg("run").arg(nightly_pipeline(root)).assert().success();
}

#[test]
fn a_bad_session_is_a_data_error_and_the_others_go_on() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    night(root, 1, 0.0);
    night(root, 2, 0.0);
    std::fs::write(root.join("raw/2026-12-01/axes.csv"), "").unwrap();
    meta()
        .arg("run")
        .arg(nightly_pipeline(root))
        .assert()
        .code(3)
        .stdout(predicate::str::contains("1 session processed, 0 already done, 1 failed"))
        .stdout(predicate::str::contains("failed: 2026-12-01"));
    assert_eq!(history(root).height(), 16);
}

/// A real kill -9 while the second session is being fitted (its ingest is staged and
/// the fit has begun), then a rerun: the history equals an uninterrupted run's.
#[test]
#[cfg(unix)]
fn kill_9_during_a_fit_then_a_rerun_gives_the_uninterrupted_history() {
    let dir = tempfile::tempdir().unwrap();
    let slow = |root: &Path| -> PathBuf {
        let p = nightly_pipeline(root);
        // enough bootstrap replicates that the fit lasts long enough to be caught
        let text = std::fs::read_to_string(&p).unwrap().replace("bootstrap = 0", "bootstrap = 4000");
        std::fs::write(&p, text).unwrap();
        p
    };
    let clean = dir.path().join("clean");
    let killed = dir.path().join("killed");
    for root in [&clean, &killed] {
        for n in 1..=3 {
            night(root, n, 0.0);
        }
    }
    meta().arg("run").arg(slow(&clean)).assert().success();
    let pipeline = slow(&killed);
    let bin = assert_cmd::cargo::cargo_bin("meta");
    let mut child = std::process::Command::new(&bin)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("run")
        .arg(&pipeline)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let staging = |root: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(root.join("processed"))
            .into_iter()
            .flatten()
            .map(|e| e.unwrap().path())
            .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with(".2026-12-02.partial"))
            .collect()
    };
    let mut waited = 0;
    while !staging(&killed).iter().any(|p| p.join("poses.parquet").exists()) {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before the fit of night 2 could be interrupted");
        std::thread::sleep(std::time::Duration::from_millis(5));
        waited += 1;
        assert!(waited < 60_000, "night 2 was never staged");
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert_eq!(history(&killed).height(), 16, "only night 1 was committed");
    meta()
        .arg("run")
        .arg(&pipeline)
        .assert()
        .success()
        .stdout(predicate::str::contains("2 sessions processed, 1 already done"));
    assert!(history(&killed).equals_missing(&history(&clean)));
    assert!(staging(&killed).is_empty(), "the staging folder is cleaned up: {:?}", staging(&killed));
}
