use super::*;
use crate::identify::{self, Problem};
use crate::simulate::{TruthFile, model_frame_observations, random_joints};
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

fn table3(m: &Machine) -> Vec<f64> {
    let t = TruthFile::parse(include_str!("../../pipelines/table3-truth.toml"), Path::new("t.toml")).unwrap();
    m.values_from(&t.parameters).unwrap()
}

fn strokes(m: &Machine) -> Vec<(f64, f64)> {
    m.joints.iter().map(|j| j.measure).collect()
}

#[test]
fn round_trip_reaches_every_target_to_1e_6_mm_and_1e_9() {
    let m = compound5();
    let truth = table3(&m);
    let chain = Chain::new(&m, &truth);
    let qs = random_joints(&strokes(&m), 1000, &mut crate::rng::stream(3, 0));
    let targets: Vec<Pose> = qs.iter().map(|q| chain.pose(q)).collect();
    let out = compensate(&m, &m.nominal(), &truth, &Targets::Poses(targets.clone()), &Default::default());
    for (c, t) in out.iter().zip(&targets) {
        assert_eq!(c.status, Status::Ok, "{t:?}");
        let (p, a) = ik::pose_errors(&chain.pose(&c.corrected), t);
        assert!(p < 1e-6 && a < 1e-9, "round trip {p} mm {a} rad");
    }
}

#[test]
fn compensated_commands_land_within_the_noise_on_the_true_machine() {
    let m = compound5();
    let truth = table3(&m);
    let qs = random_joints(&strokes(&m), 100, &mut crate::rng::stream(8, 0));
    let obs = model_frame_observations(&m, &truth, &qs, Some(&m.sigma), &mut crate::rng::stream(8, 1));
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let fit = identify::identify(&problem, &m.nominal(), &Default::default()).unwrap();
    // a program's nominal commands, and where the nominal model says they go
    let program = random_joints(&strokes(&m), 500, &mut crate::rng::stream(9, 0));
    let out = compensate(&m, &m.nominal(), &fit.params, &Targets::Commands(program.clone()), &Default::default());
    let real = Chain::new(&m, &truth);
    let (mut before, mut after) = (0.0, 0.0);
    for (c, q) in out.iter().zip(&program) {
        assert_eq!(c.status, Status::Ok);
        assert_eq!(&c.nominal, q);
        before += ik::pose_errors(&real.pose(q), &c.target).0;
        after += ik::pose_errors(&real.pose(&c.corrected), &c.target).0;
    }
    let (before, after) = (before / 500.0, after / 500.0);
    eprintln!("uncompensated {before:.4} mm, compensated {after:.4} mm");
    // the noise: 0.03 / 0.07 / 0.05 mm per axis, about 0.09 mm as a norm
    assert!(before > 0.15, "uncompensated error {before}");
    assert!(after < 0.04, "compensated error {after} mm, uncompensated {before} mm");
}

#[test]
fn out_of_range_and_unreachable_targets_are_reported_not_clamped() {
    let m = compound5();
    let nominal = m.nominal();
    let chain = Chain::new(&m, &nominal);
    // the first joint (Y for compound5) at +60 mm is beyond its range (-1280..0): the
    // solution is reported as it is
    let beyond = chain.pose(&[60.0, -100.0, -50.0, 2.0, 1.0]);
    let bad: Pose = [f64::NAN, 0.0, 0.0, 0.0, 0.0, 1.0];
    let out = compensate(&m, &nominal, &nominal, &Targets::Poses(vec![beyond, bad]), &Default::default());
    match &out[0].status {
        Status::OutOfRange(why) => assert!(why.starts_with("Y = 60.0000 mm outside -1280..0"), "{why}"),
        other => panic!("{other:?}"),
    }
    assert!((out[0].corrected[0] - 60.0).abs() < 1e-6, "not clamped");
    assert!(matches!(out[1].status, Status::Unreachable(_)));
    assert!(out[1].corrected.iter().all(|v| v.is_nan()));
    let cmds = compensate(&m, &nominal, &nominal, &Targets::Commands(vec![vec![0.0, 1.0]]), &Default::default());
    assert!(cmds[0].status.as_str().starts_with("invalid"), "{:?}", cmds[0].status);
}

#[test]
fn the_grid_covers_every_combination() {
    let g = grid(&[(0.0, 1.0), (-2.0, 2.0), (5.0, 5.0)], 3);
    assert_eq!(g.len(), 9);
    assert_eq!(g[0], vec![0.0, -2.0, 5.0]);
    assert_eq!(g[8], vec![1.0, 2.0, 5.0]);
}

#[test]
fn a_6r_robot_round_trips_too() {
    // the UR10: six joints for position and tool axis (the turn about the axis free);
    // its commands are corrected so that the true machine goes where the nominal
    // model says the commands go (from the commands: a robot's inverse kinematics has
    // several branches, and the corrected one is the commanded one)
    let m = Machine::from_toml(include_str!("../../pipelines/machines/ur10.toml"), Path::new("ur10.toml")).unwrap();
    let mut truth = m.nominal();
    let mut rng = crate::rng::stream(4, 0);
    use rand::Rng;
    for i in m.identified() {
        truth[i] +=
            if m.params[i].unit == crate::machine::Unit::Deg { 0.05 } else { 0.5 } * rng.random_range(-1.0..1.0);
    }
    // away from the UR's singularities (elbow stretched: q3 = 0; wrist: q5 = 0),
    // where no program of a robot goes
    let strokes = [(-60.0, 60.0), (-150.0, -30.0), (20.0, 140.0), (-60.0, 60.0), (20.0, 140.0), (-60.0, 60.0)];
    let program = random_joints(&strokes, 200, &mut crate::rng::stream(4, 1));
    let out = compensate(&m, &m.nominal(), &truth, &Targets::Commands(program.clone()), &Default::default());
    let (nominal, real) = (Chain::new(&m, &m.nominal()), Chain::new(&m, &truth));
    let mut ok = 0;
    for (c, q) in out.iter().zip(&program) {
        match &c.status {
            Status::Ok => ok += 1,
            // next to a singularity (the wrist centre over joint 1's axis) the damped
            // steps crawl: reported, never a wrong command (measured: 1 of 200)
            Status::Unreachable(why) => {
                assert!(why.contains("unreachable"), "{why}");
                continue;
            }
            other => panic!("{q:?}: {other:?}"),
        }
        let (p, a) = ik::pose_errors(&real.pose(&c.corrected), &nominal.pose(q));
        assert!(p < 1e-6 && a < 1e-9, "round trip {p} mm {a} rad");
        // the smallest change: the correction stays near the command
        assert!(c.corrected.iter().zip(q).all(|(a, b)| (a - b).abs() < 5.0), "{:?} from {q:?}", c.corrected);
    }
    assert!(ok >= 198, "{ok} of 200 commands compensated");
}
