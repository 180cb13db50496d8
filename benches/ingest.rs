//! Ingest of a session of 1,000,000 points (issue 3's target: under 2 s here):
//! parsing the SA export and the axis log, pairing, the base frame, the poses, and
//! writing the parquet outputs.

use criterion::{Criterion, criterion_group, criterion_main};
use meta::ingest::session::{self, IngestOptions};
use meta::ingest::stage as output;
use meta::machine::Machine;
use meta::simulate::{self, Dialect, SimSpec, sa_writer};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let spec = SimSpec::paper(&m, m.nominal(), 416_000, 84_000, 1);
    let s = simulate::simulate(&m, &spec);
    assert!(s.points.len() >= 1_000_000, "{} points", s.points.len());
    let files = sa_writer::render(&m, &s, &Dialect::default());
    let (sa, axes): (Vec<_>, Vec<_>) = files.into_iter().partition(|(n, _)| n != "axes.csv");
    let opts = IngestOptions::default();
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("ingest");
    group.sample_size(10);
    group.bench_function("parse_sa_1m_points", |b| {
        b.iter(|| meta::ingest::sa::parse_bytes(&sa[0].1, "points.txt").unwrap().points.len())
    });
    group.bench_function("parse_axes_500k_rows", |b| {
        b.iter(|| meta::ingest::axes::parse(&axes[0].1[..], "axes.csv", &m).unwrap().rows.len())
    });
    let ing = session::ingest(&sa, ("axes.csv", &axes[0].1), &m, &opts).unwrap();
    group.bench_function("write_outputs", |b| b.iter(|| output::write_all(dir.path(), &m, &ing, &opts, &[]).unwrap()));
    group.bench_function("ingest_1m_points", |b| {
        b.iter(|| {
            let ing = session::ingest(&sa, ("axes.csv", &axes[0].1), &m, &opts).unwrap();
            output::write_all(dir.path(), &m, &ing, &opts, &[]).unwrap();
            ing.poses.len()
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
