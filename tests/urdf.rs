//! URDF in: `meta machines import` makes a machine file whose forward kinematics is the
//! URDF's, checked against an independent implementation (tests/reference/urdf_fk.py,
//! numpy, which wrote the CSVs in tests/data/urdf) on random configurations to 1e-9 mm;
//! and the command's refusals say what to do.

use assert_cmd::Command;
use meta::kinematics::Chain;
use meta::machine::urdf::{self, Errors};
use meta::machine::{JointKind, Machine};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn import(urdf_path: &Path, base: &str, tip: &str, errors: Errors) -> Machine {
    let text = std::fs::read_to_string(urdf_path).unwrap();
    let robot = urdf::parse(&text, urdf_path).unwrap();
    let toml = urdf::machine_text(&robot, base, tip, errors, "test").unwrap();
    Machine::from_toml(&toml, Path::new("imported.toml")).unwrap()
}

/// Every row of a reference CSV: meta's tip position (mm) and rotation against the
/// reference's, the machine's joints in mm and deg.
fn check_against_reference(m: &Machine, csv: &str) -> usize {
    let text = std::fs::read_to_string(root().join("tests/data/urdf").join(csv)).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let n = m.joints.len();
    assert_eq!(header.len(), n + 12, "{csv}: the joints of the chain and 12 pose columns");
    let chain = Chain::new(m, &m.nominal());
    let mut rows = 0;
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        let q: Vec<f64> = (0..n)
            .map(|j| match m.joints[j].kind {
                JointKind::Prismatic => v[j] * 1000.0,
                JointKind::Revolute => v[j].to_degrees(),
            })
            .collect();
        let (pose, rot) = chain.pose_and_rotation(&q);
        for k in 0..3 {
            assert!((pose[k] - v[n + k]).abs() < 1e-9, "{csv} row {rows}: position {k}: {} vs {}", pose[k], v[n + k]);
        }
        for r in 0..3 {
            for c in 0..3 {
                let want = v[n + 3 + 3 * r + c];
                assert!((rot[(r, c)] - want).abs() < 1e-12, "{csv} row {rows}: R[{r}][{c}] {} vs {want}", rot[(r, c)]);
            }
        }
        rows += 1;
    }
    rows
}

#[test]
fn an_imported_chain_moves_as_the_urdf_says() {
    let path = root().join("tests/data/urdf/test_arm.urdf");
    for errors in [Errors::None, Errors::Offsets, Errors::Full] {
        let m = import(&path, "world", "tool0", errors);
        assert_eq!(m.joints.len(), 6, "the six moving joints, the fixed ones folded");
        assert_eq!(check_against_reference(&m, "test_arm_fk.csv"), 60);
    }
    let full = import(&path, "world", "tool0", Errors::Full);
    // base 6 + tool 6 + per joint an offset and six placement errors
    assert_eq!(full.params.len(), 12 + 6 * 7);
}

#[test]
fn the_tiago_pro_arm_imports_as_its_urdf() {
    let m = import(
        &root().join("data/raw/tiago-pro/tiago_pro.urdf"),
        "base_footprint",
        "gripper_right_pal_atc_base_link",
        Errors::Full,
    );
    let names: Vec<&str> = m.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names[0], "torso_lift_joint");
    assert_eq!(names[7], "arm_right_7_joint");
    assert_eq!(m.joints[0].kind, JointKind::Prismatic);
    assert_eq!(check_against_reference(&m, "tiago_pro_fk.csv"), 40);
}

#[test]
fn the_shipped_tiago_machine_file_is_the_import_of_its_urdf() {
    let shipped = std::fs::read_to_string(root().join("pipelines/machines/tiago-pro.toml")).unwrap();
    let text = std::fs::read_to_string(root().join("data/raw/tiago-pro/tiago_pro.urdf")).unwrap();
    let robot = urdf::parse(&text, Path::new("tiago_pro.urdf")).unwrap();
    let made =
        urdf::machine_text(&robot, "base_footprint", "gripper_right_pal_atc_base_link", Errors::Full, "tiago_pro.urdf")
            .unwrap();
    assert_eq!(
        shipped, made,
        "regenerate: meta machines import data/raw/tiago-pro/tiago_pro.urdf --base base_footprint --tip gripper_right_pal_atc_base_link --out pipelines/machines/tiago-pro.toml --force"
    );
}

fn meta() -> Command {
    Command::cargo_bin("meta").unwrap()
}

#[test]
fn import_writes_a_machine_file_and_keeps_an_existing_one() {
    let dir = tempfile::tempdir().unwrap();
    let urdf_path = root().join("tests/data/urdf/test_arm.urdf");
    let out = dir.path().join("arm.toml");
    let args = |out: &Path| {
        let mut c = meta();
        c.args(["machines", "import"]).arg(&urdf_path).args(["--base", "world", "--tip", "tool0", "--out"]).arg(out);
        c
    };
    args(&out).assert().success().stdout(predicates::str::contains("6 joints"));
    let first = std::fs::read_to_string(&out).unwrap();
    Machine::from_toml(&first, &out).unwrap();
    std::fs::write(&out, "mine").unwrap();
    args(&out).assert().code(2).stderr(predicates::str::contains("--force"));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine", "the user's file is kept");
    args(&out).arg("--force").assert().success();
    assert_eq!(std::fs::read_to_string(&out).unwrap(), first, "the same import twice gives the same file");
}

#[test]
fn import_refusals_name_the_file_the_line_and_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let arm = root().join("tests/data/urdf/test_arm.urdf");
    let out = dir.path().join("x.toml");
    let run = |urdf_path: &Path, base: &str, tip: &str| {
        meta()
            .args(["machines", "import"])
            .arg(urdf_path)
            .args(["--base", base, "--tip", tip, "--out"])
            .arg(&out)
            .assert()
            .code(3)
    };
    run(&arm, "world", "no_such_link").stderr(predicates::str::contains("--tip no_such_link: no such link"));
    run(&arm, "tool0", "world").stderr(predicates::str::contains("not an ancestor"));
    // the side branch's joint is a mimic joint: refused only when the chain passes it
    let text = std::fs::read_to_string(&arm).unwrap();
    let aux = text.lines().position(|l| l.contains("<joint name=\"aux_joint\"")).unwrap();
    let aux_child = text.lines().skip(aux).find_map(|l| l.split("<child link=\"").nth(1)).unwrap();
    let aux_child = aux_child.split('"').next().unwrap().to_string();
    run(&arm, "world", &aux_child)
        .stderr(predicates::str::contains("<mimic>"))
        .stderr(predicates::str::contains("line "));
    let broken = dir.path().join("broken.urdf");
    std::fs::write(&broken, "<robot name=\"r\">\n<joint name=\"a\" type=\"revolute\">\n</robot>\n").unwrap();
    run(&broken, "a", "b")
        .stderr(predicates::str::contains("broken.urdf, line"))
        .stderr(predicates::str::contains("not valid XML"));
    assert!(!out.exists(), "nothing written on a refusal");
}

#[test]
fn joints_off_the_chain_that_meta_cannot_model_do_not_refuse_it() {
    // a mobile manipulator's odometry above the arm (floating), an object of the scene
    // (planar): only a chain through them is refused, naming the joint and its line
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("tests/data/urdf/test_arm.urdf")).unwrap();
    let extra = "<link name=\"odom\"/><joint name=\"odom_joint\" type=\"floating\"><parent link=\"odom\"/><child link=\"world\"/></joint>\n<link name=\"cup\"/><joint name=\"cup_joint\" type=\"planar\"><parent link=\"world\"/><child link=\"cup\"/><axis xyz=\"0 0 1\"/></joint>\n</robot>";
    let urdf_path = dir.path().join("mobile.urdf");
    std::fs::write(&urdf_path, text.replace("</robot>", extra)).unwrap();
    let import = |base: &str, out: &str| {
        let mut c = meta();
        c.args(["machines", "import"]).arg(&urdf_path).args(["--base", base, "--tip", "tool0", "--out"]);
        c.arg(dir.path().join(out));
        c.assert()
    };
    import("world", "arm.toml").success().stdout(predicates::str::contains("6 joints"));
    import("odom", "through.toml")
        .code(3)
        .stderr(predicates::str::contains("joint \"odom_joint\": type \"floating\""))
        .stderr(predicates::str::contains("choose a --base beyond it"))
        .stderr(predicates::str::contains("line "));
    assert!(!dir.path().join("through.toml").exists());
}
