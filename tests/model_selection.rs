//! `identify = "auto"`, the model chosen by its prediction, measured against the truth:
//! random serial chains (4 to 8 joints, URDF links with the six placement errors of
//! every joint and an offset each) with known errors, an error the model lacks (a
//! gravity-like sag of the second joint) and noise, 30 to 200 poses. The chosen model's
//! error on 400 fresh poses is compared with the best of the nested candidates (the
//! oracle, which knows the fresh poses). And the choice does not depend on the scale
//! of the sigmas.

use meta::fit::{PoseIn, Request, Settings, select};
use meta::identify::{self, FitOptions, Observation, Problem};
use meta::machine::Machine;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// A random chain of `n` joints as a machine file: `urdf` links, their origins and
/// axes drawn, every origin's six placement errors and an offset per joint, a base
/// frame and a tool point.
fn chain_text(n: usize, rng: &mut ChaCha8Rng) -> String {
    let mut joints = String::new();
    let mut params = String::new();
    let mut links = String::from("[[link]]\nname = \"base\"\ntype = \"frame\"\n");
    let mut param = |name: &str, unit: &str| {
        params += &format!("[[parameter]]\nname = \"{name}\"\nunit = \"{unit}\"\nnominal = 0.0\nidentify = true\n")
    };
    for f in ["x", "y", "z", "rx", "ry", "rz"] {
        param(&format!("base_{f}"), if f.starts_with('r') { "deg" } else { "mm" });
        links += &format!("{f} = \"base_{f}\"\n");
    }
    for j in 0..n {
        joints += &format!("[[joint]]\nname = \"q{j}\"\nkind = \"revolute\"\nrange = [-170.0, 170.0]\n");
        links += &format!("[[link]]\nname = \"l{j}\"\ntype = \"urdf\"\nmotion = \"revolute\"\n");
        let axis = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]][rng.random_range(0..3)];
        links += &format!("axis = [{}, {}, {}]\n", axis[0], axis[1], axis[2]);
        for (f, unit) in [("x", "mm"), ("y", "mm"), ("z", "mm"), ("roll", "deg"), ("pitch", "deg"), ("yaw", "deg")] {
            let nominal: f64 =
                if unit == "mm" { rng.random_range(-150.0..150.0) } else { 90.0 * rng.random_range(-1i32..=1) as f64 };
            param(&format!("d{f}{j}"), unit);
            links += &format!("{f} = \"{nominal} + d{f}{j}\"\n");
        }
        param(&format!("off{j}"), "deg");
        links += &format!("q = \"q{j} + off{j}\"\n");
    }
    links += "[[link]]\nname = \"tool\"\ntype = \"frame\"\nx = \"tool_x\"\ny = \"tool_y\"\nz = \"100 + tool_z\"\nrx = \"0\"\nry = \"0\"\nrz = \"0\"\n";
    for f in ["x", "y", "z"] {
        param(&format!("tool_{f}"), "mm");
    }
    format!(
        "[machine]\nname = \"random{n}\"\nidentify = \"auto\"\n{joints}{params}{links}[sigma]\nx = 0.05\ny = 0.05\nz = 0.05\ni = 0.0003\nj = 0.0003\nk = 0.0003\n"
    )
}

/// The truth: placement errors of a few tenths (each parameter's own size drawn, so
/// that some matter and many do not), the base a few mm and degrees off.
fn truth(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<f64> {
    m.params
        .iter()
        .map(|p| {
            let size = if p.name.starts_with("base") { 3.0 } else { 0.4 * rng.random::<f64>().powi(3) };
            let unit = if p.unit == meta::machine::Unit::Deg { 0.1 } else { 1.0 };
            size * unit * rng.random_range(-1.0..1.0)
        })
        .collect()
}

/// `count` poses of the truth, with a sag the model lacks (0.3 mm times the sine of
/// the second joint, along z) and noise of 0.05 mm, positions only.
fn poses(m: &Machine, truth: &[f64], count: usize, rng: &mut ChaCha8Rng) -> Vec<Observation> {
    let noise = Normal::new(0.0, 0.05).unwrap();
    (0..count)
        .map(|_| {
            let q: Vec<f64> = m.joints.iter().map(|_| rng.random_range(-150.0..150.0)).collect();
            let p = meta::kinematics::pose(m, truth, &q);
            let sag = 0.3 * q[1].to_radians().sin();
            let y = [p[0] + noise.sample(rng), p[1] + noise.sample(rng), p[2] + sag + noise.sample(rng), 0.0, 0.0, 1.0];
            Observation { q, y, std: None, rot: None, axes: None, cov: None }
        })
        .collect()
}

/// A random chain of `joints` joints (a machine, its truth) drawn from `seed`, `count`
/// poses of it, and the stream for any further draws.
fn random_case(seed: u64, joints: usize, count: usize) -> (Machine, Vec<f64>, Vec<Observation>, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let m = Machine::from_toml(&chain_text(joints, &mut rng), Path::new("random.toml")).unwrap();
    let t = truth(&m, &mut rng);
    let train = poses(&m, &t, count, &mut rng);
    (m, t, train, rng)
}

fn pose_in(obs: &[Observation]) -> Vec<PoseIn> {
    obs.iter()
        .enumerate()
        .map(|(i, o)| PoseIn {
            pose: format!("{i:05}"),
            verify: false,
            obs: o.clone(),
            source: "simulated".into(),
            line: i + 1,
            env: None,
        })
        .collect()
}

fn settings(m: &Machine, sigma_factor: f64) -> Settings {
    let mut s = Settings::new(m, &Request { folds: 5, bootstrap: 0, seed: 1, ..Default::default() }).unwrap();
    s.sigma = identify::position_only(s.sigma.map(|v| v * sigma_factor));
    s
}

/// The fit of the model `free` on `train`, and its position RMS on `test` (mm).
fn held_out(m: &Machine, train: &[Observation], test: &[Observation], free: &[usize], s: &Settings) -> (Vec<f64>, f64) {
    let problem = Problem::new(m, train, free.to_vec(), s.sigma).unwrap();
    let fit = identify::solve(&problem, &m.nominal(), &FitOptions::default());
    let r = identify::residuals(m, &fit.params, test);
    (fit.params, meta::fit::reverify::position_rms(&r))
}

/// The cases of the benchmark: 40 were too few to tell 87.5 % from 90 % (the
/// binomial standard error at 90 % is 4.7 points at 40 cases, 1.2 at 600).
const CHAINS: usize = 600;

#[test]
fn the_chosen_model_predicts_within_5_percent_of_the_best_nested_one_in_9_of_10_chains() {
    let mut within = 0;
    // log of the chosen model's held-out error over the structural rule's (every
    // parameter the poses can separate), summed over the cases of 60 poses or more
    let (mut log_ratio_to_structural, mut large) = (0.0, 0);
    let sizes = [30, 60, 100, 200];
    let mut within_by_size = [0usize; 4];
    let mut misses = Vec::new();
    for case in 0..CHAINS {
        let n = 4 + case % 5;
        let count = sizes[case % 4];
        let (m, t, train, mut rng) = random_case(1000 + case as u64, n, count);
        let test = poses(&m, &t, 400, &mut rng);
        let s = settings(&m, 1.0);
        let (chosen, sel) = select::select(&m, &pose_in(&train), &s).unwrap();
        let (_, mine) = held_out(&m, &train, &test, &chosen, &s);
        let order: Vec<usize> = sel.order.iter().map(|n| m.param_index(n).unwrap()).collect();
        let first = sel.candidates[0].size;
        let nested: Vec<f64> = (first..=order.len())
            .map(|k| {
                let mut free = order[..k].to_vec();
                free.sort_unstable();
                held_out(&m, &train, &test, &free, &s).1
            })
            .collect();
        let oracle = nested.iter().copied().fold(f64::INFINITY, f64::min);
        let structural = *nested.last().unwrap();
        if count >= 60 {
            log_ratio_to_structural += (mine / structural).ln();
            large += 1;
        }
        if mine <= 1.05 * oracle {
            within += 1;
            within_by_size[case % 4] += 1;
        } else {
            misses.push(format!(
                "case {case}: {n} joints, {count} poses, chose {} of {}: {mine:.4} mm, oracle {oracle:.4} mm, all {structural:.4} mm",
                sel.chosen,
                order.len(),
            ));
        }
    }
    let by_size: Vec<String> =
        sizes.iter().zip(within_by_size).map(|(p, w)| format!("{w} of {} at {p} poses", CHAINS / 4)).collect();
    let mean_ratio = (log_ratio_to_structural / large as f64).exp();
    let report = format!(
        "beyond 5 % of the oracle:\n{}\nwithin 5 % of the oracle: {within} of {CHAINS} ({}); held-out error over the structural rule's at 60 poses or more: {mean_ratio:.3} (geometric mean)",
        misses.join("\n"),
        by_size.join(", ")
    );
    println!("{report}");
    // the target, 9 in 10 (measured: 543 of 600, docs/validation.md). The
    // misses are mostly at 30 poses, in these chains whose truth has every error (the
    // full model is nearly always the oracle, and the one-standard-error rule takes fewer)
    assert!(within * 10 >= CHAINS * 9, "{within} of {CHAINS} within 5 %:\n{report}");
    assert!(mean_ratio < 1.03, "the chosen model predicts worse than every parameter: {mean_ratio}\n{report}");
}

#[test]
fn every_candidate_is_scored_when_a_fold_holds_fewer_residuals_than_it_has_parameters() {
    // 30 poses of positions in the selection's 10 folds: 9 held-out residuals per
    // fold, against models of up to 34 parameters (each fitted on the other 27 poses)
    let (m, _, train, _) = random_case(1004, 8, 30);
    let (_, sel) = select::select(&m, &pose_in(&train), &settings(&m, 1.0)).unwrap();
    let largest = sel.candidates.last().unwrap();
    assert!(largest.size > 18, "the case has models larger than a fold's residuals: {}", largest.size);
    let unscored: Vec<usize> = sel.candidates.iter().filter(|c| !c.score.is_finite()).map(|c| c.size).collect();
    assert!(unscored.is_empty(), "candidates without a score: {unscored:?}");
}

#[test]
fn the_choice_and_the_fit_do_not_depend_on_the_scale_of_the_sigmas() {
    for case in 0..4 {
        let (m, _, train, _) = random_case(77 + case, 5 + case as usize, 80);
        let (a, sa) = select::select(&m, &pose_in(&train), &settings(&m, 1.0)).unwrap();
        let (b, sb) = select::select(&m, &pose_in(&train), &settings(&m, 10.0)).unwrap();
        assert_eq!(sa.order, sb.order, "case {case}: the same order");
        assert_eq!(a, b, "case {case}: the same model");
        let (pa, _) = held_out(&m, &train, &train, &a, &settings(&m, 1.0));
        let (pb, _) = held_out(&m, &train, &train, &b, &settings(&m, 10.0));
        for (x, y) in pa.iter().zip(&pb) {
            assert!((x - y).abs() < 1e-6 * (1.0 + x.abs()), "case {case}: the same fit: {x} vs {y}");
        }
    }
}

#[test]
fn the_choice_does_not_depend_on_the_folds_of_the_validation_reported() {
    let (m, _, train, _) = random_case(91, 6, 60);
    let mut chosen = Vec::new();
    for folds in [0, 2, 5, 10] {
        let mut s = settings(&m, 1.0);
        s.folds = folds;
        let (free, sel) = select::select(&m, &pose_in(&train), &s).unwrap();
        assert_eq!(sel.folds, select::SELECTION_FOLDS, "--folds {folds}");
        chosen.push(free);
    }
    assert!(chosen.windows(2).all(|w| w[0] == w[1]), "one model for every --folds: {chosen:?}");
}

#[test]
fn a_session_of_fewer_poses_than_the_selection_has_folds_is_scored_leave_one_out() {
    let (m, _, train, _) = random_case(92, 4, 8);
    // a model small enough for 8 poses' 24 residuals
    let mut s = settings(&m, 1.0);
    s.free.truncate(14);
    let (_, sel) = select::select(&m, &pose_in(&train), &s).unwrap();
    assert_eq!(sel.folds, 8);
    assert!(sel.candidates.iter().any(|c| c.score.is_finite()), "{:?}", sel.candidates);
}
