//! `meta export` as a user runs it: every controller format of a fitted five-axis
//! machine tool and both robot formats of a fitted UR10, each with its record; the
//! format's limits as usage errors that say what fits; a rerun writes the same bytes;
//! a file of the user's is kept. What the files correct is checked in
//! tests/controllers.rs.

use assert_cmd::Command;
use std::path::Path;

fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir);
    c
}

fn fitted(d: &Path, machine: &str) {
    meta_in(d).args(["simulate", "--machine", machine, "--out", "raw", "--seed", "5"]).assert().success();
    meta_in(d).args(["ingest", "raw", "--out", "ds", "--machine", machine]).assert().success();
    meta_in(d).args(["fit", "ds", "--folds", "0", "--bootstrap", "0"]).assert().success();
}

fn stderr(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stderr).into_owned()
}

#[test]
fn a_machine_tool_exports_to_every_controller_and_its_limits_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fitted(d, "compound5");
    let formats = [
        ("iso230", "ds/compound5.iso230.csv"),
        ("linuxcnc", "ds/linuxcnc/Y.comp"),
        ("sinumerik-lec", "ds/AX_EEC.INI"),
        ("sinumerik-cec", "ds/NC_CEC.INI"),
        ("sinumerik-carr", "ds/TC_CARR.SPF"),
        ("isg", "ds/isg/errors.csv"),
        ("heidenhain", "ds/heidenhain/Y.COM"),
        ("urdf", "ds/compound5.urdf"),
    ];
    for (format, file) in formats {
        let out = meta_in(d).args(["export", "ds", "--format", format]).assert().success();
        let said = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
        assert!(said.contains("sign convention:") && said.contains("export.json"), "{format}: {said}");
        let first = std::fs::read(d.join(file)).unwrap_or_else(|_| panic!("{format}: no {file}"));
        // a rerun: the same bytes
        meta_in(d).args(["export", "ds", "--format", format]).assert().success();
        assert_eq!(std::fs::read(d.join(file)).unwrap(), first, "{format}: a rerun changed {file}");
    }
    // the record names every file and what the format leaves out
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("ds/linuxcnc/export.json")).unwrap()).unwrap();
    assert_eq!(record["format"], "linuxcnc");
    assert!(record["files"].as_array().unwrap().len() == 8, "{record}");
    assert!(record["left_out"][0].as_str().unwrap().contains("squareness"));
    // LinuxCNC's loader stops at the first line that is not three numbers
    for line in std::fs::read_to_string(d.join("ds/linuxcnc/X.comp")).unwrap().lines() {
        assert_eq!(line.split_whitespace().filter(|w| w.parse::<f64>().is_ok()).count(), 3, "{line}");
    }
    // parquet by the extension
    meta_in(d).args(["export", "ds", "--format", "iso230", "--out", "errors.parquet"]).assert().success();
    let df = meta::table::read_parquet(&d.join("errors.parquet")).unwrap();
    assert!(meta::table::str_column(&df, "name", Path::new("errors.parquet")).unwrap().iter().any(|n| n == "EC0X"));
    // limits: what fits
    let e = meta_in(d).args(["export", "ds", "--format", "linuxcnc", "--axis", "Y", "--step", "1"]).assert().code(2);
    assert!(
        stderr(&e).contains("gives 1281 points") && stderr(&e).contains("allows 256: use --step 5.1"),
        "{}",
        stderr(&e)
    );
    let e = meta_in(d).args(["export", "ds", "--format", "sinumerik-lec", "--range=-100:0"]).assert().code(2);
    assert!(stderr(&e).contains("--axis"), "{}", stderr(&e));
    let e = meta_in(d).args(["export", "ds", "--format", "sinumerik-lec", "--axis", "W"]).assert().code(2);
    assert!(stderr(&e).contains("no such axis") && stderr(&e).contains("Y, X, Z, A, B"), "{}", stderr(&e));
    meta_in(d)
        .args([
            "export",
            "ds",
            "--format",
            "sinumerik-lec",
            "--axis",
            "X",
            "--range=-300:-100",
            "--step",
            "10",
            "--out",
            "x.ini",
        ])
        .assert()
        .success();
    let lec = std::fs::read_to_string(d.join("x.ini")).unwrap();
    // the table stops short of the travel: its end values are 0
    assert!(lec.contains("$AA_ENC_COMP[0,0,X]=0.0000000") && lec.contains("$AA_ENC_COMP[0,20,X]=0.0000000"), "{lec}");
    assert!(lec.contains("$AA_ENC_COMP_MIN[0,X]=-300.0000000") && lec.contains("$AA_ENC_COMP_STEP[0,X]=10.0000000"));
    // the LEC sign test stays in the travel (the default table's last point is past it)
    let sign = std::fs::read_to_string(d.join("ds/AX_EEC.INI.sign-test.mpf")).unwrap();
    for line in sign.lines().filter(|l| l.starts_with("G1 SUPA")) {
        for w in line.split_whitespace().skip(2).filter(|w| "YXZAB".contains(&w[..1])) {
            let v: f64 = w[1..].parse().unwrap();
            let ok = match &w[..1] {
                "Y" => (-1280.0..=0.0).contains(&v),
                "X" => (-560.0..=0.0).contains(&v),
                "Z" => (-480.0..=0.0).contains(&v),
                _ => (-14.0..=14.0).contains(&v),
            };
            assert!(ok, "the sign test commands {w}, beyond the travel: {line}");
        }
    }
    // with --range the sign test names a value the file holds (its zeroed ends are not)
    let xs = std::fs::read_to_string(d.join("x.ini.sign-test.mpf")).unwrap();
    assert!(!xs.contains("at X = -300.0000;") && !xs.contains("at X = -100.0000;"), "{xs}");
    // no negative zeros; positions as meant
    let comp = std::fs::read_to_string(d.join("ds/linuxcnc/Z.comp")).unwrap();
    assert!(!comp.contains("-0.000000 ") && !comp.ends_with("-0.000000\n"), "{comp}");
    let csv = std::fs::read_to_string(d.join("ds/compound5.iso230.csv")).unwrap();
    assert!(!csv.contains("99999999") && !csv.contains("00000001,"), "positions not as meant");
    assert!(!std::fs::read_to_string(d.join("ds/compound5.urdf")).unwrap().contains("-0 "));
    // the dataset's own files are never an output, --force or not
    let fit = std::fs::read(d.join("ds/fit.json")).unwrap();
    let e = meta_in(d).args(["export", "ds", "--format", "iso230", "--out", "ds/fit.json", "--force"]).assert().code(2);
    assert!(stderr(&e).contains("dataset's own files"), "{}", stderr(&e));
    assert_eq!(std::fs::read(d.join("ds/fit.json")).unwrap(), fit);
    // table flags on a format without tables; a folder for a file format
    let e = meta_in(d).args(["export", "ds", "--format", "urdf", "--step", "3"]).assert().code(2);
    assert!(stderr(&e).contains("writes none"), "{}", stderr(&e));
    let e = meta_in(d).args(["export", "ds", "--format", "sinumerik-lec", "--out", "ds"]).assert().code(2);
    assert!(stderr(&e).contains("is a folder") && stderr(&e).contains("AX_EEC.INI"), "{}", stderr(&e));
    let e = meta_in(d).args(["export", "ds", "--format", "heidenhain", "--axis", "A"]).assert().code(2);
    assert!(stderr(&e).contains("its tables are for Y, X, Z"), "{}", stderr(&e));
    let e = meta_in(d).args(["export", "ds", "--format", "ur-calibration"]).assert().code(2);
    assert!(stderr(&e).contains("not a Universal Robots arm"), "{}", stderr(&e));
    // a file of the user's in the folder is kept
    std::fs::create_dir_all(d.join("mine")).unwrap();
    std::fs::write(d.join("mine/Y.comp"), "my table\n").unwrap();
    let e = meta_in(d).args(["export", "ds", "--format", "linuxcnc", "--out", "mine"]).assert().code(2);
    assert!(stderr(&e).contains("Y.comp") && stderr(&e).contains("--force"), "{}", stderr(&e));
    assert_eq!(std::fs::read_to_string(d.join("mine/Y.comp")).unwrap(), "my table\n");
    assert!(!d.join("mine/X.comp").exists(), "nothing is written when one file is refused");
}

#[test]
fn a_robot_exports_urdf_and_ur_calibration_and_is_refused_iso_names() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fitted(d, "ur10");
    meta_in(d).args(["export", "ds", "--format", "urdf"]).assert().success();
    meta_in(d).args(["export", "ds", "--format", "ur-calibration"]).assert().success();
    let yaml = std::fs::read_to_string(d.join("ds/ur10_calibration.yaml")).unwrap();
    for name in ["shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3"] {
        assert!(yaml.contains(&format!("  {name}:\n    x: ")), "{name}: {yaml}");
    }
    assert!(!yaml.contains(": -0\n"), "{yaml}");
    // what the YAML leaves out: the base frame and the tool, with their values
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("ds/ur10_calibration.yaml.export.json")).unwrap())
            .unwrap();
    let left = record["left_out"].to_string();
    assert!(left.contains("the base frame") && left.contains("set it as the TCP"), "{left}");
    // plan.nc needs G-code axes: said before planning, no panic
    let e = meta_in(d).args(["plan", "--machine", "ur10", "--poses", "30", "--nc", "--out", "p"]).assert().code(3);
    assert!(stderr(&e).contains("not a G-code axis"), "{}", stderr(&e));
    for format in ["iso230", "linuxcnc", "sinumerik-lec", "heidenhain"] {
        let e = meta_in(d).args(["export", "ds", "--format", format]).assert().code(2);
        assert!(stderr(&e).contains("for a robot, export urdf or ur-calibration"), "{format}: {}", stderr(&e));
    }
}
