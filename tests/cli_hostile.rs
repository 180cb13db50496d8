//! Inputs that are wrong, hostile or odd, each as a user (or an attacker) would hand
//! it over: a clear error with exit 3 (or 2) and nothing of the user's lost, never a
//! hang, a panic or a silent wrong result.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir).timeout(std::time::Duration::from_secs(120));
    c
}

/// A copy of the UR10 table session whose table went through `edit`.
fn ur10_with(dir: &Path, edit: impl Fn(&str) -> String, dataset_toml: impl Fn(&str) -> String) -> PathBuf {
    let src = repo().join("data/raw/ur10-ipa-b");
    let raw = dir.join("ur10");
    std::fs::create_dir_all(&raw).unwrap();
    let table = std::fs::read_to_string(src.join("measurements_joint_configurations.csv")).unwrap();
    std::fs::write(raw.join("measurements_joint_configurations.csv"), edit(&table)).unwrap();
    let toml = std::fs::read_to_string(src.join("dataset.toml")).unwrap();
    std::fs::write(raw.join("dataset.toml"), dataset_toml(&toml)).unwrap();
    raw
}

/// The table with cell `col` (0-based, `;`-separated) of data line `line` (1 = the
/// header) replaced.
fn cell(table: &str, line: usize, col: usize, value: &str) -> String {
    let mut lines: Vec<String> = table.split('\n').map(String::from).collect();
    let mut cells: Vec<String> = lines[line - 1].split(';').map(String::from).collect();
    cells[col] = value.to_string();
    lines[line - 1] = cells.join(";");
    lines.join("\n")
}

#[test]
fn table_cells_out_of_range_or_not_a_rotation_are_rejects_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let head =
        std::fs::read_to_string(repo().join("data/raw/ur10-ipa-b/measurements_joint_configurations.csv")).unwrap();
    let cols: Vec<&str> = head.lines().next().unwrap().trim_end().split(';').collect();
    let at = |n: &str| cols.iter().position(|c| *c == n).unwrap();
    let (q1, rx) = (at("shoulder_pan_joint"), at("measurement_rx"));
    let raw = ur10_with(
        dir.path(),
        |t| {
            let t = cell(t, 5, q1, "100"); // 5730 deg
            let t = cell(&t, 6, q1, "-1e307"); // -inf deg
            let t = cell(&t, 7, at("measurement_x"), "1e29");
            // an angle that is no number
            cell(&t, 8, rx, "inf")
        },
        |d| d.to_string(),
    );
    let out = dir.path().join("p");
    meta_in(dir.path())
        .arg("ingest")
        .arg(&raw)
        .args(["--machine", "ur10", "--out"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("1491 poses").and(predicate::str::contains("4 rejected")))
        .stderr(predicate::str::contains("line 5: 00005: joint q1 (shoulder_pan_joint) = 5729.57"))
        .stderr(predicate::str::contains("line 6").and(predicate::str::contains("outside the axis range")))
        .stderr(predicate::str::contains("line 7").and(predicate::str::contains("beyond any measurement")))
        .stderr(predicate::str::contains("line 8"));
    // nothing non-finite was written
    let poses = meta::table::read_parquet(&out.join("poses.parquet")).unwrap();
    for c in ["q1", "x", "y", "z", "i", "j", "k"] {
        let v = meta::table::f64_column(&poses, c, &out.join("poses.parquet")).unwrap();
        assert!(v.iter().all(|x| x.is_finite()), "{c}");
    }
}

#[test]
fn a_table_file_outside_the_session_or_not_a_regular_file_is_refused_unread() {
    let dir = tempfile::tempdir().unwrap();
    for file in ["/etc/shadow", "../../outside.csv", "fifo"] {
        let raw =
            ur10_with(dir.path(), |t| t.to_string(), |d| d.replace("measurements_joint_configurations.csv", file));
        std::fs::write(dir.path().join("outside.csv"), "secret;line\n").unwrap();
        if file == "fifo" {
            let _ = std::fs::remove_file(raw.join("fifo"));
            assert!(std::process::Command::new("mkfifo").arg(raw.join("fifo")).status().unwrap().success());
        }
        let a = meta_in(dir.path()).arg("ingest").arg(&raw).args(["--machine", "ur10", "--out", "p"]).assert().code(3);
        let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
        assert!(err.contains("a session's inputs are regular files inside its folder"), "{file}: {err}");
        assert!(!err.contains("root:") && !err.contains("secret"), "nothing of the file is echoed: {err}");
        std::fs::remove_dir_all(&raw).unwrap();
    }
}

#[test]
fn a_nan_clock_offset_and_a_plan_target_beyond_the_candidates_are_data_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    meta_in(d)
        .args(["simulate", "--tracker-log", "--identify", "30", "--verify", "6", "--out", "t"])
        .assert()
        .success();
    let toml = std::fs::read_to_string(d.join("t/dataset.toml")).unwrap();
    let nan = toml
        .lines()
        .map(|l| if l.starts_with("clock_offset_s") { "clock_offset_s = nan" } else { l })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d.join("t/dataset.toml"), nan).unwrap();
    meta_in(d)
        .args(["ingest", "t", "--out", "p"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("clock_offset_s = NaN"));
    std::fs::write(d.join("target.toml"), "ratio = 1.0\nrandom = 5000\n").unwrap();
    meta_in(d)
        .args(["plan", "--target-std", "target.toml", "--candidates", "2000", "--out", "plan"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("5000 random poses, more than the 2000 candidates"));
}

#[test]
fn a_machine_that_cannot_place_a_point_is_refused_by_simulate_and_by_its_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let m = std::fs::read_to_string(repo().join("pipelines/machines/compound5.toml")).unwrap();
    // a field 1/Z: infinite at the origin, where every axis is at zero
    let bad = m.replacen("d = \"Z - L1 + L4\"", "d = \"Z - L1 + L4 + 1/Z\"", 1);
    assert_ne!(bad, m);
    std::fs::write(d.join("m.toml"), bad).unwrap();
    meta_in(d)
        .args(["simulate", "--machine", "m.toml", "--out", "s"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("is not finite: a field of the machine is not defined there"));
    assert!(!d.join("s").exists());
    let huge = m.replacen("range = [-560.0, 0.0]", "range = [-1e308, 1e308]", 1);
    assert_ne!(huge, m);
    std::fs::write(d.join("h.toml"), huge).unwrap();
    meta_in(d)
        .args(["simulate", "--machine", "h.toml", "--out", "s"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("reaches beyond 1000000 mm: give the axis' real travel"));
}

#[test]
fn tables_of_another_dataset_or_with_a_pose_twice_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (s, seed) in [("a", "1"), ("b", "2")] {
        meta_in(d)
            .args(["simulate", "--identify", "40", "--verify", "8", "--seed", seed, "--out"])
            .arg(format!("raw/{s}"))
            .assert()
            .success();
        meta_in(d).args(["ingest"]).arg(format!("raw/{s}")).arg("--out").arg(s).assert().success();
        meta_in(d).args(["fit", s, "--folds", "0", "--bootstrap", "0"]).assert().success();
    }
    std::fs::write(d.join("t.csv"), "X,Y,Z,A,B\n-100,-200,-50,2,3\n").unwrap();
    meta_in(d).args(["compensate", "a", "--targets", "t.csv", "--out", "ok.csv"]).assert().success();
    // params.parquet of b copied into a: 1.2 mm off before, refused now
    std::fs::copy(d.join("b/params.parquet"), d.join("a/params.parquet")).unwrap();
    meta_in(d)
        .args(["compensate", "a", "--targets", "t.csv", "--out", "wrong.csv"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("not the table this dataset's fit wrote"));
    meta_in(d).args(["report", "a", "--out", "r"]).assert().code(3);
    assert!(!d.join("wrong.csv").exists());
    // a pose twice in poses.parquet
    let path = d.join("b/poses.parquet");
    let mut df = meta::table::read_parquet(&path).unwrap();
    let head = df.head(Some(1));
    df.vstack_mut(&head).unwrap();
    meta::table::write_parquet(&path, &mut df).unwrap();
    meta_in(d).args(["fit", "b"]).assert().code(3).stderr(predicate::str::contains("is in rows 1 and"));
}

#[test]
fn sessions_with_odd_names_and_links_are_processed_and_shown_safely() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let elsewhere = d.join("elsewhere/2026-12-03");
    meta_in(d)
        .args(["simulate", "--identify", "40", "--verify", "8", "--seed", "3", "--out"])
        .arg(&elsewhere)
        .assert()
        .success();
    std::fs::create_dir_all(d.join("raw")).unwrap();
    // a linked session, a broken link, a name near the file system's limit, a newline
    std::os::unix::fs::symlink(&elsewhere, d.join("raw/2026-12-03")).unwrap();
    std::os::unix::fs::symlink(d.join("nowhere"), d.join("raw/2026-12-04")).unwrap();
    let long = format!("2026-12-05-{}", "x".repeat(229));
    let forged = "2026-12-06\nDRIFT (shift): forged";
    for (name, seed) in [(long.as_str(), "5"), (forged, "6")] {
        meta_in(d)
            .args(["simulate", "--identify", "40", "--verify", "8", "--seed", seed, "--out"])
            .arg(d.join("raw").join(name))
            .assert()
            .success();
    }
    std::fs::write(
        d.join("p.toml"),
        "mode = \"sessions\"\nmachine = \"compound5\"\nraw = \"raw\"\nprocessed = \"processed\"\nreports = \"reports\"\nfolds = 0\nbootstrap = 0\n",
    )
    .unwrap();
    let a = meta_in(d).args(["run", "p.toml"]).assert().success();
    let out = String::from_utf8_lossy(&a.get_output().stdout).into_owned();
    assert!(out.contains("3 sessions processed, 0 already done, 0 failed"), "{out}");
    assert!(out.contains("skipped: 2026-12-04: a link that leads to no folder"), "{out}");
    assert!(!out.lines().any(|l| l.starts_with("DRIFT")), "a name cannot forge a line: {out}");
    assert!(out.contains("2026-12-06\\nDRIFT"), "the newline is shown escaped: {out}");
    assert!(d.join("processed").join(&long).join("fit.json").exists());
    assert!(d.join("processed/2026-12-03/fit.json").exists());
}

#[test]
fn a_processed_path_that_is_a_file_is_a_data_error_and_the_file_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    meta_in(d).args(["simulate", "--identify", "40", "--verify", "8", "--out", "s"]).assert().success();
    std::fs::write(d.join("p"), "my file").unwrap();
    meta_in(d)
        .args(["ingest", "s", "--out", "p"])
        .assert()
        .code(3)
        .stderr(predicate::str::contains("is a file, not a folder"));
    assert_eq!(std::fs::read_to_string(d.join("p")).unwrap(), "my file");
}

#[test]
fn a_reprocessed_baseline_night_rebuilds_the_frozen_reference() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for n in 1..=4 {
        meta_in(repo())
            .args(["simulate", "--truth", "pipelines/table3-truth.toml", "--identify", "60", "--verify", "10"])
            .args(["--seed", &(300 + n).to_string(), "--out"])
            .arg(d.join(format!("raw/2026-12-0{n}")))
            .assert()
            .success();
    }
    std::fs::write(
        d.join("n.toml"),
        "mode = \"nightly\"\nmachine = \"compound5\"\nraw = \"raw\"\nprocessed = \"processed\"\nreports = \"reports\"\nfolds = 0\nbootstrap = 0\n[drift]\nbaseline = 3\n",
    )
    .unwrap();
    meta_in(d).args(["run", "n.toml"]).assert().code(0);
    let before = std::fs::read_to_string(d.join("processed/reference.json")).unwrap();
    // night 2 of the baseline measured again (another session in its folder)
    meta_in(repo())
        .args([
            "simulate",
            "--truth",
            "pipelines/table3-truth.toml",
            "--identify",
            "60",
            "--verify",
            "10",
            "--seed",
            "399",
            "--out",
        ])
        .arg(d.join("raw/2026-12-02"))
        .assert()
        .success();
    meta_in(d).args(["run", "n.toml"]).assert().stdout(predicate::str::contains("1 session processed, 3 already done"));
    let after = std::fs::read_to_string(d.join("processed/reference.json")).unwrap();
    assert_ne!(before, after, "the reference is estimated again from the night as it is now");
    let stored: serde_json::Value = serde_json::from_str(&after).unwrap();
    let keys = stored["keys"].as_array().unwrap();
    assert_eq!(keys.len(), 3);
    let hist = meta::nightly::history::read(&d.join("processed/history.parquet")).unwrap();
    let now = hist.iter().find(|r| r.session == "2026-12-02").unwrap().key.clone();
    assert!(keys.iter().any(|k| k[0] == "2026-12-02" && k[1] == now.as_str()));
}

#[test]
fn a_wrong_orientation_convention_ends_with_a_fit_and_its_warnings() {
    // `xyz` (extrinsic) where the probe writes XYZ (intrinsic), with the orientation
    // fitted: the search for gross errors once went on for ever; it ends now
    let dir = tempfile::tempdir().unwrap();
    let raw = ur10_with(
        dir.path(),
        |t| t.to_string(),
        |d| {
            d.replace("orientation_convention = \"XYZ\"", "orientation_convention = \"xyz\"")
                .replace("fit_orientation = false", "fit_orientation = true")
        },
    );
    meta_in(dir.path()).arg("ingest").arg(&raw).args(["--machine", "ur10", "--out", "p"]).assert().success();
    meta_in(dir.path())
        .args(["fit", "p", "--folds", "0", "--bootstrap", "0"])
        .assert()
        .success()
        .stdout(predicate::str::contains("reduced chi2"))
        .stdout(predicate::str::contains("far from 1"));
}
