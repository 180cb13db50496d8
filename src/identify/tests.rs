use super::diagnostics;
use super::synthetic::{model_frame_observations, random_joints};
use super::*;
use crate::machine::{Machine, Unit};
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

fn table3(m: &Machine) -> Vec<f64> {
    #[derive(serde::Deserialize)]
    struct Truth {
        parameters: std::collections::BTreeMap<String, f64>,
    }
    let t: Truth = toml::from_str(include_str!("../../pipelines/table3-truth.toml")).unwrap();
    m.values_from(&t.parameters).unwrap()
}

fn half_strokes(m: &Machine) -> Vec<(f64, f64)> {
    m.joints.iter().map(|j| j.measure).collect()
}

fn poses(m: &Machine, n: usize, seed: u64) -> Vec<Vec<f64>> {
    random_joints(&half_strokes(m), n, &mut crate::rng::stream(seed, 0))
}

#[test]
fn noise_free_recovers_every_parameter() {
    let m = compound5();
    let truth = table3(&m);
    let qs = poses(&m, 100, 1);
    let obs = model_frame_observations(&m, &truth, &qs, None, &mut crate::rng::stream(1, 1));
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let fit = identify(&problem, &m.nominal(), &FitOptions::default()).unwrap();
    assert!(fit.converged(), "{:?}", fit.termination);
    for (c, &i) in fit.free.iter().enumerate() {
        let err = (fit.identified[c] - truth[i]).abs();
        assert!(err < 1e-6, "{}: {} vs {} (err {err:e})", m.params[i].name, fit.identified[c], truth[i]);
    }
    assert!(fit.chi2 < 1e-12);
    assert!(fit.iterations < 30, "took {} iterations", fit.iterations);
}

#[test]
fn identifiability_of_the_sixteen() {
    let m = compound5();
    let qs = poses(&m, 100, 2);
    let obs = model_frame_observations(&m, &m.nominal(), &qs, None, &mut crate::rng::stream(2, 1));
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let rep = identifiability::analyse(&problem, &m.nominal(), &Default::default());
    assert!(rep.is_identifiable(), "{}", rep.refusal());
    assert_eq!(rep.singular_values.len(), 16);
    // model.md: about 650 on the sigma-weighted Jacobian in degrees and millimetres
    assert!(rep.condition_number > 400.0 && rep.condition_number < 1000.0, "cond {}", rep.condition_number);
}

#[test]
fn identifiability_of_all_twenty_finds_the_null_directions() {
    let m = compound5();
    let qs = poses(&m, 100, 3);
    let obs = model_frame_observations(&m, &m.nominal(), &qs, None, &mut crate::rng::stream(3, 1));
    let all: Vec<usize> = (0..m.params.len()).collect();
    let problem = Problem::new(&m, &obs, all.clone(), m.sigma).unwrap();
    let rep = identifiability::analyse(&problem, &m.nominal(), &Default::default());
    assert!(!rep.is_identifiable());
    let structural: Vec<&Direction> = rep.undetermined.iter().filter(|d| d.kind == DirectionKind::Structural).collect();
    let practical: Vec<&Direction> = rep.undetermined.iter().filter(|d| d.kind == DirectionKind::Practical).collect();
    assert_eq!(structural.len(), 3, "{}", rep.refusal());
    assert_eq!(practical.len(), 1, "{}", rep.refusal());
    // exact nulls: combinations of d4, L3, L2, a2, a3 and a few angles
    let allowed_lengths = ["d4", "L3", "L2", "a2", "a3"];
    for d in &structural {
        let lengths: Vec<&str> = d
            .components
            .iter()
            .map(|(n, _)| n.as_str())
            .filter(|n| m.params[m.param_index(n).unwrap()].unit == Unit::Mm)
            .collect();
        assert!(lengths.iter().all(|n| allowed_lengths.contains(n)), "unexpected lengths in {:?}", d.components);
    }
    // nearly null: a1 against L1, singular value about 0.2
    let p = practical[0];
    let names: Vec<&str> = p.components.iter().take(2).map(|(n, _)| n.as_str()).collect();
    assert!(names.contains(&"a1") && names.contains(&"L1"), "{:?}", p.components);
    assert!(p.singular_value > 0.05 && p.singular_value < 0.5, "s = {}", p.singular_value);
    // every determined direction is at 10 and more
    let determined = &rep.singular_values[..rep.singular_values.len() - 4];
    assert!(determined.iter().all(|&s| s >= 10.0), "{:?}", rep.singular_values);
    // a proposal that was checked, with as many parameters as undetermined directions
    assert!(rep.proposal_checked);
    assert_eq!(rep.proposed_fix.len(), 4);
    let msg = rep.refusal();
    assert!(msg.contains("identify = false") && msg.contains("--fix"), "{msg}");

    // the fit is refused with that message
    let err = identify(&problem, &m.nominal(), &FitOptions::default()).unwrap_err();
    assert!(matches!(err, IdentifyError::NotIdentifiable(_)));
    assert!(err.to_string().contains("cannot determine"));

    // the paper's choice, fixing a1, a2, a3, d4, is a cure
    let fixed = m.param_indices(&["a1", "a2", "a3", "d4"].map(String::from)).unwrap();
    let free: Vec<usize> = all.iter().copied().filter(|i| !fixed.contains(i)).collect();
    let cured = Problem::new(&m, &obs, free, m.sigma).unwrap();
    assert!(identifiability::analyse(&cured, &m.nominal(), &Default::default()).is_identifiable());
    // and so is the proposal
    let proposed = m.param_indices(&rep.proposed_fix).unwrap();
    let free: Vec<usize> = all.iter().copied().filter(|i| !proposed.contains(i)).collect();
    let cured = Problem::new(&m, &obs, free, m.sigma).unwrap();
    assert!(identifiability::analyse(&cured, &m.nominal(), &Default::default()).is_identifiable());
}

/// Over many seeds the standardised errors (identified - truth) / std are N(0, 1) and
/// the reduced chi2 is near 1: the covariance is honest and the weights are right.
#[test]
fn noisy_fits_are_statistically_consistent() {
    let m = compound5();
    let truth = table3(&m);
    let seeds = 200;
    let mut z = Vec::new();
    let mut red = Vec::new();
    for seed in 0..seeds {
        let qs = poses(&m, 100, 1000 + seed);
        let obs = model_frame_observations(&m, &truth, &qs, Some(&m.sigma), &mut crate::rng::stream(1000 + seed, 1));
        let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
        let fit = identify(&problem, &m.nominal(), &FitOptions::default()).unwrap();
        assert!(fit.converged(), "seed {seed}: {:?}", fit.termination);
        for (c, &i) in fit.free.iter().enumerate() {
            z.push((fit.identified[c] - truth[i]) / fit.std[c]);
        }
        red.push(fit.reduced_chi2);
    }
    let n = z.len() as f64;
    let mean = z.iter().sum::<f64>() / n;
    let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // 3200 standardised errors: the mean's own sd is about 0.018 (more with correlation)
    assert!(mean.abs() < 0.1, "mean of standardised errors {mean}");
    assert!((sd - 1.0).abs() < 0.08, "spread of standardised errors {sd}");
    let red_mean = red.iter().sum::<f64>() / red.len() as f64;
    assert!((red_mean - 1.0).abs() < 0.03, "mean reduced chi2 {red_mean}");
}

#[test]
fn a_fit_that_cannot_converge_says_why() {
    let m = compound5();
    let truth = table3(&m);
    let qs = poses(&m, 100, 4);
    let obs = model_frame_observations(&m, &truth, &qs, Some(&m.sigma), &mut crate::rng::stream(4, 1));
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let opts = FitOptions { max_iterations: 1, ..FitOptions::default() };
    let fit = identify(&problem, &m.nominal(), &opts).unwrap();
    assert_eq!(fit.termination, Termination::MaxIterations);
    assert!(!fit.converged());
    assert!(fit.termination.describe().contains("NOT converged"));
}

#[test]
fn bad_problems_are_errors_not_panics() {
    let m = compound5();
    let obs = vec![Observation {
        q: vec![0.0; 5],
        y: [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        std: None,
        rot: None,
        axes: None,
        cov: None,
    }];
    assert!(matches!(Problem::new(&m, &obs, m.identified(), m.sigma), Err(IdentifyError::TooFewPoses { .. })));
    assert!(matches!(Problem::new(&m, &[], m.identified(), m.sigma), Err(IdentifyError::NoPoses)));
    let bad = vec![Observation { q: vec![0.0; 4], y: [0.0; 6], std: None, rot: None, axes: None, cov: None }; 10];
    assert!(matches!(Problem::new(&m, &bad, m.identified(), m.sigma), Err(IdentifyError::JointCount { .. })));
    let nan = vec![Observation { q: vec![f64::NAN; 5], y: [0.0; 6], std: None, rot: None, axes: None, cov: None }; 10];
    assert!(matches!(Problem::new(&m, &nan, m.identified(), m.sigma), Err(IdentifyError::NonFinite { .. })));
    assert!(matches!(Problem::new(&m, &nan, vec![], m.sigma), Err(IdentifyError::NothingFree)));
}

/// The studentized statistics against their distributions, measured over many clean
/// seeds (noise exactly as the sigmas say): component z-scores standard normal, the
/// pose statistic chi-square with 5 degrees of freedom (position and the axis across
/// itself), its tail as the threshold assumes.
#[test]
fn studentized_statistics_follow_their_distributions() {
    let m = compound5();
    let truth = table3(&m);
    let (mut z, mut q) = (Vec::new(), Vec::new());
    let (mut over5, mut over01) = (0usize, 0usize);
    for seed in 0..60u64 {
        let qs = poses(&m, 100, 5000 + seed);
        let obs = model_frame_observations(&m, &truth, &qs, Some(&m.sigma), &mut crate::rng::stream(6000 + seed, 1));
        let p = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
        let fit = identify(&p, &m.nominal(), &FitOptions::default()).unwrap();
        let (stats, cov) = diagnostics::diagnose_with(&p, &fit, false);
        // the thresholds the rejection uses, at a 5 % and a 0.1 % error per pose
        let (t5, t01) =
            (diagnostics::threshold(0.05, 1, cov.dof, cov.k), diagnostics::threshold(0.001, 1, cov.dof, cov.k));
        for s in &stats {
            z.extend(s.components[..5].iter().copied());
            q.push(s.internal);
            over5 += usize::from(s.external > t5);
            over01 += usize::from(s.external > t01);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let var = |v: &[f64]| {
        let m = mean(v);
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64
    };
    assert!(mean(&z).abs() < 0.03, "z mean {}", mean(&z));
    assert!((var(&z) - 1.0).abs() < 0.1, "z variance {}", var(&z));
    assert!((mean(&q) - 5.0).abs() < 0.5, "pose statistic mean {}", mean(&q));
    // 6000 poses: binomial std of 5 % is 0.28 %, of 0.1 % 0.04 %. Measured with the
    // ordinary covariance the rejection judges with: 5.2 % above the 5 % threshold.
    // (The robust covariance, which only finds gross errors that mask each other, reads
    // 6.5 %: its finite-sample bias.)
    let (n, o5, o01) = (q.len() as f64, over5 as f64, over01 as f64);
    assert!((o5 / n - 0.05).abs() < 0.01, "share above the 5 % threshold: {}", o5 / n);
    assert!(o01 / n < 0.003, "share above the 0.1 % threshold: {}", o01 / n);
}

#[test]
fn a_point_std_adds_to_the_sigmas_in_quadrature() {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let q = vec![-100.0, -50.0, -20.0, 1.0, -2.0];
    let f = crate::kinematics::pose(&m, &m.nominal(), &q);
    let y = [f[0] + 0.1, f[1] + 0.1, f[2] + 0.1, f[3], f[4], f[5]];
    let plain = vec![Observation { q: q.clone(), y, std: None, rot: None, axes: None, cov: None }; 20];
    let with = vec![Observation { q, y, std: Some([0.04, 0.0, 0.12]), rot: None, axes: None, cov: None }; 20];
    let lin = |obs: &[Observation]| Problem::new(&m, obs, m.identified(), m.sigma).unwrap().linearise(&m.nominal());
    let (a, b) = (lin(&plain), lin(&with));
    for (r, s) in [(0usize, 0.04f64), (1, 0.0), (2, 0.12)] {
        let want = a.rw[r] * m.sigma[r] / (m.sigma[r] * m.sigma[r] + s * s).sqrt();
        assert!((b.rw[r] - want).abs() < 1e-12, "row {r}: {} vs {want}", b.rw[r]);
    }
    // the axis rows keep the machine's sigmas
    assert_eq!(a.rw[3], b.rw[3]);
}

#[test]
fn the_rotation_residuals_jacobian_is_the_numeric_derivative() {
    // a measured orientation off the model by about 0.3 rad, so that the inverse left
    // Jacobian is far from the identity; central differences of the weighted residual
    let m = compound5();
    let p0 = table3(&m);
    let qs = poses(&m, 8, 3);
    let chain = crate::kinematics::Chain::new(&m, &m.nominal());
    let obs: Vec<Observation> = qs
        .iter()
        .map(|q| {
            let (f, r) = chain.pose_and_rotation(q);
            let turn = crate::kinematics::so3::exp(&nalgebra::Vector3::new(0.2, -0.15, 0.17));
            let v = crate::kinematics::so3::log(&(r * turn));
            Observation { q: q.clone(), y: f, std: None, rot: Some([v[0], v[1], v[2]]), axes: None, cov: None }
        })
        .collect();
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    assert!(problem.rotation_measured());
    jacobian_is_numeric(&problem, &p0);
    // the residual is the rotation vector: 0.3 rad is what the measurement was turned by
    let angle: f64 = residuals(&m, &m.nominal(), &obs).iter().map(|r| error_norms(r).1).fold(0.0, f64::max);
    assert!((angle - nalgebra::Vector3::new(0.2f64, -0.15, 0.17).norm()).abs() < 1e-9, "{angle}");
}

#[test]
fn residuals_weighed_along_the_base_axes_keep_an_exact_jacobian() {
    // poses in a tracker's coordinates, the sigmas along the machine's axes
    let m = compound5();
    let r = crate::kinematics::so3::exp(&nalgebra::Vector3::new(0.3, -0.2, 2.1));
    let qs = poses(&m, 8, 4);
    let base = model_frame_observations(&m, &table3(&m), &qs, None, &mut crate::rng::stream(4, 1));
    let obs: Vec<Observation> = base
        .iter()
        .map(|o| {
            let p = r * nalgebra::Vector3::new(o.y[0], o.y[1], o.y[2]);
            let a = r * nalgebra::Vector3::new(o.y[3], o.y[4], o.y[5]);
            Observation { y: [p.x, p.y, p.z, a.x, a.y, a.z], axes: Some(r), ..o.clone() }
        })
        .collect();
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    jacobian_is_numeric(&problem, &m.nominal());
    // the weighted position residual is the base-frame one: r' (y - F)
    let lin = problem.linearise(&m.nominal());
    let f = crate::kinematics::pose(&m, &m.nominal(), &obs[0].q);
    let d = r.transpose() * nalgebra::Vector3::new(obs[0].y[0] - f[0], obs[0].y[1] - f[1], obs[0].y[2] - f[2]);
    for k in 0..3 {
        assert!((lin.rw[k] - d[k] / m.sigma[k]).abs() < 1e-9 * (1.0 + lin.rw[k].abs()), "row {k}");
    }
}

/// Central differences of the weighted residual against the Jacobian.
fn jacobian_is_numeric(problem: &Problem, p0: &[f64]) {
    let m = problem.machine;
    let lin = problem.linearise(p0);
    let free = problem.free.clone();
    for (c, &i) in free.iter().enumerate() {
        let h = 1e-5;
        let at = |d: f64| {
            let mut p = p0.to_vec();
            p[i] += d;
            problem.linearise(&p).rw
        };
        // rw = W (y - F): its derivative is -W dF/dp, the Jacobian's column
        let numeric = (at(h) - at(-h)) / (2.0 * h);
        for row in 0..lin.rw.len() {
            let analytic = lin.jt[(c, row)];
            let tol = 1e-5 * (1.0 + analytic.abs());
            assert!(
                (numeric[row] + analytic).abs() < tol,
                "{} row {row}: numeric {} analytic {analytic}",
                m.params[i].name,
                -numeric[row]
            );
        }
    }
}

#[test]
fn poses_with_and_without_an_orientation_are_refused_together() {
    let m = compound5();
    let q = vec![0.0; 5];
    let mut obs =
        vec![Observation { q, y: [0.0, 0.0, 0.0, 0.0, 0.0, 1.0], std: None, rot: None, axes: None, cov: None }; 10];
    obs[3].rot = Some([0.0; 3]);
    let e = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap_err();
    assert!(e.to_string().contains("1 of 10 poses measure an orientation"), "{e}");
}

#[test]
fn a_few_poses_are_predicted_though_they_could_not_be_fitted() {
    // two poses (12 residuals) against the 16 parameters: too few to fit, as many
    // statistics as poses to predict (a verify set of two, two poses set aside)
    let m = compound5();
    let truth = table3(&m);
    let obs = model_frame_observations(&m, &truth, &poses(&m, 60, 3), None, &mut crate::rng::stream(3, 1));
    let (fitted, few) = obs.split_at(58);
    let problem = Problem::new(&m, fitted, m.identified(), m.sigma).unwrap();
    let fit = identify(&problem, &m.nominal(), &FitOptions::default()).unwrap();
    let (_, cov) = diagnostics::diagnose_with(&problem, &fit, false);
    assert!(matches!(Problem::new(&m, few, m.identified(), m.sigma), Err(IdentifyError::TooFewPoses { .. })));
    let predicted = diagnostics::predict(&problem, &fit, &cov, few);
    assert_eq!(predicted.len(), 2);
    assert!(predicted.iter().all(|s| s.external.is_finite() && !s.in_fit), "{predicted:?}");
    // the residuals are those of the model at the fitted parameters
    let lin = Problem::for_prediction(&m, few, m.identified(), m.sigma).unwrap().linearise(&fit.params);
    let r = residuals(&m, &fit.params, few);
    for (i, ri) in r.iter().enumerate() {
        let w = m.sigma.map(|s| 1.0 / s);
        for c in 0..6 {
            assert!((lin.rw[6 * i + c] - ri[c] * w[c]).abs() < 1e-9, "pose {i} row {c}");
        }
    }
}
