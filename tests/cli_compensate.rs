//! `meta compensate` as users meet it, on the fitted demo session.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn fitted_demo(out: &Path) {
    meta().args(["ingest", "data/raw/demo", "--out"]).arg(out).assert().success();
    meta().args(["fit", "--folds", "0", "--bootstrap", "0"]).arg(out).assert().success();
}

#[test]
fn commands_and_poses_are_compensated_with_a_grid_table() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("demo");
    fitted_demo(&ds);
    let cmds = dir.path().join("program.csv");
    std::fs::write(&cmds, "X[mm],Y[mm],Z[mm],A[rad],B[deg]\n-100,-200,-50,0.0349,3\n10,0,0,0,0\n-100,-200,x,0,0\n")
        .unwrap();
    meta()
        .arg("compensate")
        .arg(&ds)
        .arg("--targets")
        .arg(&cmds)
        .args(["--grid", "3"])
        .assert()
        .success()
        .stdout(predicate::str::contains(
            "compensated 3 targets (nominal commands): 1 ok, 1 out of an axis' range, 1 unreachable",
        ))
        .stdout(predicate::str::contains("target 2: out of range: "))
        .stdout(predicate::str::contains("grid compensation table: 243 nodes"));
    let csv = std::fs::read_to_string(ds.join("compensated.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with(
            "target,status,target_x,target_y,target_z,target_i,target_j,target_k,X_nominal,X,dX,Y_nominal"
        ),
        "{header}"
    );
    assert!(header.ends_with("position_error_mm,orientation_error_rad"));
    assert!(ds.join("compensated.parquet").exists() && ds.join("compensation_grid.parquet").exists());
    // A[rad] 0.0349 is read as 2 deg
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let col = |name: &str| header.split(',').position(|h| h == name).unwrap();
    let a_nom: f64 = row[col("A_nominal")].parse().unwrap();
    assert!((a_nom - 0.0349f64.to_degrees()).abs() < 1e-9);

    // the same targets as poses: where the nominal model says the program goes
    let poses = dir.path().join("poses.csv");
    let t: Vec<&str> = (2..8).map(|k| row[k]).collect();
    std::fs::write(&poses, format!("x,y,z,i,j,k\n{}\n", t.join(","))).unwrap();
    let out = dir.path().join("out/poses_comp.csv");
    meta()
        .arg("compensate")
        .arg(&ds)
        .arg("--targets")
        .arg(&poses)
        .arg("--out")
        .arg(&out)
        .args(["--grid", "0"])
        .assert()
        .success()
        .stdout(predicate::str::contains("compensated 1 targets (poses): 1 ok"));
    let again = std::fs::read_to_string(&out).unwrap();
    let r2: Vec<&str> = again.lines().nth(1).unwrap().split(',').collect();
    let x_corr = |r: &[&str]| -> f64 { r[col("X")].parse().unwrap() };
    assert!((x_corr(&r2) - x_corr(&row)).abs() < 1e-6, "a pose target and its command give the same correction");
}

#[test]
fn bad_targets_are_data_errors() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("demo");
    fitted_demo(&ds);
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "u,v,w\n1,2,3\n").unwrap();
    meta()
        .arg("compensate")
        .arg(&ds)
        .arg("--targets")
        .arg(&bad)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("the header must have either x,y,z,i,j,k (poses) or"));
    std::fs::write(&bad, "X[furlong],Y,Z,A,B\n1,2,3,4,5\n").unwrap();
    meta()
        .arg("compensate")
        .arg(&ds)
        .arg("--targets")
        .arg(&bad)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("unknown unit `furlong`"));
    meta()
        .arg("compensate")
        .arg(&ds)
        .arg("--targets")
        .arg(dir.path().join("missing.csv"))
        .assert()
        .code(3)
        .stderr(predicate::str::contains("cannot read targets"));
}

#[test]
fn a_grid_that_would_exhaust_the_machine_is_refused_with_its_count() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("demo");
    fitted_demo(&ds);
    let cmds = dir.path().join("program.csv");
    std::fs::write(&cmds, "X,Y,Z,A,B\n-100,-200,-50,2,3\n").unwrap();
    meta()
        .arg("compensate")
        .arg(&ds)
        .arg("--targets")
        .arg(&cmds)
        .args(["--grid", "100"])
        .timeout(std::time::Duration::from_secs(60))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("10000000000 nodes (100^5)"))
        .stderr(predicate::str::contains("use --grid 15 or less"));
}
