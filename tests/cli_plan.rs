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

#[test]
fn a_target_std_finds_the_fewest_poses_and_a_program_the_machine_runs() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("target.toml");
    std::fs::write(&target, "# 1.2 times what 100 random poses give\nratio = 1.2\nrandom = 100\n").unwrap();
    let out = dir.path().join("fewest");
    meta()
        .args(["plan", "--candidates", "2000", "--verify", "5", "--nc", "--target-std"])
        .arg(&target)
        .arg("--out")
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("the fewest poses that meet the target (1.2 times the predicted std"))
        .stdout(predicate::str::contains("plan.nc"));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("plan.json")).unwrap()).unwrap();
    let n = json["poses"].as_u64().unwrap();
    assert!(json["planned_max_ratio"].as_f64().unwrap() <= 1.0);
    // one pose fewer was tried and fell short
    let search = json["search"].as_array().unwrap();
    let short = search.iter().find(|s| s["poses"].as_u64() == Some(n - 1)).expect("n - 1 tried");
    assert!(short["max_ratio"].as_f64().unwrap() > 1.0, "{search:?}");
    assert!(json["curve"].as_array().unwrap().len() > 5);
    // plan.parquet: the rows of plan.csv, in order
    let path = out.join("plan.parquet");
    let df = meta::table::read_parquet(&path).unwrap();
    assert_eq!(df.height() as u64, n + 5);
    let poses = meta::table::str_column(&df, "pose", &path).unwrap();
    assert_eq!((poses[0].as_str(), poses[n as usize].as_str()), ("P001", "V001"));
    assert!(meta::table::f64_column(&df, "X[mm]", &path).is_ok());
    // plan.nc: a move and a dwell per pose, the retraction and its dwell, the end
    let nc = std::fs::read_to_string(out.join("plan.nc")).unwrap();
    let count = |w: &str| nc.lines().filter(|l| l.starts_with(w)).count() as u64;
    assert_eq!(count("G53 G1 "), 2 * (n + 5), "{nc}");
    assert_eq!(count("G4 P3"), 2 * (n + 5));
    assert!(nc.contains("(P001' retracted 150 mm)") && nc.trim_end().ends_with('%'));
    // no --nc: an earlier program does not stay behind
    meta().args(["plan", "--poses", "20", "--candidates", "500", "--out"]).arg(&out).assert().success();
    assert!(!out.join("plan.nc").exists());
}

#[test]
fn bad_targets_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p");
    let target = |text: &str| {
        let path = dir.path().join("t.toml");
        std::fs::write(&path, text).unwrap();
        let mut c = meta();
        c.args(["plan", "--candidates", "500", "--verify", "5", "--target-std"]).arg(&path).arg("--out").arg(&out);
        c.assert()
    };
    target("[std]\nL1 = 1e-9\n").code(3).stderr(predicate::str::contains("no plan of up to"));
    target("[std]\nL9 = 0.01\n").code(3).stderr(predicate::str::contains("the target names L9"));
    target("[std]\nL1 = -1\n").code(3).stderr(predicate::str::contains("give a positive std"));
    target("ratio = 1\n[std]\nL1 = 1\n").code(3).stderr(predicate::str::contains("not both"));
    target("colour = 3\n").code(3).stderr(predicate::str::contains("t.toml"));
    // plan.nc's retraction by the linear axes leaves every candidate's range
    meta()
        .args(["plan", "--poses", "10", "--candidates", "500", "--nc", "--retract", "5000", "--out"])
        .arg(&out)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("none of the 500 candidates can be measured by plan.nc"));
    // neither --poses nor --target-std
    meta().args(["plan", "--out"]).arg(&out).assert().code(2);
    // plan.nc needs G-code axes
    meta()
        .args([
            "plan",
            "--machine",
            "ur10",
            "--poses",
            "30",
            "--positions-only",
            "--candidates",
            "500",
            "--nc",
            "--out",
        ])
        .arg(&out)
        .assert()
        .code(3)
        .stderr(predicate::str::contains("is not a G-code axis"));
}

#[test]
fn a_plan_pipeline_plans_and_reports_and_meta_report_draws_a_plan() {
    let dir = tempfile::tempdir().unwrap();
    let pipelines = dir.path().join("pipelines");
    std::fs::create_dir_all(&pipelines).unwrap();
    std::fs::write(
        pipelines.join("plan.toml"),
        "mode = \"plan\"\nmachine = \"compound5\"\n[plan]\nposes = 30\ncandidates = 1000\nverify = 5\nnc = true\n",
    )
    .unwrap();
    meta()
        .arg("run")
        .arg(pipelines.join("plan.toml"))
        .assert()
        .success()
        .stdout(predicate::str::contains("planned 30 poses of compound5"))
        .stdout(predicate::str::contains("report: "));
    let plan = dir.path().join("data/plans/compound5");
    for f in ["plan.csv", "plan.parquet", "plan.json", "plan.nc"] {
        assert!(plan.join(f).is_file(), "{f}");
    }
    let report = dir.path().join("reports/plan-compound5/plan");
    for f in ["plan.md", "plan.html", "figures/plan_std.png", "figures/plan_std.svg", "figures/plan_curve.svg"] {
        assert!(report.join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(report.join("plan.md")).unwrap();
    assert!(md.contains("# Plan: compound5, 30 poses") && md.contains("| L4 |"), "{md}");
    // meta report on the plan folder draws the same figures
    let again = dir.path().join("again");
    meta()
        .arg("report")
        .arg(&plan)
        .arg("--out")
        .arg(&again)
        .assert()
        .success()
        .stdout(predicate::str::contains("plan.md"));
    assert!(again.join("plan/figures/plan_curve.png").is_file());
    // a plan stage without poses or target, and a session pipeline without raw
    std::fs::write(pipelines.join("bad.toml"), "mode = \"plan\"\nmachine = \"compound5\"\n").unwrap();
    meta()
        .arg("run")
        .arg(pipelines.join("bad.toml"))
        .assert()
        .code(3)
        .stderr(predicate::str::contains("[plan] needs `poses`"));
    std::fs::write(pipelines.join("raw.toml"), "mode = \"single\"\nmachine = \"compound5\"\n").unwrap();
    meta().arg("run").arg(pipelines.join("raw.toml")).assert().code(3).stderr(predicate::str::contains("no `raw`"));
}

/// plan.json is read back typed: a damaged one, or one of another version, is a data
/// error (exit 3) that names the file and says to plan again; the plan read back is
/// the plan written.
#[test]
fn a_damaged_plan_json_is_a_data_error_that_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plan");
    meta().args(["plan", "--poses", "20", "--candidates", "500", "--out"]).arg(&out).assert().success();
    let path = out.join("plan.json");
    let plan = meta::plan::output::PlanJson::read(&path).unwrap();
    assert_eq!((plan.poses, plan.criterion), (20, meta::plan::Criterion::Minimax));
    assert_eq!(plan.parameters.len(), plan.planned_std.len());
    let report = dir.path().join("report");
    meta().arg("report").arg(&out).arg("--out").arg(&report).assert().success();
    let text = std::fs::read_to_string(&path).unwrap();
    for (what, damaged) in [
        ("a cut file", text[..text.len() / 2].to_string()),
        ("a number as text", text.replacen("\"poses\": 20", "\"poses\": \"twenty\"", 1)),
        ("another version", text.replacen("\"schema\": ", "\"schema\": 1", 1)),
        ("not JSON", "plan".to_string()),
    ] {
        std::fs::write(&path, damaged).unwrap();
        meta()
            .arg("report")
            .arg(&out)
            .arg("--out")
            .arg(&report)
            .assert()
            .code(3)
            .stderr(predicate::str::contains("plan.json"))
            .stderr(predicate::str::contains("meta plan` again").or(predicate::str::contains("plan again")))
            .stderr(predicate::str::contains("panicked").not());
        let _ = what;
    }
}
