//! `meta verify NEW --model FITTED`: a calibration judged on another session of the
//! same machine. Two simulated sessions of one true machine (the paper's Table 3
//! values, other poses and noise): the calibration of the first carries over to the
//! second, whose nominal error it removes; the refusals say what to do.

use assert_cmd::Command;
use std::path::Path;

fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir);
    c
}

fn text(a: &assert_cmd::assert::Assert, err: bool) -> String {
    let o = a.get_output();
    String::from_utf8_lossy(if err { &o.stderr } else { &o.stdout }).into_owned()
}

/// The first number after `key` in `text`.
fn number_after(text: &str, key: &str) -> f64 {
    let at = text.find(key).unwrap_or_else(|| panic!("`{key}` not in:\n{text}")) + key.len();
    let t: String = text[at..].trim_start().chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
    t.parse().unwrap_or_else(|_| panic!("no number after `{key}` in:\n{text}"))
}

#[test]
fn a_calibration_carries_over_to_another_session_of_the_machine() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let truth = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/table3-truth.toml");
    for (name, seed) in [("monday", "1"), ("tuesday", "2")] {
        let raw = format!("raw/{name}");
        meta_in(d).args(["simulate", "--out", &raw, "--seed", seed]).arg("--truth").arg(&truth).assert().success();
        // the base frame identified with the model, so that the new session's can be
        // identified again: a frame built from each session's own lines carries its
        // construction error into the other session
        meta_in(d).args(["ingest", &raw, "--out", name, "--frame", "fit"]).assert().success();
    }
    meta_in(d).args(["fit", "monday", "--folds", "0", "--bootstrap", "0"]).assert().success();
    let out = text(&meta_in(d).args(["verify", "tuesday", "--model", "monday"]).assert().success(), false);
    let before = number_after(&out, "position error RMS:");
    let after = number_after(&out, "mm nominal ->");
    // the nominal model is off by the Table 3 errors (0.2 mm); the calibrated one by
    // about the simulated measurement noise (0.03, 0.07, 0.05 mm in x, y, z: 0.09 mm
    // of position RMS, as the fit's own verification finds)
    assert!(before > 0.15, "{out}");
    assert!(after < 0.6 * before && after < 0.11, "{out}");
    assert!(out.contains("base_x base_y base_z base_rx base_ry base_rz"), "{out}");
    assert!(out.contains("Table 4"), "{out}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("tuesday/verify.json")).unwrap()).unwrap();
    assert!(d.join("tuesday/verify.png").exists() && d.join("tuesday/verify.svg").exists(), "the figure");
    assert!((json["position_rms_mm"]["after"].as_f64().unwrap() - after).abs() < 1e-3, "{json}");

    // a machine without a frame link: carried over as it is, and said
    meta_in(d).args(["ingest", "raw/monday", "--out", "lines-monday"]).assert().success();
    meta_in(d).args(["ingest", "raw/tuesday", "--out", "lines-tuesday"]).assert().success();
    meta_in(d).args(["fit", "lines-monday", "--folds", "0", "--bootstrap", "0"]).assert().success();
    let out = text(&meta_in(d).args(["verify", "lines-tuesday", "--model", "lines-monday"]).assert().success(), false);
    assert!(out.contains("nothing identified again") && out.contains("--frame fit"), "{out}");

    // the refusals: an unfitted model, an unknown frame name
    let e = text(&meta_in(d).args(["verify", "monday", "--model", "tuesday"]).assert().failure(), true);
    assert!(e.contains("meta fit"), "{e}");
    let e =
        text(&meta_in(d).args(["verify", "tuesday", "--model", "monday", "--register", "nose"]).assert().code(2), true);
    assert!(e.contains("nose"), "{e}");
}
