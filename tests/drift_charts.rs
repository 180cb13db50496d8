//! The long runs of the nightly drift charts (`meta::nightly::spc`), whose figures the
//! README quotes: `cargo test --release --test drift_charts -- --ignored --nocapture`.
//! Parameters: 16 like compound5's (`spc::example_covariance`), references from 10
//! baseline sessions, steps and ramps in units of a parameter's session-to-session std.
//! The short versions of each check run in `cargo test` (src/nightly/spc/tests.rs).

use meta::nightly::spc::{self, Alarm, Judgement};
use nalgebra::DVector;

fn first_alarm(j: &[Judgement]) -> Option<usize> {
    j.iter().position(|x| x.alarm != Alarm::None)
}

#[test]
#[ignore = "long: about a minute; run with --ignored --nocapture"]
fn false_alarms_and_detection_delays() {
    let sigma = spc::example_covariance(7);
    let unit = |k: usize, a: f64| {
        let mut v = DVector::zeros(16);
        v[k] = a * sigma[(k, k)].sqrt();
        v
    };
    let (mut alarms, mut total) = (0usize, 0usize);
    let (mut first, mut within3, mut named, mut trials) = (0usize, 0usize, 0usize, 0usize);
    let (mut step1, mut ramp, mut delays) = (0usize, 0usize, 0usize);
    for seed in 0..20u64 {
        let (r, l) = spc::simulated_reference(&sigma, 10, 1000 + seed).unwrap();
        let quiet = spc::simulated_nights(&r, &l, 3650, 2000 + seed, |_| DVector::zeros(16));
        alarms += quiet.iter().filter(|x| x.alarm != Alarm::None).count();
        total += quiet.len();
        for k in 0..16 {
            let j = spc::simulated_nights(&r, &l, 3, 3000 + 16 * seed + k as u64, |_| unit(k, 5.0));
            trials += 1;
            first += usize::from(j[0].alarm != Alarm::None);
            if let Some(i) = first_alarm(&j) {
                within3 += 1;
                let partner = [(0, 1), (1, 0), (5, 9), (9, 5)].iter().find(|p| p.0 == k).map_or(k, |p| p.1);
                named += usize::from(
                    j[i].named.first().is_some_and(|n| *n == format!("p{k}") || *n == format!("p{partner}")),
                );
            }
            step1 += first_alarm(&spc::simulated_nights(&r, &l, 200, 4000 + 16 * seed + k as u64, |_| unit(k, 1.0)))
                .map_or(200, |i| i + 1);
            ramp += first_alarm(&spc::simulated_nights(&r, &l, 200, 5000 + 16 * seed + k as u64, |t| {
                unit(k, 0.1 * (t + 1) as f64)
            }))
            .map_or(200, |i| i + 1);
            delays += 1;
        }
    }
    let per_year = alarms as f64 / total as f64 * 365.0;
    println!("in control: {alarms} alarm nights in {total} nights, {per_year:.2} per 365 nights");
    println!(
        "5 sigma step: first night {:.1} %, within 3 nights {:.1} %, the parameter or its partner named {:.1} %",
        100.0 * first as f64 / trials as f64,
        100.0 * within3 as f64 / trials as f64,
        100.0 * named as f64 / within3.max(1) as f64
    );
    println!(
        "1 sigma step: {:.1} nights to the alarm on average; 0.1 sigma a night: {:.1} nights",
        step1 as f64 / delays as f64,
        ramp as f64 / delays as f64
    );
    assert!(per_year <= 1.0, "{per_year:.2} false alarms per 365 nights");
}
