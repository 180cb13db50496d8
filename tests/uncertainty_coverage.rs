//! Issue 28's statistical targets, measured by simulation with known truth:
//!
//! - coverage: over 500 simulated compound5 sessions, the tracker's errors drawn from
//!   its MPE model (rectangular: u = MPE / √3 along and across the beam) and the
//!   machine's temperature varied, the true TCP lies within the expanded uncertainty
//!   (k = 2) of the corrected model in 93-97 % of the (session, map point, axis)
//!   cases, and in no octant of the workspace below 90 %;
//! - conformity: sessions whose truth is just inside, at and just outside the
//!   tolerance; "conforms" is given to a machine that truly fails at most 2.5 % of
//!   the time.
//!
//! The truth is the machine at 20 °C. A session measures it at a temperature T drawn
//! from 17-25 °C, logged with the sensor's error, and expanded by a coefficient drawn
//! within its bound; the estimate at 20 °C is the fit plus the budget's correction.
//!
//! Repeat with `cargo test --release --test uncertainty_coverage -- --nocapture`.

use meta::fit::budget::{self, FrameShare, Inputs};
use meta::fit::conformity::{PoseError, judge};
use meta::fit::{assess, tcp_map};
use meta::identify::{self, Observation, Problem};
use meta::kinematics::Chain;
use meta::uncertainty::{BudgetSettings, Distribution as Divisor, Instrument, TrackerMpe};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

const SESSIONS: u64 = 500;
const POSES: usize = 60;

fn tracker() -> Instrument {
    Instrument {
        mpe: TrackerMpe {
            distance_um: 10.0,
            distance_um_per_m: 0.3,
            transverse_um: 15.0,
            transverse_um_per_m: 6.0,
            distribution: Divisor::Rectangular,
        },
        position_tracker_mm: [1500.0, -2000.0, 600.0],
        position_base_mm: [1500.0, -2000.0, 600.0],
        smr_centring_um: None,
    }
}

/// A rectangular draw of standard uncertainty `u`.
fn rect(rng: &mut impl Rng, u: f64) -> f64 {
    (rng.random::<f64>() * 2.0 - 1.0) * u * 3f64.sqrt()
}

/// Per axis and octant: (cases covered, cases) of one session.
type Tally = [[(u64, u64); 3]; 8];

fn session(seed: u64, qs_map: &[Vec<f64>]) -> Tally {
    let m = meta::machine::builtin::builtin("compound5").unwrap().unwrap();
    let mut rng = meta::rng::stream(28_000 + seed, 0);
    let settings = BudgetSettings::default();
    let ins = tracker();
    // the truth: nominal plus errors of a real machine's size
    let mut truth = m.nominal();
    for &i in &m.identified() {
        let z: f64 = StandardNormal.sample(&mut rng);
        truth[i] += z * if m.params[i].unit == meta::machine::Unit::Deg { 0.02 } else { 0.1 };
    }
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs = identify::synthetic::random_joints(&strokes, POSES, &mut rng);
    // measured at T with a coefficient within its bound; logged with the sensor's error
    let t_true = 17.0 + 8.0 * rng.random::<f64>();
    let alpha_true = settings.alpha_per_k * (1.0 + rect(&mut rng, settings.alpha_bound_rel / 3f64.sqrt()));
    let z: f64 = StandardNormal.sample(&mut rng);
    let t_logged = t_true + z * settings.temperature_u_k;
    let grow = 1.0 + alpha_true * (t_true - 20.0);
    let chain = Chain::new(&m, &truth);
    let t = Vector3::from(ins.position_base_mm);
    let obs: Vec<Observation> = qs
        .iter()
        .map(|q| {
            let f = chain.pose(q);
            let p = Vector3::new(f[0], f[1], f[2]) * grow;
            let c = ins.mpe.point_covariance(&p, &t);
            let l = c.cholesky().unwrap().l();
            let n = l * Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let mut y = [p.x + n.x, p.y + n.y, p.z + n.z, f[3], f[4], f[5]];
            for (v, s) in y.iter_mut().zip(&m.sigma).skip(3) {
                let z: f64 = StandardNormal.sample(&mut rng);
                *v += z * s;
            }
            let mut o = Observation { q: q.clone(), y, std: None, rot: None, axes: None, cov: None };
            o.cov = Some(assess::point_covariance(&ins, &o));
            o
        })
        .collect();
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let fit = identify::solve(&problem, &m.nominal(), &Default::default());
    let cluster = identify::cluster_covariance(&problem, &fit.params);
    let env = vec![Some([t_logged, f64::NAN, f64::NAN]); obs.len()];
    let inputs = Inputs {
        machine: &m,
        obs: &obs,
        env: &env,
        fit: &fit,
        sigma: m.sigma,
        instrument: Some(&ins),
        settings,
        cluster: cluster.as_ref(),
        frame: FrameShare::Unknown,
        loss: Default::default(),
    };
    let b = budget::budget(&inputs).unwrap();
    // the estimate at 20 °C
    let mut at20 = fit.params.clone();
    for (c, &i) in fit.free.iter().enumerate() {
        at20[i] += b.correction_to_20c.as_ref().unwrap()[c];
    }
    let map = tcp_map::map(&m, &at20, &fit.free, &b.total, qs_map);
    let centre: Vector3<f64> = map.iter().map(|p| Vector3::from(p.position)).sum::<Vector3<f64>>() / map.len() as f64;
    let mut tally: Tally = [[(0, 0); 3]; 8];
    for (p, q) in map.iter().zip(qs_map) {
        let f = chain.pose(q);
        let octant = (0..3).map(|k| usize::from(p.position[k] > centre[k]) << k).sum::<usize>();
        for k in 0..3 {
            let covered = (p.position[k] - f[k]).abs() <= 2.0 * p.u[k];
            tally[octant][k].0 += u64::from(covered);
            tally[octant][k].1 += 1;
        }
    }
    tally
}

#[test]
fn the_true_tcp_lies_within_the_expanded_uncertainty_at_its_stated_rate() {
    let m = meta::machine::builtin::builtin("compound5").unwrap().unwrap();
    // the map over the measured strokes (the full ranges extrapolate, where the
    // first-order propagation is least sure; the map shipped covers them)
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs_map = meta::stats::halton(&strokes, 200, 7);
    let tallies: Vec<Tally> = (0..SESSIONS).into_par_iter().map(|s| session(s, &qs_map)).collect();
    let mut total = [[(0u64, 0u64); 3]; 8];
    for t in &tallies {
        for o in 0..8 {
            for k in 0..3 {
                total[o][k].0 += t[o][k].0;
                total[o][k].1 += t[o][k].1;
            }
        }
    }
    let share = |c: (u64, u64)| c.0 as f64 / c.1.max(1) as f64;
    let all = total.iter().flatten().fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1));
    println!("coverage over {SESSIONS} sessions x {} points x 3 axes: {:.4}", qs_map.len(), share(all));
    for (o, axes) in total.iter().enumerate() {
        let region = axes.iter().fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1));
        println!(
            "  octant {o}: {:.4} ({} cases; x {:.4} y {:.4} z {:.4})",
            share(region),
            region.1,
            share(axes[0]),
            share(axes[1]),
            share(axes[2])
        );
        if region.1 > 0 {
            assert!(share(region) >= 0.90, "octant {o}: coverage {:.4} below 90 %", share(region));
        }
    }
    assert!((0.93..=0.97).contains(&share(all)), "coverage {:.4} outside 93-97 %", share(all));
}

#[test]
fn conforms_is_given_to_a_machine_that_truly_fails_at_most_two_and_a_half_percent_of_the_time() {
    // 20 verify poses measured by the tracker (U about 0.03 mm); the largest true error set just
    // inside, at and just outside the 0.12 mm limit, the others well inside
    let ins = tracker();
    let t = Vector3::from(ins.position_base_mm);
    let limit = 0.12;
    let tol = meta::accuracy::Tolerance { volumetric_mm: Some(limit), ..Default::default() };
    // the deciding pose's error lies along x; offsets in its own u along x
    let p0 = Vector3::new(400.0, -200.0, 100.0);
    let u0 = ins.mpe.point_covariance(&p0, &t)[(0, 0)].sqrt();
    let mut rates = Vec::new();
    for (k, truly_fails) in [(-3.0, false), (0.0, false), (0.1, true), (0.5, true), (1.0, true)] {
        let offset = k * u0;
        let trials = 20_000u64;
        let accepted: u64 = (0..trials)
            .into_par_iter()
            .map(|s| {
                let mut rng = meta::rng::stream(14253 + (10.0 * (k + 5.0)) as u64, s);
                let poses: Vec<PoseError> = (0..20)
                    .map(|i| {
                        let p = Vector3::new(400.0 + 30.0 * i as f64, -200.0, 100.0);
                        let random = Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng)).normalize();
                        let dir = if i == 0 { Vector3::x() } else { random };
                        let size = if i == 0 { limit + offset } else { 0.005 * rng.random::<f64>() };
                        let cov: Matrix3<f64> = ins.mpe.point_covariance(&p, &t);
                        let n = cov.cholesky().unwrap().l() * Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
                        PoseError { pose: format!("{i:03}"), error: dir * size + n, cov }
                    })
                    .collect();
                u64::from(judge(&tol, &poses).decision == meta::accuracy::Decision::Conforms)
            })
            .sum();
        let rate = accepted as f64 / trials as f64;
        println!("true largest error: the limit {k:+.1} u ({offset:+.5} mm): accepted {rate:.4}");
        rates.push(rate);
        if truly_fails {
            // binomial: 2.5 % with 20,000 trials has a std of 0.11 %
            assert!(rate <= 0.025, "a failing machine accepted {rate:.4} of the time");
        }
    }
    // a machine 3 u inside is accepted most of the time: the rule is not merely "never"
    assert!(rates[0] > 0.3, "a machine 3 u inside the limit accepted only {:.4} of the time", rates[0]);
}
