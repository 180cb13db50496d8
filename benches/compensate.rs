//! Compensation of 100,000 targets with the identified model (issue 8's target: under
//! 1 s here), as nominal commands and as poses (which need the nominal solution first).

use criterion::{Criterion, criterion_group, criterion_main};
use meta::compensate::{self, Targets};
use meta::kinematics::Chain;
use meta::machine::Machine;
use meta::simulate::{TruthFile, random_joints};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let t = TruthFile::load(Path::new("pipelines/table3-truth.toml")).unwrap();
    let identified = m.values_from(&t.parameters).unwrap();
    let nominal = m.nominal();
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let program = random_joints(&strokes, 100_000, &mut meta::rng::stream(1, 0));
    let chain = Chain::new(&m, &nominal);
    let poses: Vec<_> = program.iter().map(|q| chain.pose(q)).collect();
    let commands = Targets::Commands(program);
    let poses = Targets::Poses(poses);
    let opts = Default::default();
    let mut g = c.benchmark_group("compensate");
    g.sample_size(10);
    g.bench_function("100k_commands", |b| {
        b.iter(|| compensate::compensate(&m, &nominal, &identified, &commands, &opts).len())
    });
    g.bench_function("100k_poses", |b| {
        b.iter(|| compensate::compensate(&m, &nominal, &identified, &poses, &opts).len())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
