use super::*;
use crate::identify::{self, Observation, Problem};
use crate::simulate::{TruthFile, model_frame_observations, random_joints};
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

fn table3(m: &Machine) -> Vec<f64> {
    let t = TruthFile::parse(include_str!("../../pipelines/table3-truth.toml"), Path::new("t.toml")).unwrap();
    m.values_from(&t.parameters).unwrap()
}

/// `n_id` + `n_ver` noisy poses of the Table 3 machine in the half strokes.
fn dataset(m: &Machine, n_id: usize, n_ver: usize, seed: u64) -> Vec<PoseIn> {
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs = random_joints(&strokes, n_id + n_ver, &mut crate::rng::stream(seed, 0));
    let obs = model_frame_observations(m, &table3(m), &qs, Some(&m.sigma), &mut crate::rng::stream(seed, 1));
    obs.into_iter()
        .enumerate()
        .map(|(i, obs)| PoseIn {
            pose: format!("{i:03}"),
            verify: i >= n_id,
            obs,
            source: "sim".into(),
            line: i + 1,
            env: None,
        })
        .collect()
}

fn settings(m: &Machine, folds: usize, bootstrap: usize, seed: u64) -> Settings {
    Settings {
        folds,
        bootstrap,
        seed,
        sigma: m.sigma,
        free: m.identified(),
        frame_uncertainty: None,
        lm: Default::default(),
        reject: Default::default(),
        loss: Default::default(),
        start: None,
        request: Default::default(),
    }
}

#[test]
fn bootstrap_std_agrees_with_the_covariance_and_cv_with_verification() {
    let m = compound5();
    let poses = dataset(&m, 100, 100, 7);
    let rep = run(&m, &poses, &settings(&m, 5, 1000, 3), &crate::progress::Silent).unwrap();
    let b = rep.bootstrap.as_ref().unwrap();
    assert_eq!(b.replicates, 1000);
    assert_eq!(b.converged, 1000, "failed: {:?}", b.failed);
    for p in &b.params {
        assert!((p.ratio - 1.0).abs() < 0.25, "{}: bootstrap std / covariance std = {:.3}", p.name, p.ratio);
        assert!(p.ci_low < p.mean && p.mean < p.ci_high, "{}: interval {} {} {}", p.name, p.ci_low, p.mean, p.ci_high);
    }
    let cv = rep.cv.as_ref().unwrap();
    assert_eq!((cv.folds, cv.converged), (5, 5));
    let ver = rep.verification.as_ref().unwrap().after.position_mean;
    assert!((cv.position_mean / ver - 1.0).abs() < 0.2, "CV {} vs verification {ver}", cv.position_mean);
    assert!(!cv.overfitting, "ratio {}", cv.position_ratio);
    // held-out chi2 per residual near 1: the sigmas are the simulation's
    for f in &rep.folds {
        assert!((0.6..1.6).contains(&f.test_chi2_per_residual), "fold {}: {}", f.fold, f.test_chi2_per_residual);
        assert_eq!(f.n_train + f.n_test, 100);
    }
    // the calibration works: verification error falls to the noise
    let t = rep.verification.as_ref().unwrap();
    assert!(t.before.position_mean > 0.15 && t.after.position_mean < 0.1, "{t:?}");
}

#[test]
fn results_do_not_depend_on_the_thread_count_and_repeat_for_a_seed() {
    let m = compound5();
    let poses = dataset(&m, 60, 10, 11);
    let s = settings(&m, 4, 40, 5);
    let in_pool = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(&m, &poses, &s, &crate::progress::Silent).unwrap())
    };
    let one = in_pool(1);
    let two = in_pool(2);
    assert_eq!(one.replicates, two.replicates);
    assert_eq!(one.folds, two.folds);
    assert_eq!(one.bootstrap, two.bootstrap);
    assert_eq!(in_pool(2).replicates, two.replicates);
    let other = run(&m, &poses, &settings(&m, 4, 40, 6), &crate::progress::Silent).unwrap();
    assert_ne!(other.replicates, two.replicates, "another seed must resample differently");
    assert_eq!(other.fit.identified, two.fit.identified, "the main fit takes no random draws");
}

#[test]
fn failed_replicates_are_recorded_with_their_reason() {
    let m = compound5();
    let poses = dataset(&m, 60, 0, 13);
    let mut s = settings(&m, 3, 20, 1);
    let rep = run(&m, &poses, &s, &crate::progress::Silent).unwrap();
    assert!(rep.verification.is_none(), "no verify poses, no verification");
    // One iteration from nominal cannot converge: every fold says so and is kept.
    s.lm.max_iterations = 1;
    let folds = resample::cross_validate(&m, &observations(&poses, false), &s, &crate::progress::Silent);
    assert_eq!(folds.len(), 3);
    assert!(folds.iter().all(|f| !f.converged && f.termination == "max_iterations"), "{folds:?}");
    // A replicate that cannot be set up at all (too few poses) is an error row.
    let tiny: Vec<_> = observations(&poses, false).into_iter().take(2).collect();
    let reps = resample::bootstrap(&m, &tiny, &rep.fit, &s, &crate::progress::Silent);
    assert_eq!(reps.len(), 20);
    assert!(reps.iter().all(|r| r.termination.starts_with("error: ") && r.values.iter().all(|v| v.is_nan())));
    let summary = resample::summarise(&reps, &rep.fit, rep.std_scale).unwrap();
    assert_eq!((summary.converged, summary.failed.len()), (0, 20));
}

#[test]
fn folds_partition_the_poses_evenly() {
    let f = resample::fold_assignment(103, 5, 9);
    for k in 0..5 {
        let n = f.iter().filter(|&&g| g == k).count();
        assert!(n == 20 || n == 21, "fold {k} has {n}");
    }
    assert_ne!(f, resample::fold_assignment(103, 5, 10));
    assert_eq!(f, resample::fold_assignment(103, 5, 9));
}

#[test]
fn percentiles_interpolate_like_numpy() {
    let v = [1.0, 2.0, 3.0, 4.0];
    assert_eq!(resample::percentile(&v, 0.0), 1.0);
    assert_eq!(resample::percentile(&v, 1.0), 4.0);
    assert!((resample::percentile(&v, 0.025) - 1.075).abs() < 1e-12);
    assert!(resample::percentile(&[], 0.5).is_nan());
}

#[test]
fn frame_uncertainty_propagates_as_a_refit_of_rotated_poses_says() {
    let m = compound5();
    let poses = dataset(&m, 100, 0, 21);
    let ident = observations(&poses, false);
    let problem = Problem::new(&m, &ident, m.identified(), m.sigma).unwrap();
    let fit = identify::identify(&problem, &m.nominal(), &Default::default()).unwrap();
    // rotate every measured pose by delta about the base z axis and refit
    let delta: f64 = 2e-5;
    let (c, s) = (delta.cos(), delta.sin());
    let rot = |x: f64, y: f64| (c * x - s * y, s * x + c * y);
    let turned: Vec<Observation> = ident
        .iter()
        .map(|o| {
            let (x, y) = rot(o.y[0], o.y[1]);
            let (i, j) = rot(o.y[3], o.y[4]);
            Observation { q: o.q.clone(), y: [x, y, o.y[2], i, j, o.y[5]], std: None, rot: None, axes: None, cov: None }
        })
        .collect();
    let p2 = Problem::new(&m, &turned, m.identified(), m.sigma).unwrap();
    let refit = identify::solve(&p2, &fit.params, &Default::default());
    let theta = 1e-4;
    let fu = frame_uncertainty::FrameUncertainty {
        rotation_cov: [[0.0; 3], [0.0; 3], [0.0, 0.0, theta * theta]],
        origin_std_mm: 0.0,
    };
    let cov = frame_uncertainty::propagate(&m, &ident, &fit, m.sigma, &fu).unwrap();
    let sf: Vec<f64> = (0..cov.nrows()).map(|i| cov[(i, i)].sqrt()).collect();
    let mut checked = 0;
    for (k, name) in fit.names.iter().enumerate() {
        let numeric = (refit.identified[k] - fit.identified[k]).abs() / delta * theta;
        if numeric > 0.05 * fit.std[k] {
            assert!((sf[k] / numeric - 1.0).abs() < 0.02, "{name}: propagated {} vs refit {numeric}", sf[k]);
            checked += 1;
        } else {
            assert!(sf[k] < 0.1 * fit.std[k], "{name}: propagated {} where a refit moves {numeric}", sf[k]);
        }
    }
    assert!(checked >= 1, "a rotation about z must move some parameter");
}

/// A replicate starts from the full fit's rows and its last lambda (a warm start):
/// it must end where a cold start on the same resample ends, within a small share of
/// the parameters' std, and in fewer iterations.
#[test]
fn a_warm_started_replicate_ends_where_a_cold_start_ends() {
    use rand::Rng;
    let m = compound5();
    let poses = dataset(&m, 100, 0, 11);
    let s = settings(&m, 0, 20, 5);
    let rep = run(&m, &poses, &s, &crate::progress::Silent).unwrap();
    let ident: Vec<Observation> = poses.iter().map(|p| p.obs.clone()).collect();
    let (mut warm, mut cold) = (0, 0);
    for r in &rep.replicates {
        let mut rng = crate::rng::stream(s.seed, crate::rng::streams::REPLICATES + r.replicate as u64);
        let sample: Vec<Observation> =
            (0..ident.len()).map(|_| ident[rng.random_range(0..ident.len())].clone()).collect();
        let p = Problem::new(&m, &sample, rep.fit.free.clone(), s.sigma).unwrap();
        let fresh = identify::solve(&p, &rep.fit.params, &s.lm);
        for (j, (a, b)) in r.values.iter().zip(&fresh.identified).enumerate() {
            assert!(
                (a - b).abs() < 1e-3 * rep.fit.std[j],
                "replicate {}, {}: {a} against {b}",
                r.replicate,
                rep.fit.names[j]
            );
        }
        (warm, cold) = (warm + r.iterations, cold + fresh.iterations);
    }
    assert!(warm < cold, "warm starts took {warm} iterations, cold ones {cold}");
}
