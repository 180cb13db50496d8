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
    // 40 planned poses, fitted 150 times with new noise: each parameter's empirical std
    // within 10 % of the prediction (a sample std over 150 fits is within +-17 % at
    // 3 sigma of its own; the median ratio is held to 10 %, each within 25 %)
    let m = compound5();
    let free = m.identified();
    let cands = halton(&strokes(&m), 800, 0);
    let b = blocks(&m, &free, m.sigma, &cands).unwrap();
    let target = vec![1.0; free.len()];
    let plan = choose(&b, 40, &target, Criterion::D, 2).unwrap();
    let predicted = predicted_std(&b, &plan.chosen).unwrap();
    let qs: Vec<Vec<f64>> = plan.chosen.iter().map(|&i| cands[i].clone()).collect();
    let nominal = m.nominal();
    let fits: Vec<Vec<f64>> = (0..150u64)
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
    assert!((0.9..1.1).contains(&median), "median empirical/predicted {median:.3}: {ratios:?}");
    assert!(ratios.iter().all(|r| (0.75..1.25).contains(r)), "{ratios:?}");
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
