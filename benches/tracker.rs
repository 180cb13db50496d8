//! Ingest of an unattended session whose tracker log holds 5,000,000 samples (issue
//! 7's target: under 5 s here): the dwell windows (CSV read, time stamps, as-of join,
//! group-by), then the same ingest as SA exports, on the parsed windows.

use criterion::{Criterion, criterion_group, criterion_main};
use meta::ingest::session::{self, IngestOptions};
use meta::ingest::tracker_log::{self, TrackerOptions};
use meta::machine::Machine;
use meta::simulate::{self, SimSpec, tracker_writer};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    // 200 samples per point (3 s dwell + 1 s travel at 50 Hz): 25,000 points
    let spec = SimSpec::paper(&m, m.nominal(), 10_420, 2_080, 1);
    let s = simulate::simulate(&m, &spec);
    let t = tracker_writer::TrackerLogSpec::default();
    let (files, _) = tracker_writer::render(&m, &s, &t, 1);
    let samples = files[0].1.iter().filter(|&&b| b == b'\n').count() - 1;
    assert!(samples >= 5_000_000, "{samples} samples");
    let opts = TrackerOptions { clock_offset_s: t.clock_offset_s, ..Default::default() };
    let mut g = c.benchmark_group("tracker");
    g.sample_size(10);
    g.bench_function("dwell_windows_5m_samples", |b| {
        b.iter(|| tracker_log::convert(&files[0].1[..], &files[1].1, &m, &opts).unwrap().points.len())
    });
    g.bench_function("ingest_5m_samples", |b| {
        b.iter(|| {
            let conv = tracker_log::convert(&files[0].1[..], &files[1].1, &m, &opts).unwrap();
            let io = IngestOptions { tracker: opts, ..Default::default() };
            session::ingest_parsed(vec![("windows".into(), conv.export)], Ok(conv.log), "axes", &m, &io)
                .unwrap()
                .poses
                .len()
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
