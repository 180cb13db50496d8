//! The long runs of the nightly drift charts (`meta::nightly::spc`), whose figures the
//! README quotes: `cargo test --release --test drift_charts -- --ignored --nocapture`.
//! Two covariances: `spc::example_covariance` (16 parameters, moderate correlations),
//! and compound5's own as a nightly session sees it (a simulated session ingested
//! with the fitted frame, 18 parameters, its `covariance.parquet`). References from 10
//! baseline sessions; steps and ramps in units of a parameter's session-to-session std.
//! The short versions of each check run in `cargo test` (src/nightly/spc/tests.rs).

use assert_cmd::Command;
use meta::nightly::spc::{self, Alarm, Judgement};
use nalgebra::{DMatrix, DVector};
use std::path::Path;

fn first_alarm(j: &[Judgement]) -> Option<usize> {
    j.iter().position(|x| x.alarm != Alarm::None)
}

/// Runs the scenarios over 100 references (`DRIFT_REFERENCES`) and prints what they measure; returns the
/// false alarms per 365 nights. `partner[k]`: the parameter most correlated with k.
fn scenarios(sigma: &DMatrix<f64>, names: &[String]) -> f64 {
    let p = sigma.nrows();
    let unit = |k: usize, a: f64| {
        let mut v = DVector::zeros(p);
        v[k] = a * sigma[(k, k)].sqrt();
        v
    };
    let partner: Vec<usize> = (0..p)
        .map(|k| {
            let rho = |j: usize| (sigma[(k, j)] / (sigma[(k, k)] * sigma[(j, j)]).sqrt()).abs();
            (0..p).filter(|&j| j != k).max_by(|&a, &b| rho(a).total_cmp(&rho(b))).unwrap_or(k)
        })
        .collect();
    let (mut alarms, mut total) = (0usize, 0usize);
    let (mut first, mut within3, mut named, mut trials) = (0usize, 0usize, 0usize, 0usize);
    let (mut step1, mut ramp) = (vec![0usize; p], vec![0usize; p]);
    // 100 references: the false-alarm rate is heavy-tailed over them (a reference whose
    // mean came out far alarms for many nights), and 20 can be one such away from 1.3
    let seeds: u64 = std::env::var("DRIFT_REFERENCES").ok().and_then(|s| s.parse().ok()).unwrap_or(100);
    for seed in 0..seeds {
        let (r, l) = spc::simulated_reference(sigma, 10, 1000 + seed).unwrap();
        let quiet = spc::simulated_nights(&r, &l, 3650, 2000 + seed, |_| DVector::zeros(p));
        alarms += quiet.iter().filter(|x| x.alarm != Alarm::None).count();
        total += quiet.len();
        for k in 0..p {
            let j = spc::simulated_nights(&r, &l, 3, 3000 + 32 * seed + k as u64, |_| unit(k, 5.0));
            trials += 1;
            first += usize::from(j[0].alarm != Alarm::None);
            if let Some(i) = first_alarm(&j) {
                within3 += 1;
                let ok = |n: &String| *n == format!("p{k}") || *n == format!("p{}", partner[k]);
                named += usize::from(j[i].named.first().is_some_and(ok));
            }
            step1[k] += first_alarm(&spc::simulated_nights(&r, &l, 200, 4000 + 32 * seed + k as u64, |_| unit(k, 1.0)))
                .map_or(200, |i| i + 1);
            ramp[k] += first_alarm(&spc::simulated_nights(&r, &l, 200, 5000 + 32 * seed + k as u64, |t| {
                unit(k, 0.1 * (t + 1) as f64)
            }))
            .map_or(200, |i| i + 1);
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
    let mean = |v: &[usize]| v.iter().sum::<usize>() as f64 / (v.len() as u64 * seeds) as f64;
    println!(
        "1 sigma step: {:.1} nights to the alarm on average; 0.1 sigma a night: {:.1} nights",
        mean(&step1),
        mean(&ramp)
    );
    // the gain of the regression-adjusted charts: sqrt(S_kk (S^-1)_kk)
    let inv = sigma.clone().try_inverse().unwrap();
    println!("| parameter | sqrt(S_kk (S^-1)_kk) | 1 sigma step: nights | 0.1 sigma/night: nights |");
    println!("|---|---|---|---|");
    for k in 0..p {
        let gain = (sigma[(k, k)] * inv[(k, k)]).sqrt();
        let d = |v: &[usize]| v[k] as f64 / seeds as f64;
        println!("| {} | {gain:.2} | {:.1} | {:.1} |", names[k], d(&step1), d(&ramp));
    }
    per_year
}

#[test]
#[ignore = "long: about 45 s; run with --ignored --nocapture"]
fn example_covariance_false_alarms_and_detection_delays() {
    let sigma = spc::example_covariance(7);
    let names: Vec<String> = (0..16).map(|i| format!("p{i}")).collect();
    let per_year = scenarios(&sigma, &names);
    assert!(per_year <= 1.0, "{per_year:.2} false alarms per 365 nights");
}

/// compound5's covariance as a nightly session has it: a simulated session of the
/// table 3 machine, ingested with the fitted frame and fitted.
fn compound5_covariance() -> (DMatrix<f64>, Vec<String>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let meta = |args: &[&str]| {
        Command::cargo_bin("meta").unwrap().current_dir(root).args(args).assert().success();
    };
    let (raw, out) = (dir.path().join("raw"), dir.path().join("out"));
    let (raw, out) = (raw.to_str().unwrap(), out.to_str().unwrap());
    meta(&["simulate", "--truth", "pipelines/table3-truth.toml", "--seed", "1", "--out", raw]);
    meta(&["ingest", raw, "--frame", "fit", "--out", out]);
    meta(&["fit", out, "--folds", "0", "--bootstrap", "0"]);
    let path = dir.path().join("out/covariance.parquet");
    let df = meta::table::read_parquet(&path).unwrap();
    let names = meta::table::str_column(&df, "name", &path).unwrap();
    let p = names.len();
    let mut m = DMatrix::zeros(p, p);
    for (j, n) in names.iter().enumerate() {
        let c = meta::table::f64_column(&df, n, &path).unwrap();
        for i in 0..p {
            m[(i, j)] = c[i];
        }
    }
    (m, names)
}

#[test]
#[ignore = "long: about 45 s; run with --ignored --nocapture"]
fn compound5_false_alarms_and_detection_delays() {
    let (sigma, names) = compound5_covariance();
    let per_year = scenarios(&sigma, &names);
    assert!(per_year <= 1.0, "{per_year:.2} false alarms per 365 nights");
}
