//! `meta fit --folds 5 --bootstrap 1000` on 100 poses: about 1006 fits (issue 4's
//! target: under 0.75 s wall on this 2-core machine, close to 2x from one thread to
//! two), and how it grows with the poses and the replicates.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use meta::fit::{self, PoseIn, Settings};
use meta::machine::Machine;
use meta::simulate::{TruthFile, model_frame_observations, random_joints};
use std::path::Path;

fn dataset(m: &Machine, n: usize) -> Vec<PoseIn> {
    let t = TruthFile::load(Path::new("pipelines/table3-truth.toml")).unwrap();
    let truth = m.values_from(&t.parameters).unwrap();
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs = random_joints(&strokes, n + n / 5, &mut meta::rng::stream(1, 0));
    let obs = model_frame_observations(m, &truth, &qs, Some(&m.sigma), &mut meta::rng::stream(1, 1));
    obs.into_iter()
        .enumerate()
        .map(|(i, obs)| PoseIn {
            pose: i.to_string(),
            verify: i >= n,
            obs,
            source: "sim".into(),
            line: i + 1,
            env: None,
        })
        .collect()
}

fn settings(m: &Machine, bootstrap: usize) -> Settings {
    Settings {
        folds: 5,
        bootstrap,
        seed: 0,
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

fn bench(c: &mut Criterion) {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let poses = dataset(&m, 100);
    let s = settings(&m, 1000);
    let mut g = c.benchmark_group("fit");
    g.sample_size(10);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        g.bench_function(BenchmarkId::new("100_poses_5_folds_1000_boot", format!("{threads}_threads")), |b| {
            b.iter(|| pool.install(|| fit::run(&m, &poses, &s, &meta::progress::Silent).unwrap().replicates.len()))
        });
    }
    for n in [1000, 10_000] {
        let poses = dataset(&m, n);
        let s = settings(&m, 100);
        g.bench_function(BenchmarkId::new("5_folds_100_boot", format!("{n}_poses")), |b| {
            b.iter(|| fit::run(&m, &poses, &s, &meta::progress::Silent).unwrap().replicates.len())
        });
    }
    for reps in [250, 2000] {
        let s = settings(&m, reps);
        g.bench_function(BenchmarkId::new("100_poses_5_folds", format!("{reps}_boot")), |b| {
            b.iter(|| fit::run(&m, &poses, &s, &meta::progress::Silent).unwrap().replicates.len())
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
