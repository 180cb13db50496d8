//! `meta fit` as users meet it, on the committed demo session.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn ingest_demo(out: &Path) {
    meta().args(["ingest", "data/raw/demo", "--out"]).arg(out).assert().success();
}

const OUTPUTS: [&str; 6] =
    ["params.parquet", "correlation.parquet", "residuals.parquet", "cv.parquet", "bootstrap.parquet", "fit.json"];

#[test]
fn demo_fit_reaches_the_simulations_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ingest_demo(&out);
    meta()
        .arg("fit")
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("identified 16 parameters from 100 poses: converged"))
        .stdout(predicate::str::contains("verification on 20 poses: position error"))
        .stdout(predicate::str::contains("cross-validation (5 folds, 5 converged)"))
        .stdout(predicate::str::contains("bootstrap: 1000 of 1000 replicates converged"));
    for f in OUTPUTS {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("fit.json")).unwrap()).unwrap();
    let v = &fit["verification"];
    let (before, after) =
        (v["before"]["position_mean"].as_f64().unwrap(), v["after"]["position_mean"].as_f64().unwrap());
    // model.md: about 0.22 mm before and 0.08 mm after (the noise of the sigmas), 20 poses
    assert!((0.18..0.26).contains(&before), "before {before}");
    assert!((0.06..0.11).contains(&after), "after {after}");
    let red = fit["reduced_chi2"].as_f64().unwrap();
    assert!((0.8..1.25).contains(&red), "reduced chi2 {red}");
    assert_eq!(fit["table4"], serde_json::Value::Null);
    assert_eq!(v["table4"].as_array().unwrap().len(), 16);
    assert_eq!(fit["settings"]["folds"], 5);
    assert_eq!(fit["inputs"].as_array().unwrap().len(), 4, "points.txt, axes.csv, poses.parquet, machine");
}

#[test]
fn the_frame_fitted_with_the_model_verifies_as_the_first_joint_frame_does() {
    // --frame fit: the poses stay in the tracker's coordinates, a base frame link is
    // added to compound5 and identified with it; the sigmas along the machine's axes
    // are weighed along the registered base axes (else the reduced chi2 is 1.56)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    meta()
        .args(["ingest", "data/raw/demo", "--frame", "fit", "--out"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("frame fit (in tracker coordinates"))
        .stderr(predicate::str::contains("one was added (base_x .. base_rz"));
    let first_joint = dir.path().join("first-joint");
    ingest_demo(&first_joint);
    meta().arg("fit").arg(&first_joint).args(["--folds", "0", "--bootstrap", "0"]).assert().success();
    let after = |d: &Path| -> f64 {
        let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("fit.json")).unwrap()).unwrap();
        fit["verification"]["after"]["position_mean"].as_f64().unwrap()
    };
    meta()
        .arg("fit")
        .arg(&out)
        .args(["--folds", "0", "--bootstrap", "0"])
        .assert()
        .success()
        .stdout(predicate::str::contains("identified 18 parameters from 100 poses: converged"))
        // the base frame stays free, and what it makes redundant in the chain is held at
        // nominal (a constant: a base parameter held at each night's registered start
        // would move the chain's parameters with that night's noise)
        .stdout(predicate::str::contains("theta1, theta4, alpha5, theta5 held at the start"));
    // the machine it was ingested with is still accepted (a pipeline names it)
    meta()
        .arg("fit")
        .arg(&out)
        .args(["--machine", "compound5", "--folds", "0", "--bootstrap", "0"])
        .assert()
        .success()
        .stdout(predicate::str::contains("identified 18 parameters"));
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("fit.json")).unwrap()).unwrap();
    let red = fit["reduced_chi2"].as_f64().unwrap();
    assert!((0.9..1.1).contains(&red), "reduced chi2 {red}");
    // both constructions reach the noise floor of the simulated tracker, together
    let (fit_after, fj_after) = (after(&out), after(&first_joint));
    assert!(fit_after < 0.12 && (fit_after / fj_after - 1.0).abs() < 0.1, "fit {fit_after}, first-joint {fj_after}");
    // the frame's share is in the covariance: std_frame is zero
    let path = out.join("params.parquet");
    let params = meta::table::read_parquet(&path).unwrap();
    let std_frame = meta::table::f64_column(&params, "std_frame", &path).unwrap();
    assert_eq!(std_frame, vec![0.0; 18]);
}

#[test]
fn outputs_are_the_same_for_one_or_two_threads_and_on_a_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ingest_demo(&out);
    let run = |threads: &str| -> Vec<Vec<u8>> {
        meta()
            .env("RAYON_NUM_THREADS", threads)
            .args(["fit", "--bootstrap", "100", "--folds", "4", "--seed", "9"])
            .arg(&out)
            .assert()
            .success();
        OUTPUTS.iter().map(|f| std::fs::read(out.join(f)).unwrap()).collect()
    };
    let one = run("1");
    let two = run("2");
    let again = run("2");
    for ((f, a), (b, c)) in OUTPUTS.iter().zip(&one).zip(two.iter().zip(&again)) {
        assert!(a == b, "{f} differs between 1 and 2 threads");
        assert!(b == c, "{f} differs between two runs");
    }
}

#[test]
fn folds_and_bootstrap_can_be_switched_off() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ingest_demo(&out);
    meta()
        .args(["fit", "--folds", "0", "--bootstrap", "0"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("cross-validation").not())
        .stdout(predicate::str::contains("bootstrap:").not());
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("fit.json")).unwrap()).unwrap();
    assert!(fit["cv"].is_null() && fit["bootstrap"].is_null());
}

#[test]
fn bad_datasets_and_settings_are_data_errors_with_a_remedy() {
    let dir = tempfile::tempdir().unwrap();
    meta().arg("fit").arg(dir.path().join("nothing")).assert().code(3).stderr(
        predicate::str::contains("poses.parquet").and(predicate::str::contains("run the stage that writes it")),
    );
    let out = dir.path().join("demo");
    ingest_demo(&out);
    // bad flag values are usage errors (exit 2), refused before anything runs
    meta()
        .args(["fit", "--folds", "1"])
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("1 fold leaves nothing to train on"));
    meta().args(["fit", "--folds=-3"]).arg(&out).assert().code(2);
    meta()
        .args(["fit", "--sigma", "0.03,0.07,0,0.0003,0.0005,0.0001"])
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("every sigma must be a positive number"));
    meta().args(["fit", "--sigma", "1,2"]).arg(&out).assert().code(2);
    meta()
        .args(["fit", "--fix", "nope"])
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--fix: machine compound5 has no parameter `nope`"));
    std::fs::write(out.join("poses.parquet"), b"not parquet").unwrap();
    meta().arg("fit").arg(&out).assert().code(3).stderr(predicate::str::contains("not a readable parquet file"));
}

#[test]
fn the_dataset_knows_its_machine_and_refuses_another() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ingest_demo(&out);
    assert!(out.join("machine.toml").exists(), "ingest keeps the machine with the dataset");
    // the same machine named explicitly is fine
    meta()
        .args(["fit", "--folds", "0", "--bootstrap", "0", "--machine", "pipelines/machines/compound5.toml"])
        .arg(&out)
        .assert()
        .success();
    // another machine is refused (it used to be fitted silently as compound5)
    let other = dir.path().join("other.toml");
    let text = std::fs::read_to_string("pipelines/machines/compound5.toml")
        .unwrap()
        .replace("nominal = 205.51", "nominal = 205.0");
    std::fs::write(&other, text).unwrap();
    meta()
        .args(["fit", "--folds", "0", "--bootstrap", "0", "--machine"])
        .arg(&other)
        .arg(&out)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("was ingested with machine `compound5`"))
        .stderr(predicate::str::contains("leave out --machine"));
}

#[test]
fn a_renamed_field_of_frame_json_is_a_data_error_naming_the_file() {
    // Before the typed reading, a renamed straightness_rms_mm silently switched off
    // the frame-uncertainty propagation.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ingest_demo(&out);
    let frame = std::fs::read_to_string(out.join("frame.json")).unwrap();
    std::fs::write(out.join("frame.json"), frame.replace("straightness_rms_mm", "rms")).unwrap();
    meta()
        .args(["fit", "--folds", "0", "--bootstrap", "0"])
        .arg(&out)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("frame.json"))
        .stderr(predicate::str::contains("straightness_rms_mm"));
    // a file of another schema says so
    std::fs::write(out.join("frame.json"), frame.replace("\"schema\": 3", "\"schema\": 1")).unwrap();
    meta()
        .args(["fit", "--folds", "0", "--bootstrap", "0"])
        .arg(&out)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("written by another version of meta"));
}

#[test]
fn errors_say_their_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = meta().arg("fit").arg(dir.path().join("nothing")).assert().code(3).get_output().stderr.clone();
    let text = String::from_utf8_lossy(&out);
    let line = text.lines().find(|l| l.starts_with("error:")).unwrap_or_default().to_string();
    assert_eq!(line.matches("no such file").count(), 1, "{line}");
}
