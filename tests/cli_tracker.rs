//! Unattended sessions: a tracker log and a timed axis log instead of SA exports.

use assert_cmd::Command;
use predicates::prelude::*;
use std::collections::HashMap;
use std::path::Path;

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn simulate(out: &Path, extra: &[&str]) {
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
            "31",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .assert()
        .success();
}

/// pose -> [x y z i j k] of an ingested dataset
fn poses(dir: &Path) -> HashMap<String, Vec<f64>> {
    let df = meta::table::read_parquet(&dir.join("poses.parquet")).unwrap();
    let p = dir.join("poses.parquet");
    let names = meta::table::str_column(&df, "pose", &p).unwrap();
    let cols: Vec<Vec<f64>> =
        ["x", "y", "z", "i", "j", "k"].iter().map(|c| meta::table::f64_column(&df, c, &p).unwrap()).collect();
    names.into_iter().enumerate().map(|(r, n)| (n, cols.iter().map(|c| c[r]).collect())).collect()
}

#[test]
fn a_session_written_both_ways_gives_the_same_poses_within_the_noise() {
    let dir = tempfile::tempdir().unwrap();
    let (sa, tl) = (dir.path().join("raw/sa"), dir.path().join("raw/tl"));
    simulate(&sa, &[]);
    simulate(&tl, &["--tracker-log", "--clock-offset", "-0.4"]);
    let (psa, ptl) = (dir.path().join("p/sa"), dir.path().join("p/tl"));
    meta().arg("ingest").arg(&sa).arg("--out").arg(&psa).assert().success();
    meta()
        .arg("ingest")
        .arg(&tl)
        .arg("--out")
        .arg(&ptl)
        .assert()
        .success()
        .stdout(predicate::str::contains("48 poses").and(predicate::str::contains("0 rejected")));
    let (a, b) = (poses(&psa), poses(&ptl));
    assert_eq!(a.len(), b.len());
    for (name, pa) in &a {
        let pb = &b[name];
        // the window mean of samples with 0.002 mm noise, written to 4 decimals
        for k in 0..3 {
            assert!((pa[k] - pb[k]).abs() < 2e-3, "{name} {k}: {} vs {}", pa[k], pb[k]);
        }
        for k in 3..6 {
            assert!((pa[k] - pb[k]).abs() < 3e-5, "{name} {k}: {} vs {}", pa[k], pb[k]);
        }
    }
    // temperature, pressure, humidity travel into poses.parquet
    let df = meta::table::read_parquet(&ptl.join("poses.parquet")).unwrap();
    let t = meta::table::f64_column(&df, "temperature_c", &ptl.join("poses.parquet")).unwrap();
    assert!(t.iter().all(|v| (19.0..21.0).contains(v)), "{t:?}");
    let h = meta::table::f64_column(&df, "humidity_pct", &ptl.join("poses.parquet")).unwrap();
    assert!(h.iter().all(|v| *v == 41.0));
    // and a wrong clock offset puts every window over the settle motion or the
    // travel: nothing is left, and the error says why
    let wrong = dir.path().join("p/wrong");
    meta()
        .arg("ingest")
        .arg(&tl)
        .arg("--out")
        .arg(&wrong)
        .args(["--clock-offset", "-1.9"])
        .assert()
        .code(3)
        .stderr(
            predicate::str::contains("no dwell window gave a point").and(predicate::str::contains("had not settled")),
        )
        .stderr(predicate::str::contains("check the clock offset"));
}

#[test]
fn beam_breaks_and_unsettled_dwells_are_rejected_with_their_reasons() {
    let m =
        meta::machine::Machine::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/machines/compound5.toml"))
            .unwrap();
    let spec = meta::simulate::SimSpec::paper(&m, m.nominal(), 60, 0, 4);
    let s = meta::simulate::simulate(&m, &spec);
    let t = meta::simulate::tracker_writer::TrackerLogSpec { beam_breaks: 0.08, unsettled: 0.08, ..Default::default() };
    let (files, spoiled) = meta::simulate::tracker_writer::render(&m, &s, &t, 4);
    assert!(spoiled.iter().any(|s| s.1 == "beam break") && spoiled.iter().any(|s| s.1 == "unsettled"), "{spoiled:?}");
    let opts = meta::ingest::tracker_log::TrackerOptions { clock_offset_s: t.clock_offset_s, ..Default::default() };
    let conv = meta::ingest::tracker_log::convert(&files[0].1[..], &files[1].1, &m, &opts).unwrap();
    for (name, why) in &spoiled {
        let r = conv.rejects.iter().find(|b| b.name.as_deref() == Some(name.as_str()));
        let r = r.unwrap_or_else(|| panic!("{name} ({why}) was not rejected"));
        let expect = if *why == "beam break" { "the beam was broken" } else { "had not settled" };
        assert!(r.reason.contains(expect), "{name} ({why}): {}", r.reason);
    }
    assert_eq!(conv.rejects.len(), spoiled.len(), "nothing else is rejected: {:?}", conv.rejects);
    assert_eq!(conv.points.len() + spoiled.len(), s.points.len());
}

#[test]
fn broken_logs_are_data_errors_naming_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let tl = dir.path().join("raw/tl");
    simulate(&tl, &["--tracker-log"]);
    let log = std::fs::read_to_string(tl.join("tracker.log.csv")).unwrap();
    std::fs::write(tl.join("tracker.log.csv"), log.replacen("2026-12-13T22:00:00.250Z", "yesterday", 1)).unwrap();
    meta()
        .arg("ingest")
        .arg(&tl)
        .arg("--out")
        .arg(dir.path().join("p"))
        .assert()
        .code(3)
        .stderr(predicate::str::contains("tracker.log.csv, line 2: time `yesterday` is not an ISO 8601 stamp"));
    assert!(!dir.path().join("p").exists());
}

#[test]
fn the_nightly_history_carries_the_sessions_temperature() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    for n in 1..=2 {
        meta()
            .args([
                "simulate",
                "--truth",
                "pipelines/table3-truth.toml",
                "--identify",
                "30",
                "--verify",
                "6",
                "--tracker-log",
            ])
            .args(["--seed", &n.to_string(), "--out"])
            .arg(root.join(format!("raw/2026-12-0{n}")))
            .assert()
            .success();
    }
    let p = root.join("nightly.toml");
    std::fs::write(
        &p,
        format!(
            "mode = \"nightly\"\nmachine = \"compound5\"\nraw = \"{0}/raw\"\nprocessed = \"{0}/processed\"\nreports = \"{0}/reports\"\nfolds = 0\nbootstrap = 0\n",
            root.display()
        ),
    )
    .unwrap();
    meta().arg("run").arg(&p).assert().success().stdout(predicate::str::contains("2 sessions processed"));
    let h = root.join("processed/history.parquet");
    let df = meta::table::read_parquet(&h).unwrap();
    let t = meta::table::f64_column(&df, "temperature", &h).unwrap();
    assert!(t.iter().all(|v| (19.5..20.5).contains(v)), "{t:?}");
}

/// Rewrite the axis columns of a timed axis log: X in m, Y in cm, A and B in rad.
fn axes_log_in_other_units(text: &str) -> String {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let conv: Vec<(String, f64)> = header
        .iter()
        .map(|h| match *h {
            "X[mm]" => ("X[m]".to_string(), 1e-3),
            "Y[mm]" => ("Y[cm]".to_string(), 0.1),
            "A[deg]" => ("A[rad]".to_string(), std::f64::consts::PI / 180.0),
            "B[deg]" => ("B[rad]".to_string(), std::f64::consts::PI / 180.0),
            other => (other.to_string(), 1.0),
        })
        .collect();
    let mut out = conv.iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(",") + "\n";
    for l in lines {
        let cells: Vec<String> = l
            .split(',')
            .zip(&conv)
            .map(|(v, (_, f))| match v.parse::<f64>() {
                Ok(x) if *f != 1.0 => format!("{:.12}", x * f),
                _ => v.to_string(),
            })
            .collect();
        out += &(cells.join(",") + "\n");
    }
    out
}

#[test]
fn the_axis_units_of_a_timed_axis_log_are_honoured() {
    // Before the fix, X[m] and A[rad] were read as mm and deg: poses 1000x and 57x off, exit 0.
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("raw/a"), dir.path().join("raw/b"));
    simulate(&a, &["--tracker-log"]);
    simulate(&b, &["--tracker-log"]);
    let text = std::fs::read_to_string(b.join("axes.log.csv")).unwrap();
    let other = axes_log_in_other_units(&text);
    assert!(other.starts_with("time,pose,event,X[m],Y[cm],Z[mm],A[rad],B[rad]"), "{}", &other[..80]);
    std::fs::write(b.join("axes.log.csv"), other).unwrap();
    let (pa, pb) = (dir.path().join("p/a"), dir.path().join("p/b"));
    meta().arg("ingest").arg(&a).arg("--out").arg(&pa).assert().success();
    meta().arg("ingest").arg(&b).arg("--out").arg(&pb).assert().success().stdout(predicate::str::contains("48 poses"));
    let joints = |dir: &Path| -> Vec<Vec<f64>> {
        let p = dir.join("poses.parquet");
        let df = meta::table::read_parquet(&p).unwrap();
        ["X", "Y", "Z", "A", "B", "x", "y", "z", "i", "j", "k"]
            .iter()
            .map(|c| meta::table::f64_column(&df, c, &p).unwrap())
            .collect()
    };
    let (ja, jb) = (joints(&pa), joints(&pb));
    for (c, (u, v)) in ja.iter().zip(&jb).enumerate() {
        for (x, y) in u.iter().zip(v) {
            assert!((x - y).abs() < 1e-6, "column {c}: {x} vs {y}");
        }
    }
}
