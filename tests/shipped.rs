//! What ships is what is tested: every file under `pipelines/` runs here as it ships,
//! from a copy of the project in a temporary folder (pipelines, machines, the committed
//! sessions), and so does everything `meta init` writes. A pipeline file added without
//! a run here fails `every_shipped_file_has_a_run`.

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn meta_in(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir);
    c
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// A copy of the project's shipped files (pipelines/ and the named raw sessions).
fn project(sessions: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    copy_tree(&repo().join("pipelines"), &dir.path().join("pipelines"));
    for s in sessions {
        copy_tree(&repo().join("data/raw").join(s), &dir.path().join("data/raw").join(s));
    }
    // the checkout's empty output folders (kept by their .gitkeep)
    for f in ["data/processed", "reports"] {
        std::fs::create_dir_all(dir.path().join(f)).unwrap();
    }
    dir
}

/// The pipeline files under pipelines/ and how this file runs each.
const PIPELINES: &[(&str, &str)] = &[
    ("demo.toml", "demo_runs_as_shipped"),
    ("acceptance.toml", "acceptance_runs_as_shipped_and_decides_under_iso_14253_1"),
    ("nightly.toml", "nightly_runs_as_shipped_and_flags_a_step"),
    ("ur10.toml", "ur10_runs_as_shipped"),
    ("plan.toml", "plan_runs_as_shipped"),
    ("tiago-pro.toml", "tiago_pro_runs_as_shipped_and_verifies_on_other_days"),
];

/// Files under pipelines/ that are not pipelines, and the run that reads each.
const DATA_FILES: &[(&str, &str)] = &[
    ("plan-target.toml", "plan_runs_as_shipped (plan.toml's target_std)"),
    ("table3-truth.toml", "nightly_runs_as_shipped_and_flags_a_step (the simulated machine)"),
    ("nightly.cron", "the_shipped_cron_line_runs_the_nightly_pipeline"),
    ("meta-nightly.service", "the_shipped_systemd_units_run_the_nightly_pipeline"),
    ("meta-nightly.timer", "the_shipped_systemd_units_run_the_nightly_pipeline"),
];

/// Machine files and the test that fits each as it ships.
const MACHINES: &[(&str, &str)] = &[
    ("compound5.toml", "demo_runs_as_shipped (built in as compound5)"),
    ("ur10.toml", "ur10_runs_as_shipped (built in as ur10)"),
    ("ur10-compliance.toml", "the_ur10_compliance_machine_fits_as_shipped"),
    ("tiago-pro.toml", "tiago_pro_runs_as_shipped_and_verifies_on_other_days"),
];

fn listed(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn every_shipped_file_has_a_run() {
    let files = listed(&repo().join("pipelines"));
    let known: Vec<&str> = PIPELINES.iter().chain(DATA_FILES).map(|(f, _)| *f).collect();
    let missing: Vec<&String> = files.iter().filter(|f| !known.contains(&f.as_str())).collect();
    assert!(
        missing.is_empty(),
        "pipelines/ holds {missing:?}, which no test here runs as shipped: add a run to tests/shipped.rs (pipelines/ has {files:?})"
    );
    // a file named a pipeline here parses as one, and a data file does not
    for f in &files {
        let path = repo().join("pipelines").join(f);
        let parses =
            std::fs::read_to_string(&path).ok().is_some_and(|t| meta::pipeline::Pipeline::from_toml(&t, &path).is_ok());
        let is_pipeline = PIPELINES.iter().any(|(p, _)| p == f);
        assert_eq!(parses, is_pipeline, "{f}: a pipeline file here must be listed in PIPELINES, and only those");
    }
    let machines = listed(&repo().join("pipelines/machines"));
    let mut known: Vec<&str> = MACHINES.iter().map(|(f, _)| *f).collect();
    known.sort_unstable();
    assert_eq!(machines, known, "every machine file under pipelines/machines is fitted by a test here");
    for (name, _) in meta::machine::builtin::BUILTIN {
        assert!(machines.contains(&format!("{name}.toml")), "the built-in {name} ships as a file too");
    }
}

fn stdout(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stdout).into_owned()
}

/// The first number after `key` in `text`.
fn number_after(text: &str, key: &str) -> f64 {
    let at = text.find(key).unwrap_or_else(|| panic!("`{key}` not in:\n{text}")) + key.len();
    let t: String =
        text[at..].trim_start().chars().take_while(|c| c.is_ascii_digit() || matches!(*c, '.' | '-' | '+')).collect();
    t.parse().unwrap_or_else(|_| panic!("no number after `{key}` in:\n{text}"))
}

#[test]
fn demo_runs_as_shipped() {
    let p = project(&["demo"]);
    let run = meta_in(p.path()).args(["run", "pipelines/demo.toml"]).assert().success();
    let out = stdout(&run);
    assert!(out.contains("120 poses (100 identify, 20 verify)"), "{out}");
    // the demo's true machine is Table 3 with the paper's sigmas: the corrected model
    // verifies at the noise floor the paper's own simulation reaches (model.md: about
    // 0.08 mm after, from about 0.22 before)
    let before = number_after(&out, "position error");
    let after = number_after(&out, &format!("position error {before:.4} ->"));
    assert!((0.15..0.30).contains(&before) && (0.05..0.12).contains(&after), "{before} -> {after}: {out}");
    for f in ["data/processed/demo/params.parquet", "data/processed/demo/fit.json", "reports/demo/report.html"] {
        assert!(p.path().join(f).exists(), "{f}");
    }
}

#[test]
fn acceptance_runs_as_shipped_and_decides_under_iso_14253_1() {
    let p = project(&["demo"]);
    let run = meta_in(p.path()).args(["run", "pipelines/acceptance.toml"]).assert().code(0);
    let out = stdout(&run);
    assert!(out.contains("tolerance (ISO 14253-1): CONFORMS"), "{out}");
    let dir = p.path().join("data/processed/acceptance");
    let u: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("uncertainty.json")).unwrap()).unwrap();
    let included =
        |name: &str| u["entries"].as_array().unwrap().iter().any(|e| e["name"] == name && e["included"] == true);
    assert!(included("tracker") && included("smr_centring") && included("temperature"), "{u}");
    // the tracker's MPE describes the points' scatter: the fit's reduced chi2 near 1
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("fit.json")).unwrap()).unwrap();
    let chi2 = fit["reduced_chi2"].as_f64().unwrap();
    assert!((0.7..1.4).contains(&chi2), "reduced chi2 {chi2}");
    assert_eq!(fit["conformity"]["decision"], "conforms");
    let md = std::fs::read_to_string(p.path().join("reports/acceptance/report.md")).unwrap();
    assert!(md.contains("Tolerance (ISO 14253-1): CONFORMS") && md.contains("figures/guard_band.svg"), "{md}");
    // tighter, from the command line: the same session does not conform (exit 6)
    let tight = meta_in(p.path()).args(["run", "pipelines/acceptance.toml", "--tolerance", "0.05"]).assert().code(6);
    assert!(stdout(&tight).contains("DOES NOT CONFORM"), "{}", stdout(&tight));
}

#[test]
fn ur10_runs_as_shipped() {
    let p = project(&["ur10-ipa-b"]);
    let run = meta_in(p.path()).args(["run", "pipelines/ur10.toml"]).assert().success();
    let out = stdout(&run);
    assert!(out.contains("1495 poses (1002 identify, 493 verify)"), "{out}");
    let before = number_after(&out, "position error");
    let after = number_after(&out, &format!("position error {before:.4} ->"));
    // tests/reference/ur10_reference.py (scipy, on its own split): about 1.02 mm for
    // the registered nominal and 0.40 mm after the geometric fit
    assert!((0.9..1.15).contains(&before) && after < 0.45, "{before} -> {after}: {out}");
    assert!(p.path().join("reports/ur10-ipa-b/figures/parameters.png").exists());
}

#[test]
fn tiago_pro_runs_as_shipped_and_verifies_on_other_days() {
    let p = project(&["tiago-pro"]);
    let run = meta_in(p.path()).args(["run", "pipelines/tiago-pro.toml"]).assert().success();
    let out = stdout(&run);
    // independent references: the nominal model registered (base 6 + tool point 3) on
    // each session alone, 28.56 and 28.06 mm (the data's README, and the numpy fit of
    // tests/reference/tiago_cv.py); the peer's full model re-registered, 20.49 and
    // 17.50 mm (its published figures, data/raw/tiago-pro/README.md). meta's model,
    // chosen by cross-validation on 08-05 alone, measured 20.43 and 17.34 mm: at most
    // the peer's, whose model was chosen by hand (within 1 %)
    for (day, nominal, peer) in [("2026-07-01T0913", 28.56, 20.49), ("2026-07-02T0756", 28.06, 17.50)] {
        let line =
            out.lines().find(|l| l.starts_with("verify ") && l.contains(day)).unwrap_or_else(|| panic!("{day}: {out}"));
        let before = number_after(line, "position error RMS");
        let after = number_after(line, "mm nominal ->");
        assert!((before - nominal).abs() < 0.01, "{day}: nominal {before} vs {nominal}: {line}");
        assert!(after < peer * 1.01, "{day}: calibrated {after} vs the peer's {peer}: {line}");
        assert!(after < 0.8 * nominal, "{day}: the calibration carries over: {after} vs nominal {nominal}: {line}");
        let json = p.path().join("data/processed/tiago-pro").join(day).join("verify.json");
        assert!(std::fs::read_to_string(&json).unwrap().contains("\"position_rms_mm\""));
        assert!(json.with_file_name("verify.png").exists(), "{day}: the figure beside verify.json");
    }
    assert!(out.contains("identify = \"auto\": "), "the model chosen by prediction is said: {out}");
    let report = p.path().join("reports/tiago-pro/2026-08-05T1246");
    assert!(report.join("figures/model_selection.png").exists(), "the CV curve is drawn");
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(md.contains("## Model selection") && md.contains("held at its nominal"), "{md}");
}

#[test]
fn the_ur10_compliance_machine_fits_as_shipped() {
    let p = project(&["ur10-ipa-b"]);
    let d = p.path();
    meta_in(d)
        .args(["ingest", "data/raw/ur10-ipa-b", "--machine", "pipelines/machines/ur10-compliance.toml", "--out", "p"])
        .assert()
        .success();
    let fit = meta_in(d).args(["fit", "p", "--folds", "0", "--bootstrap", "0"]).assert().success();
    let out = stdout(&fit);
    let before = number_after(&out, "position error");
    let after = number_after(&out, &format!("position error {before:.4} ->"));
    // three gravity terms on top of the geometric model: better than its 0.40 mm
    assert!(after < 0.39, "{before} -> {after}: {out}");
}

#[test]
fn plan_runs_as_shipped() {
    let p = project(&[]);
    let run = meta_in(p.path()).args(["run", "pipelines/plan.toml"]).assert().success();
    let out = stdout(&run);
    assert!(out.contains("report: "), "{out}");
    for f in ["plan.csv", "plan.parquet", "plan.json", "plan.nc"] {
        assert!(p.path().join("data/plans/compound5").join(f).exists(), "{f}: {out}");
    }
    assert!(p.path().join("reports/plan-compound5/plan/plan.md").exists());
    // the plan is a session one can measure: simulate it, ingest it
    meta_in(p.path())
        .args(["simulate", "--poses", "data/plans/compound5/plan.csv", "--out", "data/raw/planned"])
        .assert()
        .success();
    meta_in(p.path()).args(["ingest", "data/raw/planned", "--out", "data/processed/planned"]).assert().success();
}

/// Simulate night `n` of the Table 3 machine into the nightly root, with `l4` mm
/// added to L4.
fn night(project: &Path, root: &str, n: usize, l4: f64) {
    let truth = std::fs::read_to_string(project.join("pipelines/table3-truth.toml")).unwrap();
    let nominal = "L4 = 376.8609";
    assert!(truth.contains(nominal));
    let t = project.join(format!("truth-{n}.toml"));
    std::fs::write(&t, truth.replace(nominal, &format!("L4 = {}", 376.8609 + l4))).unwrap();
    meta_in(project)
        .args(["simulate", "--truth"])
        .arg(&t)
        .args(["--seed", &(500 + n).to_string(), "--out"])
        .arg(project.join(root).join(format!("2026-12-{n:02}T0230")))
        .assert()
        .success();
}

#[test]
fn nightly_runs_as_shipped_and_flags_a_step() {
    let p = project(&[]);
    let d = p.path();
    let root = "data/raw/compound5-cell1";
    for n in 1..=12 {
        night(d, root, n, 0.0);
    }
    let run = meta_in(d).args(["run", "pipelines/nightly.toml"]).assert().code(0);
    let out = stdout(&run);
    assert!(out.contains("12 sessions processed, 0 already done, 0 failed"), "{out}");
    assert_eq!(out.matches("verification on 20 poses").count(), 12, "each session says how it verified: {out}");
    assert!(!out.contains("DRIFT"), "{out}");
    // a step of 5 of the std the charts judge L4 by
    let hist = meta::nightly::history::read(&d.join("data/processed/compound5-cell1/history.parquet")).unwrap();
    let l4: Vec<&meta::nightly::history::Row> = hist.iter().filter(|r| r.parameter == "L4").collect();
    assert_eq!(l4.len(), 12, "L4 is charted every night");
    let sigma = (l4.iter().map(|r| r.std_total.powi(2)).sum::<f64>() / 12.0).sqrt();
    night(d, root, 13, 5.0 * sigma);
    let run = meta_in(d).args(["run", "pipelines/nightly.toml"]).assert().code(4);
    let out = stdout(&run);
    assert!(out.contains("1 session processed, 12 already done"), "{out}");
    let line = out.lines().find(|l| l.starts_with("DRIFT")).unwrap_or_else(|| panic!("no DRIFT line: {out}"));
    assert!(line.contains("2026-12-13T0230") && line.contains("behind it: L4"), "{line}");
    // the change in the parameter's own unit, about the step
    let change = number_after(line, "change from the reference: L4");
    assert!(
        (2.0 * sigma..8.0 * sigma).contains(&change),
        "L4 changed {change} mm for a step of {}: {line}",
        5.0 * sigma
    );
    assert!(d.join("reports/compound5-cell1/drift/figures/drift_L4.png").exists());
}

/// The command of a crontab line: what follows the five schedule fields.
fn cron_command(text: &str) -> String {
    let line = text.lines().find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#')).expect("a cron line");
    line.split_whitespace().skip(5).collect::<Vec<_>>().join(" ")
}

/// A `mail` on the PATH that keeps what it is sent, in `dir/bin`.
fn fake_mail(dir: &Path) -> String {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let mail = bin.join("mail");
    std::fs::write(&mail, format!("#!/bin/sh\ncat >> '{}'\n", dir.join("mailed.txt").display())).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&mail, std::fs::Permissions::from_mode(0o755)).unwrap();
    format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default())
}

fn binary() -> PathBuf {
    assert_cmd::cargo::cargo_bin("meta")
}

#[test]
fn the_shipped_cron_line_runs_the_nightly_pipeline() {
    let p = project(&[]);
    let d = p.path();
    let cmd = cron_command(&std::fs::read_to_string(d.join("pipelines/nightly.cron")).unwrap());
    // it runs in the checkout at /srv/meta with the release binary: here, the copy
    assert!(cmd.contains("cd /srv/meta") && cmd.contains("./target/release/meta run pipelines/nightly.toml"), "{cmd}");
    std::fs::create_dir_all(d.join("target/release")).unwrap();
    std::os::unix::fs::symlink(binary(), d.join("target/release/meta")).unwrap();
    let cmd = cmd.replace("/srv/meta", &d.display().to_string());
    let path = fake_mail(d);
    // no session yet: a quiet night, logged
    std::fs::create_dir_all(d.join("data/raw/compound5-cell1")).unwrap();
    std::process::Command::new("sh").arg("-c").arg(&cmd).env("PATH", &path).status().unwrap();
    let log = std::fs::read_to_string(d.join("data/processed/nightly.log")).unwrap();
    assert!(log.contains("0 sessions processed"), "{log}");
    assert!(!d.join("mailed.txt").exists(), "a good night sends no mail");
    // the nightly root gone: exit 3, and the mail says so
    std::fs::remove_dir_all(d.join("data/raw/compound5-cell1")).unwrap();
    std::process::Command::new("sh").arg("-c").arg(&cmd).env("PATH", &path).status().unwrap();
    let mailed = std::fs::read_to_string(d.join("mailed.txt")).unwrap();
    assert!(mailed.contains("meta nightly exit 3"), "{mailed}");
}

/// `Key=value` of a unit file.
fn unit_value(text: &str, key: &str) -> String {
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("no {key}= in:\n{text}"))
        .to_string()
}

/// The words of an `ExecStart=` as systemd splits them (double quotes group, `\` escapes).
fn systemd_words(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars());
    while let Some(c) = chars.next() {
        match c {
            '"' => quoted = !quoted,
            '\\' => cur.extend(chars.next()),
            ' ' if !quoted => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
            c => cur.push(c),
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out.into_iter().map(|w| w.replace("%%", "%").replace("$$", "$")).collect()
}

/// Run a service's ExecStart in its WorkingDirectory, with `root` in place of `from`.
fn run_unit(service: &str, from: &str, to: &Path, binary_as: &str) -> std::process::Output {
    let wd = unit_value(service, "WorkingDirectory").replace(from, &to.display().to_string());
    let words = systemd_words(&unit_value(service, "ExecStart"));
    let program = if words[0] == binary_as { binary() } else { PathBuf::from(&words[0]) };
    std::process::Command::new(program)
        .args(words[1..].iter().map(|w| w.replace(from, &to.display().to_string())))
        .current_dir(wd)
        .output()
        .unwrap()
}

#[test]
fn the_shipped_systemd_units_run_the_nightly_pipeline() {
    let p = project(&[]);
    let d = p.path();
    let service = std::fs::read_to_string(d.join("pipelines/meta-nightly.service")).unwrap();
    let timer = std::fs::read_to_string(d.join("pipelines/meta-nightly.timer")).unwrap();
    assert!(unit_value(&timer, "OnCalendar").contains(':') && timer.contains("[Install]"), "{timer}");
    let words = systemd_words(&unit_value(&service, "ExecStart"));
    assert_eq!(words[1..], ["run", "pipelines/nightly.toml"], "{service}");
    assert!(d.join(&words[2]).is_file(), "the service names a pipeline that ships");
    std::fs::create_dir_all(d.join("data/raw/compound5-cell1")).unwrap();
    let out = run_unit(&service, "/srv/meta", d, "/srv/meta/target/release/meta");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 sessions processed"));
}

#[test]
fn everything_meta_init_writes_runs_from_a_folder_with_spaces() {
    let dir = tempfile::tempdir().unwrap();
    let proj = dir.path().join("My Cell 1");
    meta_in(dir.path()).arg("init").arg(&proj).assert().success();
    let written = listed(&proj.join("pipelines"));
    assert_eq!(
        written,
        ["calibrate.toml", "meta-nightly.service", "meta-nightly.timer", "nightly.cron", "nightly.toml"]
    );
    // calibrate.toml: every session under data/raw
    meta_in(&proj)
        .args(["simulate", "--out", "data/raw/2026-12-01", "--identify", "40", "--verify", "10", "--seed", "3"])
        .assert()
        .success();
    meta_in(&proj).arg("run").assert().success().stdout(
        predicate::str::contains("1 session processed").and(predicate::str::contains("verification on 10 poses")),
    );
    // nightly.toml through the cron line as written (quoted paths, cron's `%`)
    for n in 1..=3 {
        meta_in(&proj)
            .args(["simulate", "--identify", "40", "--verify", "10", "--seed", &n.to_string(), "--out"])
            .arg(format!("data/nightly/2026-12-0{n}"))
            .assert()
            .success();
    }
    let cmd = cron_command(&std::fs::read_to_string(proj.join("pipelines/nightly.cron")).unwrap());
    let status =
        std::process::Command::new("sh").arg("-c").arg(cmd.replace("\\%", "%")).current_dir("/").status().unwrap();
    assert!(status.success());
    let log = std::fs::read_to_string(proj.join("data/processed/nightly.log")).unwrap();
    assert!(log.contains("3 sessions processed, 0 already done, 0 failed"), "{log}");
    assert!(!dir.path().join("My").exists() && !proj.join("My").exists(), "no stray file from an unquoted path");
    // the systemd service as written: a rerun finds them done
    let service = std::fs::read_to_string(proj.join("pipelines/meta-nightly.service")).unwrap();
    let meta_path = binary().display().to_string();
    let out = run_unit(&service, "\u{0}", &proj, &meta_path);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 sessions processed, 3 already done"));
    let nightly = std::fs::read_to_string(proj.join("pipelines/nightly.toml")).unwrap();
    assert!(nightly.contains("frame = \"fit\""), "the nightly pipeline identifies the frame, as the shipped one");
}
