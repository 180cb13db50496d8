//! The long runs of the nightly drift charts (`meta::nightly::spc`), whose figures
//! docs/validation.md quotes: `cargo test --release --test drift_charts -- --nocapture`.
//! Two covariances: `spc::simulation::example_covariance` (16 parameters, moderate correlations),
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

/// What the scenarios measured over the references.
struct Measured {
    /// False alarms per 365 in-control nights.
    per_year: f64,
    /// Shares of the 5 sigma steps flagged on their first night, within 3 nights, and
    /// (of those flagged) with the parameter or its partner named first.
    first: f64,
    within3: f64,
    named: f64,
    /// Nights to the alarm, averaged over parameters and references: a 1 sigma step,
    /// and a ramp of 0.1 sigma a night.
    step1: f64,
    ramp: f64,
}

/// Counts of one reference's runs: (alarm nights, nights, first, within 3, named,
/// trials, step1 nights per parameter, ramp nights per parameter).
type Counts = (usize, usize, usize, usize, usize, usize, Vec<usize>, Vec<usize>);

/// Runs the scenarios over 100 references (`DRIFT_REFERENCES`), each from its own
/// seeds in parallel, and prints what they measure. `partner[k]`: the parameter most
/// correlated with k.
fn scenarios(sigma: &DMatrix<f64>, names: &[String]) -> Measured {
    use rayon::prelude::*;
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
    // 100 references: the false-alarm rate is heavy-tailed over them (a reference whose
    // mean came out far alarms for many nights), and 20 can be one such away from 1.3
    let seeds: u64 = std::env::var("DRIFT_REFERENCES").ok().and_then(|s| s.parse().ok()).unwrap_or(100);
    let one = |seed: u64| -> Counts {
        let (r, l) = spc::simulation::simulated_reference(sigma, 10, 1000 + seed).unwrap();
        let quiet = spc::simulation::simulated_nights(&r, &l, 3650, 2000 + seed, |_| DVector::zeros(p));
        let alarms = quiet.iter().filter(|x| x.alarm != Alarm::None).count();
        let (mut first, mut within3, mut named, mut trials) = (0usize, 0usize, 0usize, 0usize);
        let (mut step1, mut ramp) = (vec![0usize; p], vec![0usize; p]);
        for k in 0..p {
            let j = spc::simulation::simulated_nights(&r, &l, 3, 3000 + 32 * seed + k as u64, |_| unit(k, 5.0));
            trials += 1;
            first += usize::from(j[0].alarm != Alarm::None);
            if let Some(i) = first_alarm(&j) {
                within3 += 1;
                // the simulated reference names its parameters p0, p1, ...
                let ok = |n: &String| *n == format!("p{k}") || *n == format!("p{}", partner[k]);
                named += usize::from(j[i].named.first().is_some_and(ok));
            }
            step1[k] +=
                first_alarm(&spc::simulation::simulated_nights(&r, &l, 200, 4000 + 32 * seed + k as u64, |_| {
                    unit(k, 1.0)
                }))
                .map_or(200, |i| i + 1);
            ramp[k] += first_alarm(&spc::simulation::simulated_nights(&r, &l, 200, 5000 + 32 * seed + k as u64, |t| {
                unit(k, 0.1 * (t + 1) as f64)
            }))
            .map_or(200, |i| i + 1);
        }
        (alarms, quiet.len(), first, within3, named, trials, step1, ramp)
    };
    let counts: Vec<Counts> = (0..seeds).into_par_iter().map(one).collect();
    let sum = |f: fn(&Counts) -> usize| counts.iter().map(f).sum::<usize>();
    let (alarms, total) = (sum(|c| c.0), sum(|c| c.1));
    let (first, within3, named, trials) = (sum(|c| c.2), sum(|c| c.3), sum(|c| c.4), sum(|c| c.5));
    let step1: Vec<usize> = (0..p).map(|k| counts.iter().map(|c| c.6[k]).sum()).collect();
    let ramp: Vec<usize> = (0..p).map(|k| counts.iter().map(|c| c.7[k]).sum()).collect();
    let per_year = alarms as f64 / total as f64 * 365.0;
    let m = Measured {
        per_year,
        first: first as f64 / trials as f64,
        within3: within3 as f64 / trials as f64,
        named: named as f64 / within3.max(1) as f64,
        step1: step1.iter().sum::<usize>() as f64 / (p as u64 * seeds) as f64,
        ramp: ramp.iter().sum::<usize>() as f64 / (p as u64 * seeds) as f64,
    };
    println!("in control: {alarms} alarm nights in {total} nights, {per_year:.2} per 365 nights");
    println!(
        "5 sigma step: first night {:.1} %, within 3 nights {:.1} %, the parameter or its partner named {:.1} %",
        100.0 * m.first,
        100.0 * m.within3,
        100.0 * m.named
    );
    println!("1 sigma step: {:.1} nights to the alarm on average; 0.1 sigma a night: {:.1} nights", m.step1, m.ramp);
    // the gain of the regression-adjusted charts: sqrt(S_kk (S^-1)_kk)
    let inv = sigma.clone().try_inverse().unwrap();
    println!("| parameter | sqrt(S_kk (S^-1)_kk) | 1 sigma step: nights | 0.1 sigma/night: nights |");
    println!("|---|---|---|---|");
    for k in 0..p {
        let gain = (sigma[(k, k)] * inv[(k, k)]).sqrt();
        let d = |v: &[usize]| v[k] as f64 / seeds as f64;
        println!("| {} | {gain:.2} | {:.1} | {:.1} |", names[k], d(&step1), d(&ramp));
    }
    m
}

/// The documented targets (docs/validation.md, "Drift"), as bounds the sample can
/// fail: 100 references of 3650 in-control nights each put the false-alarm rate's
/// standard error near 0.1 a year; the 5 sigma shares are over p x 100 trials (a
/// binomial standard error of 0.2-0.3 % at 99 %).
fn assert_targets(m: &Measured, ramp_nights: f64) {
    assert!(m.per_year <= 1.0, "{:.2} false alarms per 365 nights, more than the arl0 of 365 allows", m.per_year);
    assert!(m.first >= 0.98, "a 5 sigma step flagged on its first night in {:.1} %", 100.0 * m.first);
    assert!(m.within3 >= 0.995, "a 5 sigma step flagged within 3 nights in {:.1} %", 100.0 * m.within3);
    assert!(m.named >= 0.99, "the stepped parameter (or its partner) named in {:.1} %", 100.0 * m.named);
    assert!(m.ramp <= ramp_nights, "a 0.1 sigma/night ramp flagged after {:.1} nights", m.ramp);
}

#[test]
fn example_covariance_false_alarms_and_detection_delays() {
    let sigma = spc::simulation::example_covariance(7);
    let names: Vec<String> = (0..16).map(|i| format!("p{i}")).collect();
    assert_targets(&scenarios(&sigma, &names), 20.0);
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
fn compound5_false_alarms_and_detection_delays() {
    let (sigma, names) = compound5_covariance();
    assert_targets(&scenarios(&sigma, &names), 12.0);
}
