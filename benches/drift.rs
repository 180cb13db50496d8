//! The nightly drift charts: estimating a reference (with its limits' calibration by
//! simulation, once per reference) and judging a year of nights against it.

use criterion::{Criterion, criterion_group, criterion_main};
use meta::nightly::spc;
use rand::Rng;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    // 16 parameters with stds over three decades and correlated pairs
    let p = 16;
    let mut rng = meta::rng::stream(1, 0);
    let f: Vec<Vec<f64>> = (0..p).map(|_| (0..3).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
    let cov: Vec<Vec<f64>> = (0..p)
        .map(|i| {
            (0..p)
                .map(|j| {
                    let r = (0..3).map(|k| f[i][k] * f[j][k]).sum::<f64>() + if i == j { 0.5 } else { 0.0 };
                    r * 10f64.powf(-3.0 + 3.0 * i as f64 / p as f64) * 10f64.powf(-3.0 + 3.0 * j as f64 / p as f64)
                })
                .collect()
        })
        .collect();
    let names: Vec<String> = (0..p).map(|i| format!("p{i}")).collect();
    let draw = |rng: &mut rand_chacha::ChaCha8Rng| -> Vec<f64> {
        // diagonal draws are enough for timing
        (0..p).map(|i| cov[i][i].sqrt() * rng.random_range(-1.7..1.7)).collect()
    };
    let base: Vec<(String, Vec<f64>)> = (0..10).map(|i| (format!("b{i}"), draw(&mut rng))).collect();
    c.bench_function("drift_reference_10_sessions_16_params_with_calibration", |b| {
        b.iter(|| spc::reference(black_box(&names), &base, &cov, 365.0, 0).unwrap())
    });
    let r = spc::reference(&names, &base, &cov, 365.0, 0).unwrap();
    let year: Vec<Vec<f64>> = (0..365).map(|_| draw(&mut rng)).collect();
    c.bench_function("drift_judge_365_nights_16_params", |b| b.iter(|| spc::judge(black_box(&r), &year).unwrap()));
    // what `meta run` does for a year of new sessions: each judged, as it is
    // committed, against the history before it (a history of 375 x 16 rows)
    let mut hist = Vec::new();
    let sessions: Vec<String> = (0..375).map(|i| format!("2026-{:03}", i)).collect();
    for (i, s) in sessions.iter().enumerate() {
        let v = if i < 10 { base[i].1.clone() } else { year[i - 10].clone() };
        for (k, n) in names.iter().enumerate() {
            hist.push(row(s, n, v[k], cov[k][k].sqrt()));
        }
    }
    let mut r10 = r.clone();
    r10.sessions = sessions[..10].to_vec();
    let stored =
        meta::nightly::drift::Stored { start: None, note: String::new(), reference: Some(r10), keys: Vec::new() };
    c.bench_function("drift_meta_run_judges_a_year_of_sessions_one_by_one", |b| {
        b.iter(|| {
            for s in &sessions[10..] {
                black_box(meta::nightly::drift::judge_session(&mut hist, &stored, s));
            }
        })
    });
}

fn row(session: &str, parameter: &str, identified: f64, std: f64) -> meta::nightly::history::Row {
    meta::nightly::history::Row {
        session: session.into(),
        parameter: parameter.into(),
        identified,
        std,
        std_total: std,
        ..Default::default()
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
