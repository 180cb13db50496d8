//! The standards' test sessions end to end: `meta plan` and `meta simulate` write the
//! ISO 9283 cube cycles and the ISO 230-2 runs, ingest holds them for verification,
//! the fit computes their figures and the report names them. Checked against the
//! simulated machine's known repeatability and lost motion.

use assert_cmd::Command;
use std::path::Path;

fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir);
    c
}

fn stdout(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stdout).into_owned()
}

fn stderr(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stderr).into_owned()
}

#[test]
fn a_simulated_machine_s_repeatability_and_lost_motion_come_back_in_the_standards_figures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let truth = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/table3-truth.toml");
    // a quiet tracker (1 µm) so that the machine's own behaviour dominates: it repeats
    // to 10 µm (1 sigma, every direction) and loses 20 µm on reversing X
    let sim = meta_in(d)
        .args(["simulate", "--out", "raw", "--seed", "4", "--noise", "0.001", "--iso9283", "30", "--iso230-2", "X"])
        .args(["--repeatability", "0.01", "--reversal", "0.02", "--iso-targets", "6"])
        .arg("--truth")
        .arg(&truth)
        .assert()
        .success();
    assert!(stdout(&sim).contains("+ 210 ISO test poses"), "{}", stdout(&sim));
    let ing = meta_in(d).args(["ingest", "raw", "--out", "ds"]).assert().success();
    assert!(stdout(&ing).contains("100 identify, 230 verify"), "{}", stdout(&ing));
    let fit = meta_in(d).args(["fit", "ds", "--folds", "0", "--bootstrap", "0"]).assert().success();
    let said = stdout(&fit);
    assert!(
        said.contains("ISO 9283 (5 poses): AP") && said.contains("ISO 230-2 axis X (6 targets, 5 runs): A"),
        "{said}"
    );
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("ds/fit.json")).unwrap()).unwrap();

    // ISO 9283: RP of an isotropic normal scatter sigma is l̄ + 3 S_l with l Maxwell
    // distributed: 1.596 sigma + 3 x 0.673 sigma = 3.61 sigma (36 µm); 30 cycles fix
    // it to about 0.3 sigma
    let s = &json["iso9283"];
    assert_eq!(s["poses"].as_array().unwrap().len(), 5, "{s}");
    for p in s["poses"].as_array().unwrap() {
        assert_eq!(p["cycles"], 30);
        let rp = p["rp_mm"].as_f64().unwrap();
        assert!((0.026..0.046).contains(&rp), "{p}");
    }
    // the tool axis measured: the orientation figures too, per angle
    for p in s["poses"].as_array().unwrap() {
        let o = &p["orientation"];
        assert!(o["rp_rad"].as_array().unwrap().iter().all(|v| v.as_f64().unwrap() >= 0.0), "{p}");
        assert_eq!(o["ap_after_rad"].as_array().unwrap().len(), 3, "{p}");
    }
    // the calibration removes the Table 3 errors from the commanded poses
    let (before, after) = (s["ap_before_mm"].as_f64().unwrap(), s["ap_after_mm"].as_f64().unwrap());
    assert!(after < 0.5 * before && after < 0.02, "AP {before} -> {after}");

    // ISO 230-2: the mean reversal value is the lost motion (each B_i from 5 runs each
    // way: its standard error about 6 µm, B̄ over 6 targets about 3 µm)
    let x = &json["iso230_2"][0];
    assert_eq!((x["axis"].as_str(), x["targets"].as_u64(), x["runs"].as_u64()), (Some("X"), Some(6), Some(5)));
    let b_mean = x["after"]["b_mean"].as_f64().unwrap();
    assert!((b_mean - 0.02).abs() < 0.012, "B̄ {b_mean}: {x}");
    // R: about 4 s (s the 10 µm scatter along X) plus the reversal
    let r = x["after"]["r"].as_f64().unwrap();
    assert!((0.03..0.12).contains(&r), "R {r}");
    assert!(x["after"]["a"].as_f64().unwrap() >= x["after"]["e"].as_f64().unwrap());
    let _ = fit;

    // the standards' figures toleranced: loose, tight, and on a session without them
    let quick = ["fit", "ds", "--folds", "0", "--bootstrap", "0", "--tolerance"];
    let ok = meta_in(d).args(quick).arg("iso9283_ap=0.5,iso9283_rp=0.5,iso230_a=0.5").assert().code(0);
    let said = stdout(&ok);
    assert!(said.contains("CONFORMS") && said.contains("ISO 9283 AP") && said.contains("ISO 230-2 A"), "{said}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("ds/fit.json")).unwrap()).unwrap();
    let figures = json["conformity"]["figures"].as_array().unwrap();
    assert_eq!(figures.len(), 3, "{figures:?}");
    assert!(figures.iter().all(|f| f["U_mm"].as_f64().unwrap() > 0.0), "{figures:?}");
    let tight = meta_in(d).args(quick).arg("iso9283_rp=0.005").assert().code(6);
    assert!(stdout(&tight).contains("DOES NOT CONFORM"), "{}", stdout(&tight));
    meta_in(d).args(["simulate", "--out", "plain", "--seed", "1"]).assert().success();
    meta_in(d).args(["ingest", "plain", "--out", "plain-ds"]).assert().success();
    let none = meta_in(d)
        .args(["fit", "plain-ds", "--folds", "0", "--bootstrap", "0", "--tolerance", "iso9283_ap=0.1"])
        .assert()
        .code(3);
    assert!(stderr(&none).contains("ISO 9283 test poses") && stderr(&none).contains("--iso9283"), "{}", stderr(&none));

    let rep = meta_in(d).args(["report", "ds", "--out", "rep"]).assert().success();
    let md = std::fs::read_to_string(d.join("rep/report.md")).unwrap();
    for words in
        ["ISO 9283: pose accuracy AP", "pose repeatability RP", "ISO 230-2, axis X: A", "B̄ (mean reversal value)"]
    {
        assert!(md.contains(words), "`{words}` not in the report\n{}", stdout(&rep));
    }
}

#[test]
fn plan_writes_the_test_poses_and_ingest_holds_them_for_verification() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = meta_in(d).args(["plan", "--iso9283", "30", "--iso230-2", "Y", "--out", "plan"]).assert().success();
    assert!(stdout(&out).contains("150 test poses"), "{}", stdout(&out));
    let cube = std::fs::read_to_string(d.join("plan/iso9283.csv")).unwrap();
    let lines: Vec<&str> = cube.lines().collect();
    assert_eq!(lines.len(), 151, "a header and 150 poses");
    assert!(lines[1].starts_with("P1-c01,") && lines[150].starts_with("P5-c30,"), "{}", lines[1]);
    assert!(lines[1..].iter().all(|l| l.ends_with(",verify")), "{}", lines[1]);
    let runs = std::fs::read_to_string(d.join("plan/iso230-2-Y.csv")).unwrap();
    assert!(runs.lines().nth(1).unwrap().starts_with("Y-t01-up-r1,"), "{runs}");
    // a rotary axis, an axis the machine lacks: what to do
    let a = meta_in(d).args(["plan", "--iso230-2", "A", "--out", "p2"]).assert().code(2);
    assert!(stderr(&a).contains("rotary"), "{}", stderr(&a));
    let a = meta_in(d).args(["plan", "--iso230-2", "Q", "--out", "p3"]).assert().code(2);
    assert!(stderr(&a).contains("no such axis") && stderr(&a).contains("Y, X, Z, A, B"), "{}", stderr(&a));

    // a test pose logged as identify is held for verification, and said
    meta_in(d).args(["simulate", "--out", "raw", "--seed", "2", "--iso9283", "2"]).assert().success();
    let axes = std::fs::read_to_string(d.join("raw/axes.csv")).unwrap();
    let changed: String = axes
        .lines()
        .map(|l| if l.starts_with("P3-c01,") { l.replace(",verify", ",identify") } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d.join("raw/axes.csv"), changed + "\n").unwrap();
    let ing = meta_in(d).args(["ingest", "raw", "--out", "ds"]).assert().success();
    let said = format!("{}{}", stdout(&ing), stderr(&ing));
    assert!(said.contains("100 identify, 30 verify"), "{said}");
    assert!(said.contains("logged as identify, named as ISO 9283 or ISO 230-2 test poses (P3-c01)"), "{said}");
}
