//! The charts' in-control false-alarm rate and detection delays, measured by
//! simulation over many seeds (short runs here; `tests/drift_charts.rs -- --ignored`
//! runs the long ones and prints the figures the README quotes).

use super::simulation::{example_covariance, simulated_nights, simulated_reference};
use super::*;

pub(crate) fn truth(seed: u64) -> DMatrix<f64> {
    example_covariance(seed)
}

fn names(p: usize) -> Vec<String> {
    (0..p).map(|i| format!("p{i}")).collect()
}

pub(crate) fn reference_of(sigma: &DMatrix<f64>, n: usize, seed: u64) -> (Reference, DMatrix<f64>) {
    simulated_reference(sigma, n, seed).unwrap()
}

#[test]
fn in_control_nights_alarm_at_most_once_a_year() {
    // 12 references of 10 sessions, 365 nights each: the expected count is at most
    // 12; Poisson(12) exceeds 22 with probability 0.5 %
    let sigma = truth(1);
    let mut alarms = 0;
    for seed in 0..12 {
        let (r, l) = reference_of(&sigma, 10, 100 + seed);
        alarms += simulated_nights(&r, &l, 365, 200 + seed, |_| DVector::zeros(16))
            .iter()
            .filter(|j| j.alarm != Alarm::None)
            .count();
    }
    assert!(alarms <= 22, "{alarms} alarms in 12 x 365 in-control nights");
}

#[test]
fn a_step_of_5_sigma_is_flagged_on_its_first_night_and_named() {
    let sigma = truth(2);
    let (mut first, mut within3, mut named, mut trials) = (0, 0, 0, 0);
    for seed in 0..10 {
        let (r, l) = reference_of(&sigma, 10, 300 + seed);
        for k in 0..16 {
            let step = 5.0 * sigma[(k, k)].sqrt();
            let j = simulated_nights(&r, &l, 3, 400 + 16 * seed + k as u64, |_| {
                let mut v = DVector::zeros(16);
                v[k] = step;
                v
            });
            trials += 1;
            first += usize::from(j[0].alarm != Alarm::None);
            within3 += usize::from(j.iter().any(|x| x.alarm != Alarm::None));
            // the parameter or its near-collinear partner
            let partner = match k {
                0 => 1,
                1 => 0,
                5 => 9,
                9 => 5,
                _ => k,
            };
            if let Some(x) = j.iter().find(|x| x.alarm != Alarm::None) {
                named +=
                    usize::from(x.named.first().is_some_and(|n| *n == format!("p{k}") || *n == format!("p{partner}")));
            }
        }
    }
    let share = |c: usize| c as f64 / trials as f64;
    assert!(share(first) >= 0.8, "first night {:.3}", share(first));
    assert!(share(within3) >= 0.97, "within 3 nights {:.3}", share(within3));
    assert!(named as f64 / within3.max(1) as f64 >= 0.9, "named {named} of {within3}");
}

/// Nights until the first alarm (capped at `cap`).
fn delay(r: &Reference, l: &DMatrix<f64>, seed: u64, cap: usize, shift: impl Fn(usize) -> DVector<f64>) -> usize {
    simulated_nights(r, l, cap, seed, shift).iter().position(|j| j.alarm != Alarm::None).map_or(cap, |i| i + 1)
}

/// Mean nights to the first alarm of a 1 sigma step and of a 0.1 sigma a night ramp in
/// one parameter, with a reference of `n` sessions.
fn delays(n: usize, references: u64) -> (f64, f64) {
    let sigma = truth(3);
    let (mut step, mut ramp, mut trials) = (0usize, 0usize, 0usize);
    for seed in 0..references {
        let (r, l) = reference_of(&sigma, n, 500 + seed);
        for k in [2usize, 7, 12, 15] {
            let s = sigma[(k, k)].sqrt();
            let unit = |a: f64| {
                let mut v = DVector::zeros(16);
                v[k] = a * s;
                v
            };
            step += delay(&r, &l, 600 + 16 * seed + k as u64, 100, |_| unit(1.0));
            ramp += delay(&r, &l, 700 + 16 * seed + k as u64, 100, |t| unit(0.1 * (t + 1) as f64));
            trials += 1;
        }
    }
    (step as f64 / trials as f64, ramp as f64 / trials as f64)
}

#[test]
fn a_ramp_of_0_1_sigma_a_night_is_found_within_25_nights_and_a_1_sigma_step_with_a_longer_baseline() {
    // with 10 baseline sessions the reference mean is itself 0.32 sigma off, which an
    // EWMA cannot average away: a 1 sigma step is then a 2 sd signal against a 4 sd
    // limit (measured: about 66 nights); 40 sessions halve that error
    let (step10, ramp10) = delays(10, 6);
    let (step40, _) = delays(40, 6);
    assert!(ramp10 <= 25.0, "0.1 sigma a night: {ramp10:.1} nights on average");
    assert!(step40 < step10, "a longer baseline finds a 1 sigma step sooner: {step40:.1} vs {step10:.1}");
}

#[test]
fn the_limits_are_deterministic_for_a_seed() {
    let sigma = truth(4);
    let (a, _) = reference_of(&sigma, 10, 7);
    let (b, _) = reference_of(&sigma, 10, 7);
    assert_eq!(a, b);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let (c, _) = pool.install(|| reference_of(&sigma, 10, 7));
    assert_eq!(a, c, "one thread or two");
}

#[test]
fn a_gross_baseline_session_is_screened_out() {
    let sigma = truth(5);
    let l = sigma.clone().cholesky().unwrap().l();
    let mut rng = crate::rng::stream(9, 1);
    let mut base: Vec<(String, Vec<f64>)> =
        (0..10).map(|i| (format!("b{i}"), draw(&l, &mut rng).iter().copied().collect())).collect();
    base[4].1[3] += 20.0 * sigma[(3, 3)].sqrt();
    let r = reference(&names(16), &base, &rows(&sigma), 365.0, 1).unwrap();
    assert_eq!(r.screened, vec!["b4".to_string()]);
    assert_eq!(r.sessions.len(), 9);
}

#[test]
fn bad_settings_are_errors() {
    let sigma = truth(6);
    let base: Vec<(String, Vec<f64>)> = (0..2).map(|i| (format!("b{i}"), vec![0.0; 16])).collect();
    assert_eq!(reference(&names(16), &base, &rows(&sigma), 365.0, 0).unwrap_err(), SpcError::TooFewSessions(2));
    let base: Vec<(String, Vec<f64>)> = (0..5).map(|i| (format!("b{i}"), vec![0.0; 16])).collect();
    assert_eq!(reference(&names(16), &base, &rows(&sigma), 1.0, 0).unwrap_err(), SpcError::Arl0(1.0));
}

#[test]
fn a_correlated_parameter_alone_is_judged_by_what_the_others_predict_of_it() {
    // p1 follows p0 to |rho| near 0.98 (example_covariance): a step of 1 sigma of p1
    // alone is 1 marginal sd but about sqrt(S_11 (S^-1)_11) (3.2) conditional sds
    let sigma = truth(7);
    let (r, l) = reference_of(&sigma, 10, 11);
    let s = mat(&r.covariance);
    let inv = s.clone().try_inverse().unwrap();
    let gain = (s[(1, 1)] * inv[(1, 1)]).sqrt();
    assert!(gain > 2.5, "p1's gain {gain}");
    let mut x = DVector::from_column_slice(&r.mean);
    x[1] += s[(1, 1)].sqrt();
    let j = judge(&r, &[x.iter().copied().collect()]).unwrap();
    let inflate = (1.0 + 1.0 / r.sessions.len() as f64).sqrt();
    assert!((j[0].z[1] - gain / inflate).abs() < 1e-9, "z {} against {}", j[0].z[1], gain / inflate);
    // the limits in the parameter's unit: z is the distance from the value the others
    // predict, in the spread
    for k in 0..16 {
        let back = (x[k] - j[0].expected[k]) / j[0].spread[k];
        assert!((back - j[0].z[k]).abs() < 1e-9, "p{k}: {back} against z {}", j[0].z[k]);
    }
    let _ = l;
}
