//! URDF out: `meta export --format urdf` writes a robot whose forward kinematics is the
//! identified machine's. The written URDF is read back by the import (itself checked
//! against an independent numpy implementation, tests/urdf.rs) and moved through
//! random configurations beside the machine at its parameter values; the machines are
//! URDF (the TIAGo Pro), D-H (the UR10) and D-H + Hayati-Mirmirani with slides (the
//! paper's machine tool), every parameter drawn off nominal. What URDF cannot say is
//! refused with the reason, and a file the user wrote is kept.

use assert_cmd::Command;
use meta::kinematics::Chain;
use meta::machine::urdf::{self, Errors};
use meta::machine::{Machine, Unit, urdf_out};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn machine(file: &str) -> Machine {
    let path = root().join("pipelines/machines").join(file);
    Machine::from_toml(&std::fs::read_to_string(&path).unwrap(), &path).unwrap()
}

/// Every parameter off its nominal: a few mm or tenths of a degree.
fn drawn(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<f64> {
    m.params
        .iter()
        .map(|p| p.nominal + rng.random_range(-1.0..1.0) * if p.unit == Unit::Deg { 0.5 } else { 3.0 })
        .collect()
}

/// The export of `m` at `params`, imported again (nominal: no errors).
fn round_trip(m: &Machine, params: &[f64]) -> (String, Machine) {
    let text = urdf_out::text(m, params, "test").unwrap();
    let robot = urdf::parse(&text, Path::new("exported.urdf")).unwrap();
    let tip = urdf_out::joints(m, params).unwrap().last().unwrap().child.clone();
    let toml = urdf::machine_text(&robot, "measurement", &tip, Errors::None, "exported.urdf").unwrap();
    (text, Machine::from_toml(&toml, Path::new("reimported.toml")).unwrap())
}

#[test]
fn the_exported_urdf_moves_as_the_identified_machine() {
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    for file in ["tiago-pro.toml", "ur10.toml", "compound5.toml"] {
        let m = machine(file);
        let params = drawn(&m, &mut rng);
        let (_, back) = round_trip(&m, &params);
        assert_eq!(back.joints.len(), m.joints.len(), "{file}: every joint, once");
        let order: Vec<usize> =
            back.joints.iter().map(|j| m.joints.iter().position(|k| k.name == j.name).unwrap()).collect();
        let (ours, theirs) = (Chain::new(&m, &params), Chain::new(&back, &back.nominal()));
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let q: Vec<f64> = m.joints.iter().map(|j| rng.random_range(j.range.0..=j.range.1)).collect();
            let q_back: Vec<f64> = order.iter().map(|&i| q[i]).collect();
            let (p, r) = ours.pose_and_rotation(&q);
            let (pb, rb) = theirs.pose_and_rotation(&q_back);
            for k in 0..3 {
                worst = worst.max((p[k] - pb[k]).abs());
            }
            assert!((r - rb).abs().max() < 1e-12, "{file}: rotation {r} vs {rb} at {q:?}");
        }
        assert!(worst < 1e-9, "{file}: position differs by {worst} mm");
        for (j, b) in back.joints.iter().zip(&order) {
            let (lo, hi) = m.joints[*b].range;
            assert!((j.range.0 - lo).abs() < 1e-9 && (j.range.1 - hi).abs() < 1e-9, "{file}: {} limits", j.name);
        }
    }
}

#[test]
fn what_urdf_cannot_say_is_refused_with_the_reason() {
    // a joint-dependent term (the UR10's compliance), and a scale on a joint
    let m = machine("ur10-compliance.toml");
    let e = urdf_out::text(&m, &m.nominal(), "").unwrap_err();
    assert!(e.contains("function of the joints"), "{e}");
    let text = std::fs::read_to_string(root().join("pipelines/machines/ur10.toml")).unwrap();
    let scaled = text.replacen("theta = \"theta1 + q1\"", "theta = \"theta1 + 2 * q1\"", 1);
    assert_ne!(scaled, text, "the UR10's first theta reads q1");
    let m = Machine::from_toml(&scaled, Path::new("scaled.toml")).unwrap();
    let e = urdf_out::text(&m, &m.nominal(), "").unwrap_err();
    assert!(e.contains("factor 2") && e.contains("no joint scale"), "{e}");
}

#[test]
fn the_urdf_rpy_of_a_rotation_gives_the_rotation_back() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for i in 0..500 {
        // at the gimbal lock, and within 1e-12 .. 1e-4 rad of it
        let lock = std::f64::consts::FRAC_PI_2 * [1.0, -1.0][i % 2];
        let pitch = match i % 5 {
            0 => lock,
            1 => lock - lock.signum() * 10f64.powf(rng.random_range(-12.0..-4.0)),
            _ => rng.random_range(-1.5..1.5),
        };
        let (roll, yaw) = (rng.random_range(-3.1..3.1), rng.random_range(-3.1..3.1));
        let r = nalgebra::Rotation3::from_euler_angles(roll, pitch, yaw).into_inner();
        let [a, b, c] = urdf_out::rpy(&r);
        let back = nalgebra::Rotation3::from_euler_angles(a, b, c).into_inner();
        assert!((r - back).abs().max() < 1e-12, "{roll} {pitch} {yaw} -> {a} {b} {c}");
    }
}

fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir);
    c
}

#[test]
fn meta_export_writes_the_urdf_and_its_record_and_keeps_a_users_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    meta_in(d).args(["simulate", "--out", "raw", "--seed", "4"]).assert().success();
    meta_in(d).args(["ingest", "raw", "--out", "ds"]).assert().success();
    meta_in(d).args(["fit", "ds", "--folds", "0", "--bootstrap", "0"]).assert().success();
    let out = meta_in(d).args(["export", "ds", "--format", "urdf"]).assert().success();
    let said = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    assert!(said.contains("compound5.urdf") && said.contains("export.json"), "{said}");
    let text = std::fs::read_to_string(d.join("ds/compound5.urdf")).unwrap();
    assert!(text.contains("Written by meta export") && text.contains("fit.json blake3"), "{text}");
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("ds/compound5.urdf.export.json")).unwrap()).unwrap();
    assert_eq!(record["format"], "urdf");
    // the file is meta's: a rerun replaces it, with the same bytes
    meta_in(d).args(["export", "ds", "--format", "urdf"]).assert().success();
    assert_eq!(std::fs::read_to_string(d.join("ds/compound5.urdf")).unwrap(), text);
    // a file of the user's is kept, and the refusal says what to do
    std::fs::write(d.join("robot.urdf"), "<robot name=\"mine\"/>").unwrap();
    let refused = meta_in(d).args(["export", "ds", "--format", "urdf", "--out", "robot.urdf"]).assert().code(2);
    let err = String::from_utf8_lossy(&refused.get_output().stderr).into_owned();
    assert!(err.contains("robot.urdf") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(d.join("robot.urdf")).unwrap(), "<robot name=\"mine\"/>");
    meta_in(d).args(["export", "ds", "--format", "urdf", "--out", "robot.urdf", "--force"]).assert().success();
    // a folder is no file, --force or not
    let e = meta_in(d).args(["export", "ds", "--format", "urdf", "--out", "raw", "--force"]).assert().code(2);
    assert!(String::from_utf8_lossy(&e.get_output().stderr).contains("is a folder"));
    // a dataset that was not fitted: what to run
    meta_in(d).args(["ingest", "raw", "--out", "unfitted"]).assert().success();
    let e = meta_in(d).args(["export", "unfitted", "--format", "urdf"]).assert().failure();
    let err = String::from_utf8_lossy(&e.get_output().stderr).into_owned();
    assert!(err.contains("meta fit"), "{err}");
}
