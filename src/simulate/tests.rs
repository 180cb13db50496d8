use super::*;
use crate::machine::Machine;
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

fn spec(m: &Machine) -> SimSpec {
    SimSpec {
        truth: m.nominal(),
        placement: Placement::default(),
        noise_mm: [0.0; 3],
        retract_mm: 150.0,
        n_identify: 10,
        n_verify: 2,
        strokes: m.joints.iter().map(|j| j.measure).collect(),
        line_points: 8,
        seed: 3,
        given: Vec::new(),
        tests: Default::default(),
    }
}

#[test]
fn session_has_every_point_and_axis_row() {
    let m = compound5();
    let s = simulate(&m, &spec(&m));
    // O + 2 lines of 8 + 12 poses of 2 points
    assert_eq!(s.points.len(), 1 + 16 + 24);
    assert_eq!(s.axes.len(), 1 + 16 + 12);
    assert_eq!(s.poses.iter().filter(|p| p.set == Set::Verify).count(), 2);
    // lines: the first two prismatic joints, Y then X
    let groups: Vec<&str> = s.points.iter().map(|p| p.group.as_str()).collect();
    assert!(groups.contains(&"LY") && groups.contains(&"LX"));
    for row in s.axes.iter().filter(|r| r.id.starts_with("LX")) {
        let moving: Vec<usize> = (0..5).filter(|&j| row.q[j] != 0.0).collect();
        assert!(moving.iter().all(|&j| m.joints[j].name == "X"));
    }
}

#[test]
fn noise_free_known_frame_gives_the_true_poses() {
    let m = compound5();
    let sp = spec(&m);
    let s = simulate(&m, &sp);
    let obs = observations_known_frame(&s, &sp.placement, Set::Identify);
    assert_eq!(obs.len(), 10);
    for (o, t) in obs.iter().zip(s.poses.iter()) {
        for r in 0..6 {
            assert!((o.y[r] - t.pose[r]).abs() < 1e-9, "{r}: {} vs {}", o.y[r], t.pose[r]);
        }
    }
}

#[test]
fn same_seed_same_session_other_seed_other_session() {
    let m = compound5();
    let mut sp = spec(&m);
    sp.noise_mm = [0.03, 0.07, 0.05];
    let a = simulate(&m, &sp);
    let b = simulate(&m, &sp);
    let d = Dialect::default();
    assert_eq!(sa_writer::render(&m, &a, &d), sa_writer::render(&m, &b, &d));
    sp.seed = 4;
    let c = simulate(&m, &sp);
    assert_ne!(sa_writer::render(&m, &a, &d), sa_writer::render(&m, &c, &d));
}

#[test]
fn dialects_write_what_they_say() {
    let m = compound5();
    let s = simulate(&m, &spec(&m));
    let d = Dialect {
        separator: Separator::Tab,
        names: NameFormat::Point,
        unit: LengthUnit::M,
        line_ending: LineEnding::Crlf,
        bom: true,
        header: true,
        split: true,
        axes_angle_rad: true,
        ..Dialect::default()
    };
    let files = sa_writer::render(&m, &s, &d);
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["frame.txt", "poses.txt", "axes.csv"]);
    let poses = String::from_utf8(files[1].1.clone()).unwrap();
    assert!(poses.starts_with('\u{feff}'));
    assert!(poses.contains("(m)\r\n"));
    assert!(poses.contains("001'\t"));
    assert!(!poses.contains("LX01"));
    let axes = String::from_utf8(files[2].1.clone()).unwrap();
    assert!(axes.starts_with("pose,X[mm],Y[mm],Z[mm],A[rad],B[rad],retract[mm],set\r\n"), "{axes}");
}
