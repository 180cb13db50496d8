//! Any serial chain, its base frame identified with the model: noise-free simulated
//! sessions of a 6R robot with base and tool (ur10), of a chain with compliance terms
//! (ur10-compliance), of a modified D-H chain, and of compound5 with a base frame
//! link, measured in tracker coordinates (positions, a tool axis, or a 6-DoF probe's
//! orientation) and started from the
//! Kabsch registration of a perturbed nominal model, are recovered exactly.

use meta::identify::{self, FitOptions, Problem, registration};
use meta::machine::Machine;
use meta::simulate::{model_frame_observations, random_joints};
use std::path::Path;

fn load(name: &str) -> Machine {
    Machine::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/machines").join(name)).unwrap()
}

/// A modified D-H 4R arm with a base frame and a tool offset.
const MDH: &str = r#"
[machine]
name = "mdh4"
identify = "auto"
[[joint]]
name = "q1"
kind = "revolute"
range = [-170.0, 170.0]
[[joint]]
name = "q2"
kind = "revolute"
range = [-120.0, 120.0]
[[joint]]
name = "q3"
kind = "revolute"
range = [-150.0, 150.0]
[[joint]]
name = "q4"
kind = "revolute"
range = [-180.0, 180.0]
"#;

/// An identified parameter, as a machine file declares it.
fn parameter(name: &str, unit: &str, nominal: f64) -> String {
    format!("[[parameter]]\nname = \"{name}\"\nunit = \"{unit}\"\nnominal = {nominal}\nidentify = true\n\n")
}

/// The parameters of a base frame (bx .. brz, nominal 0).
fn base_parameters() -> String {
    [("bx", "mm"), ("by", "mm"), ("bz", "mm"), ("brx", "deg"), ("bry", "deg"), ("brz", "deg")]
        .iter()
        .map(|(n, u)| parameter(n, u, 0.0))
        .collect()
}

/// The base frame link the tracker's frame is identified in.
const BASE_LINK: &str = "[[link]]\nname = \"base\"\ntype = \"frame\"\nx = \"bx\"\ny = \"by\"\nz = \"bz\"\nrx = \"brx\"\nry = \"bry\"\nrz = \"brz\"\n\n";

fn mdh_machine() -> Machine {
    let mut s = MDH.to_string() + &base_parameters();
    let mut par = |n: &str, unit: &str, v: f64| s += &parameter(n, unit, v);
    let geo = [(0.0, 0.0, 300.0), (-90.0, 50.0, 0.0), (0.0, 400.0, 0.0), (-90.0, 30.0, 350.0)];
    for (k, (alpha, a, d)) in geo.iter().enumerate() {
        par(&format!("alpha{k}"), "deg", *alpha);
        par(&format!("a{k}"), "mm", *a);
        par(&format!("theta{k}"), "deg", 0.0);
        par(&format!("d{k}"), "mm", *d);
    }
    for (n, v) in [("tx", 10.0), ("ty", -5.0), ("tz", 120.0)] {
        par(n, "mm", v);
    }
    s += BASE_LINK;
    for k in 0..4 {
        s += &format!(
            "[[link]]\nname = \"l{k}\"\ntype = \"mdh\"\nalpha = \"alpha{k}\"\na = \"a{k}\"\ntheta = \"theta{k} + q{}\"\nd = \"d{k}\"\n",
            k + 1
        );
    }
    s += "[[link]]\nname = \"tool\"\ntype = \"frame\"\nx = \"tx\"\ny = \"ty\"\nz = \"tz\"\nrx = \"0\"\nry = \"0\"\nrz = \"0\"\n";
    Machine::from_toml(&s, Path::new("mdh4.toml")).unwrap()
}

/// compound5 behind a base frame link (the tracker's frame, identified), as
/// `frame = "fit"` gives it; at a zero base, the same kinematics as compound5.
fn compound5_in_tracker() -> Machine {
    let m = load("compound5.toml");
    let f = meta::machine::tracker_frame::with_base_frame(&m).unwrap();
    let q = vec![-120.0, 80.0, -30.0, 4.0, -7.0];
    let (a, b) = (meta::kinematics::pose(&m, &m.nominal(), &q), meta::kinematics::pose(&f, &f.nominal(), &q));
    assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12), "{a:?} vs {b:?}");
    f
}

/// What the simulated poses measure.
#[derive(Clone, Copy, PartialEq)]
enum Measures {
    Positions,
    /// Position and tool axis (P and P').
    Axis,
    /// Position and orientation (a 6-DoF probe): rotation-vector residuals.
    Pose6,
}

/// The observations of `truth`, with the orientation as a rotation vector where the
/// poses measure it.
fn observe(m: &Machine, truth: &[f64], qs: &[Vec<f64>], seed: u64, measures: Measures) -> Vec<identify::Observation> {
    let mut obs = model_frame_observations(m, truth, qs, None, &mut meta::rng::stream(seed, 2));
    if measures == Measures::Pose6 {
        let chain = meta::kinematics::Chain::new(m, truth);
        for o in &mut obs {
            let v = meta::kinematics::so3::log(&chain.pose_and_rotation(&o.q).1);
            o.rot = Some([v[0], v[1], v[2]]);
        }
    }
    obs
}

/// Truth: nominal with every identified parameter moved, the base a few metres away
/// at an arbitrary rotation; the fit starts from nominal registered onto the poses.
fn recovers(m: &Machine, seed: u64, measures: Measures) {
    let free = m.identified();
    let mut truth = m.nominal();
    let mut rng = meta::rng::stream(seed, 7);
    use rand::Rng;
    for &i in &free {
        let p = &m.params[i];
        let big = p.name.starts_with("base_") || ["bx", "by", "bz", "brx", "bry", "brz"].contains(&p.name.as_str());
        truth[i] += match (p.unit, big) {
            (meta::machine::Unit::Mm, true) => rng.random_range(-3000.0..3000.0),
            (meta::machine::Unit::Deg, true) => rng.random_range(-170.0..170.0),
            (meta::machine::Unit::Mm, false) => rng.random_range(-0.5..0.5),
            (meta::machine::Unit::Deg, false) => rng.random_range(-0.05..0.05),
        };
    }
    // the base's ry is kept away from +-90 (the intrinsic XYZ angles' singularity);
    // a probe's rotation on the flange is anything
    if let Some(i) = m.param_index("bry").or(m.param_index("base_ry")) {
        truth[i] = truth[i].clamp(-60.0, 60.0);
    }
    for (name, v) in [("tool_rx", 35.0), ("tool_ry", -50.0), ("tool_rz", 120.0)] {
        if let Some(i) = m.param_index(name) {
            truth[i] = v;
        }
    }
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs = random_joints(&strokes, 60, &mut meta::rng::stream(seed, 1));
    let obs = observe(m, &truth, &qs, seed, measures);
    let sigma = if measures == Measures::Positions { identify::position_only(m.sigma) } else { m.sigma };
    let reg = registration::start(m, &m.nominal(), &obs).unwrap();
    // what the poses cannot tell apart is held (as identify = "auto" does), at its
    // truth; the truth changes with it, so the analysis is repeated on its poses
    let (mut free, mut held): (Vec<usize>, Vec<String>) = (free, Vec::new());
    let mut obs;
    let mut start = reg.start.clone();
    loop {
        for (i, p) in m.params.iter().enumerate() {
            if held.contains(&p.name) {
                truth[i] = m.nominal()[i];
                start[i] = truth[i];
            }
        }
        obs = observe(m, &truth, &qs, seed, measures);
        let problem = Problem::new(m, &obs, free.clone(), sigma).unwrap();
        let ident = identify::identifiability::analyse(&problem, &start, &Default::default());
        if ident.is_identifiable() {
            break;
        }
        assert!(!ident.proposed_fix.is_empty(), "{}: {}", m.name, ident.refusal());
        free.retain(|&i| !ident.proposed_fix.contains(&m.params[i].name));
        held.extend(ident.proposed_fix);
    }
    let problem = Problem::new(m, &obs, free, sigma).unwrap();
    let fit = identify::identify(&problem, &start, &FitOptions::default()).unwrap();
    assert!(fit.converged(), "{}: {:?}", m.name, fit.termination);
    let chain = meta::kinematics::Chain::new(m, &fit.params);
    let worst = obs
        .iter()
        .map(|o| {
            let p = chain.pose(&o.q);
            ((p[0] - o.y[0]).powi(2) + (p[1] - o.y[1]).powi(2) + (p[2] - o.y[2]).powi(2)).sqrt()
        })
        .fold(0.0f64, f64::max);
    assert!(worst < 1e-6, "{} seed {seed}: worst position residual {worst:.3e} mm", m.name);
    if measures == Measures::Pose6 {
        let angle: f64 =
            identify::residuals(m, &fit.params, &obs).iter().map(|r| identify::error_norms(r).1).fold(0.0, f64::max);
        assert!(angle < 1e-9, "{} seed {seed}: worst rotation residual {angle:.3e} rad", m.name);
    }
    for (c, &i) in fit.free.iter().enumerate() {
        let scale = if m.params[i].unit == meta::machine::Unit::Deg { 1e-7 } else { 1e-6 };
        assert!(
            (fit.identified[c] - truth[i]).abs() < scale * truth[i].abs().max(1.0),
            "{} seed {seed}: {} identified {} truth {}",
            m.name,
            m.params[i].name,
            fit.identified[c],
            truth[i]
        );
    }
}

#[test]
fn a_6r_robot_with_base_and_tool_is_recovered_exactly() {
    for seed in 1..4 {
        recovers(&load("ur10.toml"), seed, Measures::Positions);
    }
}

#[test]
fn a_6r_robot_measured_with_a_6dof_probe_is_recovered_with_its_probe_rotation() {
    // rotation-vector residuals; the probe's rotation on the flange (35, -50, 120 deg)
    // comes from the registration's chordal mean, then the fit
    for seed in 1..3 {
        recovers(&load("ur10.toml"), seed, Measures::Pose6);
    }
}

#[test]
fn a_chain_with_compliance_terms_is_recovered_exactly() {
    recovers(&load("ur10-compliance.toml"), 5, Measures::Positions);
}

#[test]
fn a_modified_dh_chain_is_recovered_exactly() {
    for seed in 1..3 {
        recovers(&mdh_machine(), seed, Measures::Positions);
    }
}

#[test]
fn compound5_with_its_frame_identified_is_recovered_exactly() {
    // with its tool axis measured (P and P'), as a machine tool is
    recovers(&compound5_in_tracker(), 3, Measures::Axis);
}

#[test]
fn the_registration_starts_the_base_and_the_tool_offset() {
    // the geometry nominal, the base metres away and the tool 160 mm from its nominal:
    // base and tool come out of the closed-form registration alone
    let m = load("ur10.toml");
    let mut truth = m.nominal();
    for (name, v) in [
        ("base_x", 812.0),
        ("base_y", -3400.0),
        ("base_z", 640.0),
        ("base_rx", 12.0),
        ("base_ry", -25.0),
        ("base_rz", 140.0),
        ("tool_x", 30.0),
        ("tool_y", -20.0),
        ("tool_z", 250.0),
    ] {
        truth[m.param_index(name).unwrap()] = v;
    }
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs = random_joints(&strokes, 50, &mut meta::rng::stream(9, 1));
    let obs = model_frame_observations(&m, &truth, &qs, None, &mut meta::rng::stream(9, 2));
    let reg = registration::start(&m, &m.nominal(), &obs).unwrap();
    assert!(reg.rms_mm < 1e-6, "rms {}", reg.rms_mm);
    for name in ["base_x", "base_y", "base_z", "base_rx", "base_ry", "base_rz", "tool_x", "tool_y", "tool_z"] {
        let i = m.param_index(name).unwrap();
        assert!((reg.start[i] - truth[i]).abs() < 1e-6, "{name}: {} vs {}", reg.start[i], truth[i]);
    }
}
