//! Robust identification on whole simulated sessions (simulated, written as SA
//! exports, ingested, fitted): gross errors of known size and place are named and
//! rejected, and the machine does not get worse; clean sessions keep every pose.

use meta::fit::{self, PoseIn, Request, Settings};
use meta::ingest::session::{IngestOptions, ingest};
use meta::machine::Machine;
use meta::progress::Silent;
use meta::simulate::{self, Dialect, Role, SimSpec, TruthFile, sa_writer};
use std::path::Path;

fn compound5() -> Machine {
    meta::machine::builtin::builtin("compound5").unwrap().unwrap()
}

fn table3(m: &Machine) -> Vec<f64> {
    let t = TruthFile::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/table3-truth.toml")).unwrap();
    m.values_from(&t.parameters).unwrap()
}

/// A paper-like session of `seed`, with the tip of pose `id` moved by `shift` mm along
/// the base x (across the tool axis, so that the retraction check of ingest passes
/// it) for each `(id, shift)`; returns the ingested poses.
fn session(m: &Machine, seed: u64, errors: &[(&str, f64)]) -> Vec<PoseIn> {
    session_with(m, seed, errors, Role::Tip)
}

/// [`session`] with the errors on the points of `role` (tips or retracted tips).
fn session_with(m: &Machine, seed: u64, errors: &[(&str, f64)], role: Role) -> Vec<PoseIn> {
    let spec = SimSpec::paper(m, table3(m), 100, 20, seed);
    let mut s = simulate::simulate(m, &spec);
    for (id, shift) in errors {
        // across the pose's own tool axis, base x as far as it can
        let t = s.poses.iter().find(|p| p.id == *id).unwrap();
        let a = nalgebra::Vector3::new(t.pose[3], t.pose[4], t.pose[5]);
        let x = nalgebra::Vector3::x();
        let across = spec.placement.rotation() * (x - a * x.dot(&a)).normalize();
        let p = s.points.iter_mut().find(|p| p.id == *id && p.role == role).unwrap();
        p.tracker += across * *shift;
    }
    let files = sa_writer::render(m, &s, &Dialect::default());
    let (sa, axes): (Vec<_>, Vec<_>) = files.into_iter().partition(|(n, _)| n != "axes.csv");
    let ing = ingest(&sa, ("axes.csv", &axes[0].1), m, &IngestOptions::default()).unwrap();
    ing.poses.into_iter().map(PoseIn::from).collect()
}

fn settings(m: &Machine) -> Settings {
    Settings::new(m, &Request { folds: 0, bootstrap: 0, ..Default::default() }).unwrap()
}

#[test]
fn three_gross_errors_are_named_and_the_machine_does_not_get_worse() {
    // The case: P points of three identify poses off by 0.5, 2 and 10 mm in x.
    // Without rejection verification went from 0.233 to 0.337 mm, worse than nominal.
    let m = compound5();
    let mut s = settings(&m);
    s.reject.enabled = true;
    for seed in [3u64, 4, 5] {
        let clean = fit::run(&m, &session(&m, seed, &[]), &s, &Silent).unwrap();
        assert!(clean.rejected.is_empty(), "seed {seed}: clean session rejected {:?}", clean.rejected);
        let bad = [("010", 0.5), ("040", 2.0), ("077", 10.0)];
        let poses = session(&m, seed, &bad);
        let rep = fit::run(&m, &poses, &s, &Silent).unwrap();
        let mut named: Vec<&str> = rep.rejected.iter().map(|(i, _)| poses[*i].pose.as_str()).collect();
        named.sort();
        assert_eq!(named, ["010", "040", "077"], "seed {seed}");
        let (v, vc) = (rep.verification.as_ref().unwrap(), clean.verification.as_ref().unwrap());
        assert!(
            v.after.position_mean <= 1.1 * vc.after.position_mean,
            "seed {seed}: verification {} against the clean session's {}",
            v.after.position_mean,
            vc.after.position_mean
        );
        for c in 0..rep.fit.names.len() {
            let z = (rep.fit.identified[c] - clean.fit.identified[c]).abs() / clean.fit.std[c];
            assert!(z < 1.0, "seed {seed}: {} moved {z:.2} std from the clean fit", rep.fit.names[c]);
        }
        // and without the rejection the same session gets worse
        let mut keep = s.clone();
        keep.reject.enabled = false;
        let raw = fit::run(&m, &poses, &keep, &Silent).unwrap();
        assert!(raw.verification.unwrap().after.position_mean > 1.5 * vc.after.position_mean);
    }
}

#[test]
fn clean_sessions_keep_their_poses() {
    // nothing rejected in at least 95 % of clean sessions, never more than 1 % of poses
    let m = compound5();
    let s = settings(&m);
    let mut with_rejects = 0;
    for seed in 100..140u64 {
        let rep = fit::run(&m, &session(&m, seed, &[]), &s, &Silent).unwrap();
        assert!(rep.rejected.len() <= 1, "seed {seed}: {} rejected", rep.rejected.len());
        with_rejects += usize::from(!rep.rejected.is_empty());
    }
    assert!(with_rejects <= 2, "{with_rejects} of 40 clean sessions had a rejection");
}

#[test]
fn too_many_gross_errors_is_a_data_error_that_names_the_ways_out() {
    let m = compound5();
    let errors: Vec<(String, f64)> = (1..=15).map(|i| (format!("{:03}", i * 5), 5.0)).collect();
    let e: Vec<(&str, f64)> = errors.iter().map(|(i, s)| (i.as_str(), *s)).collect();
    let err = fit::run(&m, &session(&m, 9, &e), &settings(&m), &Silent).unwrap_err().to_string();
    assert!(err.contains("the model or the sigmas do not describe this session"), "{err}");
    for way in ["--no-reject", "--max-rejected", "--loss"] {
        assert!(err.contains(way), "the refusal names {way}: {err}");
    }
}

#[test]
fn a_robust_loss_keeps_every_pose_and_its_sandwich_covariance_agrees_with_the_bootstrap() {
    let m = compound5();
    let poses = session(&m, 21, &[("010", 0.5), ("040", 2.0), ("077", 3.0)]);
    let clean = fit::run(&m, &session(&m, 21, &[]), &settings(&m), &Silent).unwrap();
    for loss in [meta::identify::robust::Loss::Huber, meta::identify::robust::Loss::Cauchy] {
        let s = Settings::new(&m, &Request { folds: 0, bootstrap: 400, seed: 2, loss, ..Default::default() }).unwrap();
        let rep = fit::run(&m, &poses, &s, &Silent).unwrap();
        assert!(rep.rejected.is_empty(), "{loss:?}: a loss keeps every pose");
        let v = rep.verification.as_ref().unwrap().after.position_mean;
        let vc = clean.verification.as_ref().unwrap().after.position_mean;
        assert!(v < 1.25 * vc, "{loss:?}: verification {v} against the clean session's {vc}");
        let b = rep.bootstrap.as_ref().unwrap();
        for p in &b.params {
            assert!(
                (0.67..1.5).contains(&p.ratio),
                "{loss:?} {}: bootstrap std / sandwich std = {:.2}",
                p.name,
                p.ratio
            );
        }
    }
}

#[test]
fn gross_errors_on_retracted_tips_are_named_too() {
    // a P' off by 0.5 mm tilts the measured tool axis by 3.3 mrad: 7 to 11 sigma
    let m = compound5();
    let s = settings(&m);
    let bad = [("020", 0.5), ("060", 1.5)];
    let poses = session_with(&m, 8, &bad, Role::Retracted);
    let rep = fit::run(&m, &poses, &s, &Silent).unwrap();
    let mut named: Vec<&str> = rep.rejected.iter().map(|(i, _)| poses[*i].pose.as_str()).collect();
    named.sort();
    assert_eq!(named, ["020", "060"]);
}

#[test]
fn the_search_for_gross_errors_ends_on_a_pose_of_any_size() {
    // one tip read as 1e29 mm (a corrupt cell), or off by ten metres: the search takes
    // at most 3 rounds a pose (meta::identify::robust::SEARCH_ROUNDS_PER_POSE) and names
    // the pose, instead of rejecting and readmitting it for ever
    let m = compound5();
    for size in [1e29, 1e4] {
        let mut poses = session(&m, 4, &[]);
        poses[7].obs.y[0] += size;
        let bad = poses[7].pose.clone();
        let (tx, rx) = std::sync::mpsc::channel();
        let (m2, s2) = (m.clone(), settings(&m));
        std::thread::spawn(move || {
            let r = fit::run(&m2, &poses, &s2, &Silent).map(|r| r.rejected.iter().map(|(i, _)| *i).collect::<Vec<_>>());
            tx.send(r).unwrap()
        });
        // a hang is the failure this checks for: give up after a generous minute
        let r = rx.recv_timeout(std::time::Duration::from_secs(60)).expect("the search for gross errors hangs");
        match r {
            Ok(rejected) => assert!(rejected.contains(&7), "pose {bad} off by {size} mm is rejected: {rejected:?}"),
            Err(e) => assert!(e.to_string().contains("gross errors") || e.to_string().contains("finite"), "{e}"),
        }
    }
}

/// A paper-like session whose every pose carries an error the model lacks: the tips
/// and retracted tips of each pose moved together by a smooth function of its axis
/// values of `amplitude` mm per component (backlash, compliance and encoder errors
/// look like this to the model: spread over every pose, several times the noise).
fn session_with_model_error(m: &Machine, seed: u64, amplitude: f64) -> Vec<PoseIn> {
    use rand::{Rng, SeedableRng};
    let spec = SimSpec::paper(m, table3(m), 100, 400, seed);
    let mut s = simulate::simulate(m, &spec);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let dof = s.poses[0].q.len();
    // a cubic of the axis values scaled to [-1, 1]: small over most of the workspace,
    // several times the noise at its edges (as a compliance or a scale error grows)
    let reach: Vec<f64> = (0..dof).map(|j| s.poses.iter().map(|p| p.q[j].abs()).fold(1e-9, f64::max)).collect();
    let mix: Vec<Vec<f64>> = (0..3).map(|_| (0..dof).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
    for pose in &s.poses {
        let e = nalgebra::Vector3::from_fn(|k, _| {
            let u: f64 = mix[k].iter().zip(&pose.q).zip(&reach).map(|((c, q), r)| c * q / r).sum();
            amplitude * u.powi(3)
        });
        let shift = spec.placement.rotation() * e;
        for p in s.points.iter_mut().filter(|p| p.id == pose.id && matches!(p.role, Role::Tip | Role::Retracted)) {
            p.tracker += shift;
        }
    }
    let files = sa_writer::render(m, &s, &Dialect::default());
    let (sa, axes): (Vec<_>, Vec<_>) = files.into_iter().partition(|(n, _)| n != "axes.csv");
    let ing = ingest(&sa, ("axes.csv", &axes[0].1), m, &IngestOptions::default()).unwrap();
    ing.poses.into_iter().map(PoseIn::from).collect()
}

fn verification_rms(rep: &fit::FitReport) -> f64 {
    let a = &rep.verification.as_ref().unwrap().after;
    let n = a.poses as f64;
    (a.position_mean.powi(2) + a.position_std.powi(2) * (n - 1.0) / n).sqrt()
}

#[test]
fn where_the_model_error_dominates_the_rejection_never_refuses_and_costs_little() {
    // 60 sessions whose unmodelled error grows to several times the tracker's noise
    // at the edges of the workspace, where poses stand out as far as 25 times the
    // noise, each judged on 400 fresh poses. Measured (docs/validation.md): the
    // default rejection rejects in 31 of the 60; its held-out error over the fit that
    // keeps every pose is 1.003 in geometric mean over the 60 (1.006 over those 31),
    // at worst 1.048, and 11 sessions are more than 1 % worse (12 before the rejections had to predict better, when
    // the worst was 1.047 too but in another session). The "within 1 %" is
    // met on the TIAGo Pro (nothing is rejected there), not in every one of these.
    let m = compound5();
    let s = settings(&m);
    let mut keep = s.clone();
    keep.reject.enabled = false;
    let (mut log_sum, mut worst, mut rejecting, mut beyond_kept) = (0.0, 0.0f64, 0, 0);
    let sessions = 60u64;
    for seed in 0..sessions {
        let amplitude = [0.05, 0.1, 0.2][seed as usize % 3];
        let poses = session_with_model_error(&m, 200 + seed, amplitude);
        let rep = fit::run(&m, &poses, &s, &Silent).unwrap_or_else(|e| panic!("seed {seed}: refused: {e}"));
        let raw = fit::run(&m, &poses, &keep, &Silent).unwrap();
        let ratio = verification_rms(&rep) / verification_rms(&raw);
        log_sum += ratio.ln();
        worst = worst.max(ratio);
        rejecting += usize::from(!rep.rejected.is_empty());
        beyond_kept += usize::from(rep.rejected.is_empty() && rep.within_spread > 0);
    }
    let mean = (log_sum / sessions as f64).exp();
    println!(
        "held out with the rejection over without: {mean:.4} (geometric mean), worst {worst:.4}; rejecting in {rejecting} of {sessions}, poses beyond the threshold all kept in {beyond_kept}"
    );
    // the case is there: rejections in many of the sessions, and sessions whose poses
    // beyond the threshold were all kept (3 measured: by the prediction check, which
    // kept the two poses of the session that the search's rejection made 4.7 % worse)
    assert!(rejecting >= 15, "{rejecting} of {sessions} sessions had a rejection");
    assert!(beyond_kept >= 1, "no session kept its poses beyond the threshold");
    assert!(mean < 1.01 && worst < 1.08, "the rejection costs {mean:.4} on average, at worst {worst:.4}");
}

#[test]
fn a_misfit_beyond_the_share_of_rejections_is_kept_not_refused() {
    // the session of the test above in which the search's two rejections made the
    // held-out error 4.7 % worse, with at most one rejection allowed: the search would
    // refuse; the fit with the two predicts the others better, so it keeps every pose
    let m = compound5();
    let mut s = settings(&m);
    s.reject.max_fraction = 0.01;
    let poses = session_with_model_error(&m, 205, 0.2);
    let rep = fit::run(&m, &poses, &s, &Silent).unwrap_or_else(|e| panic!("refused: {e}"));
    assert!(rep.rejected.is_empty(), "{:?}", rep.rejected);
    // (in the fit of every pose the second of them is within the threshold)
    assert!(rep.within_spread >= 1, "the poses beyond the threshold are counted: {}", rep.within_spread);
}
