//! Issue 28's speed targets on the committed demo session (100 identify poses, a
//! tracker described in `dataset.toml`, a temperature away from 20 °C): the budget
//! and the TCP map (1000 points) after a fit, under 1 s; Monte Carlo of 10,000 draws
//! (each the identification solved again, and the map), under 60 s on two cores.
//! `cargo bench --bench uncertainty`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use meta::dataset::Dataset;
use meta::fit::{self, Request};
use meta::ingest::options::IngestLayer;
use meta::progress::Silent;
use std::path::Path;

const TRACKER: &str = "[tracker]\nmpe = { distance_um = 15, distance_um_per_m = 6, transverse_um = 15, transverse_um_per_m = 6 }\nposition_mm = [1500, -800, 200]\nsmr_centring_um = 2.5\n[uncertainty]\ntemperature_c = 23.5\n";

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw");
    std::fs::create_dir_all(&raw).unwrap();
    for f in ["axes.csv", "points.txt"] {
        std::fs::copy(Path::new("data/raw/demo").join(f), raw.join(f)).unwrap();
    }
    std::fs::write(raw.join("dataset.toml"), TRACKER).unwrap();
    let out = dir.path().join("demo");
    let machine = meta::machine::builtin::resolve("compound5", Path::new(".")).unwrap();
    let opts = meta::ingest::resolve_options(&raw, &IngestLayer::default(), &IngestLayer::default()).unwrap();
    meta::ingest::ingest_folder(&raw, &out, &machine, &opts, &Silent).unwrap();
    let ds = Dataset::new(&out);
    let machine = ds.machine(None).unwrap();
    let frame = ds.frame().unwrap();
    let mut poses = fit::stage::load_poses(&ds, &machine).unwrap();
    let request = Request { folds: 0, bootstrap: 0, ..Default::default() };
    let cal = fit::calibrate::calibrate(&machine, &frame, &mut poses, &request, &Silent).unwrap();
    let report = &cal.report;
    let mut g = c.benchmark_group("uncertainty");
    g.sample_size(10);
    g.bench_function("budget_and_map_100_poses", |b| {
        b.iter(|| fit::assess::assess(&machine, &frame, &poses, report, &cal.settings, None).unwrap().map.len())
    });
    let a = fit::assess::assess(&machine, &frame, &poses, report, &cal.settings, None).unwrap();
    let obs: Vec<_> = fit::assess::used_poses(&poses, report).iter().map(|p| p.obs.clone()).collect();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        g.bench_function(BenchmarkId::new("monte_carlo_10000_draws", format!("{threads}_threads")), |b| {
            b.iter(|| {
                pool.install(|| {
                    let checked = fit::monte_carlo::Checked {
                        machine: &machine,
                        frame: &frame,
                        obs: &obs,
                        report,
                        settings: &cal.settings,
                    };
                    fit::monte_carlo::monte_carlo(&checked, &a, 10_000, 1, &Silent).converged
                })
            })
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
