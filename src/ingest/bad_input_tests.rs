//! Each kind of bad input: fatal ones stop with a message naming file, line and what
//! to do; pose-level ones reject the pose with its reason while the rest goes on.

use super::session::{IngestError, IngestOptions, Ingested, ingest};
use crate::machine::Machine;
use crate::simulate::{self, Dialect, Placement, SimSpec, sa_writer};
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

/// A small clean session: (points.txt, axes.csv) as text.
fn session() -> (String, String) {
    let m = compound5();
    let sp = SimSpec {
        truth: m.nominal(),
        placement: Placement::default(),
        noise_mm: [0.01; 3],
        retract_mm: 150.0,
        n_identify: 8,
        n_verify: 2,
        strokes: m.joints.iter().map(|j| j.measure).collect(),
        line_points: 5,
        seed: 1,
        given: Vec::new(),
        tests: Default::default(),
    };
    let s = simulate::simulate(&m, &sp);
    let files = sa_writer::render(&m, &s, &Dialect::default());
    (String::from_utf8(files[0].1.clone()).unwrap(), String::from_utf8(files[1].1.clone()).unwrap())
}

fn run_files(sa: &[(&str, &str)], axes: &str) -> Result<Ingested, IngestError> {
    let sa: Vec<(String, Vec<u8>)> = sa.iter().map(|(n, t)| (n.to_string(), t.as_bytes().to_vec())).collect();
    ingest(&sa, ("axes.csv", axes.as_bytes()), &compound5(), &IngestOptions::default())
}

fn run(sa: &str, axes: &str) -> Result<Ingested, IngestError> {
    run_files(&[("points.txt", sa)], axes)
}

fn fatal(sa: &str, axes: &str, needles: &[&str]) {
    let e = run(sa, axes).expect_err("must stop").to_string();
    for n in needles {
        assert!(e.contains(n), "`{e}` should contain `{n}`");
    }
}

/// Ingest goes on; the pose or point `name` is rejected with a reason containing `needle`.
fn rejected(sa: &str, axes: &str, name: &str, needle: &str) -> Ingested {
    let ing = run(sa, axes).expect("must go on");
    assert!(
        ing.rejects.iter().any(|r| r.name == name && r.reason.contains(needle)),
        "no reject of {name} with `{needle}` in {:#?}",
        ing.rejects
    );
    ing
}

/// Remove the lines of `sa` whose text contains `needle`.
fn without(text: &str, needle: &str) -> String {
    text.lines().filter(|l| !l.contains(needle)).map(|l| format!("{l}\n")).collect()
}

#[test]
fn clean_session_ingests_whole() {
    let (sa, axes) = session();
    let ing = run(&sa, &axes).unwrap();
    assert!(ing.rejects.is_empty(), "{:?}", ing.rejects);
    assert_eq!(ing.poses.len(), 10);
}

#[test]
fn missing_origin_is_fatal() {
    let (sa, axes) = session();
    fatal(&without(&sa, ",  O,  O,"), &axes, &["no origin point `O`", "all axes at zero"]);
}

#[test]
fn too_few_line_points_is_fatal() {
    let (sa, axes) = session();
    let sa = without(&without(&without(&sa, "LX03"), "LX04"), "LX05");
    fatal(&sa, &axes, &["axis X", "2 points", "at least 3"]);
}

#[test]
fn line_point_moving_another_axis_is_rejected() {
    let (sa, axes) = session();
    let axes = axes
        .lines()
        .map(|l| if l.starts_with("LY02,") { l.replacen(",0.0000,", ",-5.0000,", 1) } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n");
    let axes = format!("{axes}\n");
    // LY02 row: X is the first value, Y the second: moving X as well
    let ing = rejected(&sa, &axes, "LY02", "moves X");
    assert_eq!(ing.poses.len(), 10);
}

#[test]
fn unpaired_tips_are_rejected() {
    let (sa, axes) = session();
    let no_retracted = without(&sa, "P',  003,");
    let ing = rejected(&no_retracted, &axes, "003", "tip without retracted tip");
    assert_eq!(ing.poses.len(), 9);
    let no_tip = without(&sa, "P,  004,");
    rejected(&no_tip, &axes, "004", "retracted tip without tip");
}

#[test]
fn points_and_axis_rows_must_pair() {
    let (sa, axes) = session();
    rejected(&sa, &without(&axes, "005,"), "005", "no row `005` in the axis log");
    let extra = format!("{axes}099,-1.0000,-1.0000,-1.0000,0.0000,0.0000,150.000000,identify\n");
    rejected(&sa, &extra, "099", "no measured point");
}

#[test]
fn duplicates_and_sa_renames_are_rejected_naming_both_lines() {
    let (sa, axes) = session();
    let dup_line = sa.lines().find(|l| l.contains(",  P,  006,")).unwrap().to_string();
    let twice = format!("{sa}{dup_line}\n");
    let ing = rejected(&twice, &axes, "006", "measured more than once");
    let r = ing.rejects.iter().find(|r| r.name == "006").unwrap();
    assert!(r.reason.matches("points.txt line").count() == 2, "{}", r.reason);
    for renamed in ["006*", "006-2"] {
        let t = format!("{sa}{}\n", dup_line.replace("006", renamed));
        rejected(&t, &axes, "006", "measured more than once");
    }
}

#[test]
fn bad_numbers_are_rejected() {
    let (sa, axes) = session();
    for bad in ["abc", "NaN", "inf", "-Infinity"] {
        let line = sa.lines().find(|l| l.contains(",  P,  007,")).unwrap();
        let mut parts: Vec<&str> = line.split(",  ").collect();
        parts[3] = bad;
        let broken = sa.replace(line, &parts.join(",  "));
        let ing = run(&broken, &axes).unwrap();
        assert!(ing.rejects.iter().any(|r| r.name == "007" && r.reason.contains("X =")), "{bad}: {:?}", ing.rejects);
        assert!(
            ing.rejects.iter().any(|r| r.name == "007" && r.reason.contains("tip without"))
                || ing.rejects.iter().any(|r| r.name == "007" && r.reason.contains("retracted tip without"))
        );
        assert_eq!(ing.poses.len(), 9);
    }
}

#[test]
fn truncated_last_line_is_rejected() {
    let (sa, axes) = session();
    let cut = sa.trim_end();
    let cut = &cut[..cut.len() - 8];
    let ing = run(cut, &axes).unwrap();
    assert!(ing.rejects.iter().any(|r| r.reason.contains("truncated")), "{:?}", ing.rejects);
}

#[test]
fn unknown_unit_is_fatal() {
    let (sa, axes) = session();
    fatal(&sa.replace("(mm)", "(yd)"), &axes, &["points.txt, line 3", "unknown length unit `yd`"]);
    let bad_axes = axes.replacen("A[deg]", "A[grad]", 1);
    fatal(&sa, &bad_axes, &["axes.csv, line 1", "unknown unit `grad`"]);
}

#[test]
fn retraction_off_the_command_is_rejected() {
    let (sa, axes) = session();
    let axes = axes
        .lines()
        .map(|l| if l.starts_with("008,") { l.replace(",150.000000,", ",100.000000,") } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n");
    rejected(&sa, &format!("{axes}\n"), "008", "measured retraction");
}

#[test]
fn empty_and_binary_files_are_fatal() {
    let (sa, axes) = session();
    fatal("", &axes, &["points.txt", "empty"]);
    let e = run_files(&[("points.txt", &sa), ("junk.txt", "\u{0}\u{1}\u{2}PK\u{3}\u{4}")], &axes).unwrap_err();
    assert!(e.to_string().contains("junk.txt") && e.to_string().contains("binary"), "{e}");
    fatal(&sa, "", &["axes.csv", "empty"]);
}

#[test]
fn files_in_different_units_are_fatal() {
    let (sa, axes) = session();
    let frame: String = sa
        .lines()
        .filter(|l| l.starts_with("//") || l.contains(",  O,") || l.contains(",  L"))
        .map(|l| format!("{l}\n"))
        .collect();
    let poses: String =
        sa.lines().filter(|l| l.starts_with("//") || l.contains(",  P")).map(|l| format!("{l}\n")).collect();
    assert!(run_files(&[("frame.txt", &frame), ("poses.txt", &poses)], &axes).is_ok());
    let poses_m = poses.replace("(mm)", "(m)");
    let e = run_files(&[("frame.txt", &frame), ("poses.txt", &poses_m)], &axes).unwrap_err().to_string();
    assert!(e.contains("frame.txt is in mm but poses.txt is in m"), "{e}");
}
