//! `meta plan`'s work: 10,000 candidates of compound5 down to 50 poses (greedy
//! D-optimal start, minimax exchange passes), the candidates' Jacobians included; and
//! the whole plan as the command builds it (the stroke grid, identifiability, the
//! sandwich with the tips' noise, verify poses, sequencing, the curve).

use criterion::{Criterion, criterion_group, criterion_main};
use meta::machine::Machine;
use meta::plan::{self, Criterion as Design};
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let free = m.identified();
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let cands = plan::halton(&strokes, 10_000, 0);
    let random: Vec<usize> = (0..100).map(|i| i * 97).collect();
    let mut g = c.benchmark_group("plan");
    g.sample_size(10);
    g.bench_function("plan_10000_candidates_to_50_poses_minimax", |b| {
        b.iter(|| {
            let blocks = plan::blocks(&m, &free, m.sigma, black_box(&cands)).unwrap();
            let target = plan::predicted_std(&blocks, &random).unwrap();
            plan::choose(&blocks, 50, &target, Design::Minimax, 3).unwrap()
        })
    });
    let req = plan::build::Request {
        strokes: strokes.clone(),
        speeds: plan::build::default_speeds(&m),
        poses: Some(50),
        verify: 20,
        candidates: 10_000,
        seed: 0,
        criterion: Design::Minimax,
        positions_only: false,
        target: plan::build::Target::default(),
        retract: 150.0,
        linear_retraction: false,
    };
    g.bench_function("meta_plan_50_poses_whole", |b| b.iter(|| plan::build::build(&m, black_box(&req)).unwrap()));
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
