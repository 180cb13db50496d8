//! The plan's predictions against simulated fits, and the planned poses against random
//! ones for compound5 in its half strokes.

use super::*;
use crate::identify::synthetic::{model_frame_observations, random_joints};
use crate::identify::{FitOptions, identify};
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

fn strokes(m: &Machine) -> Vec<(f64, f64)> {
    m.joints.iter().map(|j| j.measure).collect()
}

#[test]
fn sixty_planned_poses_do_at_least_as_well_as_a_hundred_random_ones() {
    let m = compound5();
    let free = m.identified();
    let cands = random_joints(&strokes(&m), 10_000, &mut crate::rng::stream(0, 0));
    let b = blocks(&m, &free, m.sigma, &cands).unwrap();
    // the target: the predicted std of 100 random poses (the first 100 candidates)
    let random: Vec<usize> = (0..100).collect();
    let target = predicted_std(&b, &random).unwrap();
    let plan = choose(&b, 60, &target, Criterion::Minimax, 3).unwrap();
    let planned = predicted_std(&b, &plan.chosen).unwrap();
    let worst = planned.iter().zip(&target).map(|(p, t)| p / t).fold(0.0, f64::max);
    assert!(worst <= 1.0, "60 planned poses: worst std ratio {worst:.3} to 100 random ones");
    // and 60 random ones do worse
    let sixty: Vec<usize> = (0..60).collect();
    let r60 = predicted_std(&b, &sixty).unwrap();
    let worst_random = r60.iter().zip(&target).map(|(p, t)| p / t).fold(0.0, f64::max);
    assert!(worst_random > worst, "random 60: {worst_random:.3}, planned: {worst:.3}");
    let ix = indices(&b, &plan.chosen);
    assert!(ix.condition_number.is_finite() && ix.o3 > 0.0 && ix.o4 > 0.0 && ix.o1 > 0.0);
}

#[test]
fn the_predicted_std_comes_true_in_simulated_fits() {
    // 40 planned poses, fitted 1200 times with new noise as W says: each parameter's
    // empirical std within 10 % of the prediction (a sample std over 1200 fits is
    // within +-7 % at 3.5 sigma of its own), the median within 4 %
    let m = compound5();
    let free = m.identified();
    let cands = halton(&strokes(&m), 800, 0);
    let b = blocks(&m, &free, m.sigma, &cands).unwrap();
    let target = vec![1.0; free.len()];
    let plan = choose(&b, 40, &target, Criterion::D, 2).unwrap();
    let predicted = predicted_std(&b, &plan.chosen).unwrap();
    let qs: Vec<Vec<f64>> = plan.chosen.iter().map(|&i| cands[i].clone()).collect();
    let nominal = m.nominal();
    let fits: Vec<Vec<f64>> = (0..1200u64)
        .into_par_iter()
        .map(|r| {
            let obs = model_frame_observations(&m, &nominal, &qs, Some(&m.sigma), &mut crate::rng::stream(r, 5));
            let problem = Problem::new(&m, &obs, free.clone(), m.sigma).unwrap();
            identify(&problem, &nominal, &FitOptions::default()).unwrap().identified
        })
        .collect();
    let mut ratios = Vec::new();
    for c in 0..free.len() {
        let v: Vec<f64> = fits.iter().map(|f| f[c]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0)).sqrt();
        ratios.push(sd / predicted[c]);
    }
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!((0.96..1.04).contains(&median), "median empirical/predicted {median:.3}: {ratios:?}");
    assert!(ratios.iter().all(|r| (0.9..1.1).contains(r)), "{ratios:?}");
}

#[test]
fn plans_are_deterministic_and_thread_count_independent() {
    let m = compound5();
    let free = m.identified();
    let cands = halton(&strokes(&m), 500, 7);
    let b = blocks(&m, &free, m.sigma, &cands).unwrap();
    let target = predicted_std(&b, &(0..100).collect::<Vec<_>>()).unwrap();
    let a = choose(&b, 30, &target, Criterion::Minimax, 2).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let one = pool.install(|| choose(&b, 30, &target, Criterion::Minimax, 2).unwrap());
    assert_eq!(a, one);
    assert!(choose(&b, 501, &target, Criterion::Minimax, 2).is_none(), "more poses than candidates");
}

#[test]
fn halton_points_fill_the_strokes() {
    let pts = halton(&[(-10.0, 10.0), (0.0, 1.0)], 1000, 0);
    assert!(pts.iter().all(|p| (-10.0..=10.0).contains(&p[0]) && (0.0..=1.0).contains(&p[1])));
    let below = pts.iter().filter(|p| p[0] < 0.0 && p[1] < 0.5).count();
    assert!((240..=260).contains(&below), "a quarter of the box holds {below} of 1000");
}

/// Fitted values of `fits` sessions of the poses `qs` measured as `meta simulate`
/// measures them: the tip P and the retracted P' each with the position sigmas, the
/// tool axis `(P' - P) / |P' - P|`; weighed by the machine's sigmas.
fn tip_measured_fits(m: &Machine, free: &[usize], qs: &[Vec<f64>], retract: f64, fits: u64) -> Vec<Vec<f64>> {
    use rand_distr::{Distribution, StandardNormal};
    let nominal = m.nominal();
    let chain = crate::kinematics::Chain::new(m, &nominal);
    (0..fits)
        .into_par_iter()
        .map(|r| {
            let mut rng = crate::rng::stream(r, 6);
            let mut noise = |k: usize| -> f64 {
                let z: f64 = StandardNormal.sample(&mut rng);
                z * m.sigma[k]
            };
            let obs: Vec<Observation> = qs
                .iter()
                .map(|q| {
                    let f = chain.pose(q);
                    let p = nalgebra::Vector3::new(f[0], f[1], f[2]);
                    let a = nalgebra::Vector3::new(f[3], f[4], f[5]);
                    let tip = p + nalgebra::Vector3::new(noise(0), noise(1), noise(2));
                    let back = p + a * retract + nalgebra::Vector3::new(noise(0), noise(1), noise(2));
                    let axis = (back - tip).normalize();
                    let y = [tip.x, tip.y, tip.z, axis.x, axis.y, axis.z];
                    Observation { q: q.clone(), y, std: None, rot: None, axes: None, cov: None }
                })
                .collect();
            let problem = Problem::new(m, &obs, free.to_vec(), m.sigma).unwrap();
            identify(&problem, &nominal, &FitOptions::default()).unwrap().identified
        })
        .collect()
}

#[test]
fn with_the_tips_noise_the_sandwich_comes_true_and_the_papers_covariance_does_not() {
    // 40 planned poses, 1200 sessions measured tip by tip: each parameter's empirical
    // std within 10 % of the sandwich prediction (a sample std over 1200 fits is within
    // +-7 % at 3.5 sigma), the median within 4 %; (J'WJ)^-1 misses some parameter by
    // more than 20 % (alpha3 of compound5: the axis shares P's noise)
    let m = compound5();
    let free = m.identified();
    let cands = halton(&strokes(&m), 800, 0);
    let b = blocks(&m, &free, m.sigma, &cands).unwrap();
    let plan = choose(&b, 40, &vec![1.0; free.len()], Criterion::D, 2).unwrap();
    let qs: Vec<Vec<f64>> = plan.chosen.iter().map(|&i| cands[i].clone()).collect();
    let noise = tip_noise(&m, m.sigma, &cands, 150.0);
    let sandwich = sandwich_std(&b, &noise, &plan.chosen).unwrap();
    let paper = predicted_std(&b, &plan.chosen).unwrap();
    let fits = tip_measured_fits(&m, &free, &qs, 150.0, 1200);
    let empirical: Vec<f64> = (0..free.len())
        .map(|c| {
            let v: Vec<f64> = fits.iter().map(|f| f[c]).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0)).sqrt()
        })
        .collect();
    let ratios: Vec<f64> = empirical.iter().zip(&sandwich).map(|(e, s)| e / s).collect();
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!((0.96..1.04).contains(&median), "median empirical/sandwich {median:.3}: {ratios:?}");
    assert!(ratios.iter().all(|r| (0.9..1.1).contains(r)), "empirical/sandwich {ratios:?}");
    let worst_paper = empirical.iter().zip(&paper).map(|(e, p)| (e / p - 1.0).abs()).fold(0.0, f64::max);
    assert!(worst_paper > 0.2, "(J'WJ)^-1 within {worst_paper:.3} of every empirical std");
}

#[test]
fn a_retraction_moves_the_tip_along_the_tool_axis_by_the_linear_axes_alone() {
    let m = compound5();
    let chain = crate::kinematics::Chain::new(&m, &m.nominal());
    for q in halton(&strokes(&m), 20, 3) {
        let back = retracted(&m, &chain, &q, 150.0).unwrap();
        let (f, g) = (chain.pose(&q), chain.pose(&back));
        for r in 0..3 {
            assert!((g[r] - (f[r] + 150.0 * f[3 + r])).abs() < 1e-6, "{q:?}: {g:?} against {f:?}");
        }
        // the rotary axes stay where they were
        for (j, jt) in m.joints.iter().enumerate() {
            if jt.kind == crate::machine::JointKind::Revolute {
                assert_eq!(back[j], q[j]);
            }
        }
    }
}

#[test]
fn the_e_and_o4_exchanges_improve_their_own_criterion_over_the_d_start() {
    let m = compound5();
    let free = m.identified();
    let cands = halton(&strokes(&m), 600, 2);
    let b = blocks(&m, &free, m.sigma, &cands).unwrap();
    let target = predicted_std(&b, &(0..100).collect::<Vec<_>>()).unwrap();
    let start = greedy(&b, 30).unwrap();
    for c in [Criterion::E, Criterion::O4] {
        let plan = choose(&b, 30, &target, c, 2).unwrap();
        let before = spectral(&information(&b, &start), &target, c);
        let after = spectral(&information(&b, &plan.chosen), &target, c);
        assert!(after <= before, "{c:?}: {after} after, {before} from the greedy start");
        assert!((after - plan.score).abs() <= 1e-9 * after.abs(), "{c:?}: score {} against {after}", plan.score);
    }
}
