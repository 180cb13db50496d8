//! One identification of 100 poses, 16 parameters, from nominal (issue 2's target:
//! under 1 ms on one core), and the model evaluation it is made of.

use criterion::{Criterion, criterion_group, criterion_main};
use meta::identify::{self, FitOptions, Problem};
use meta::kinematics::{self, Columns};
use meta::machine::Machine;
use meta::simulate::{TruthFile, model_frame_observations, random_joints};
use std::hint::black_box;
use std::path::Path;

fn setup() -> (Machine, Vec<f64>) {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let t = TruthFile::load(Path::new("pipelines/table3-truth.toml")).unwrap();
    let truth = m.values_from(&t.parameters).unwrap();
    (m, truth)
}

fn bench(c: &mut Criterion) {
    let (m, truth) = setup();
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs = random_joints(&strokes, 100, &mut meta::rng::stream(1, 0));
    let obs = model_frame_observations(&m, &truth, &qs, Some(&m.sigma), &mut meta::rng::stream(1, 1));
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let opts = FitOptions::default();
    let fit = identify::identify(&problem, &m.nominal(), &opts).unwrap();
    eprintln!("identify: {} iterations, {} evaluations, {:?}", fit.iterations, fit.evaluations, fit.termination);

    c.bench_function("identify_100_poses_16_params", |b| {
        b.iter(|| identify::solve(black_box(&problem), black_box(&m.nominal()), &opts))
    });
    // the identification with the search for gross errors (a clean session: nothing
    // is rejected, the cost is the robust pre-fit and the diagnostics)
    let reject = identify::robust::RejectOptions::default();
    c.bench_function("identify_with_rejection_100_poses", |b| {
        b.iter(|| {
            identify::robust::identify(&m, black_box(&obs), &m.identified(), m.sigma, &m.nominal(), &opts, &reject)
                .unwrap()
                .rejected
                .len()
        })
    });
    // the same with three gross errors (0.5, 2, 10 mm in x): the robust pre-fit runs
    let mut bad = obs.clone();
    for (i, e) in [(9usize, 0.5), (39, 2.0), (76, 10.0)] {
        bad[i].y[0] += e;
    }
    c.bench_function("identify_with_rejection_100_poses_3_gross_errors", |b| {
        b.iter(|| {
            identify::robust::identify(&m, black_box(&bad), &m.identified(), m.sigma, &m.nominal(), &opts, &reject)
                .unwrap()
                .rejected
                .len()
        })
    });
    // the real UR10 of Series B: 1002 poses (the identify share), 23 parameters,
    // positions only, from the nominal registered onto the poses (issue 15's target:
    // under 50 ms)
    let ur10 = Machine::load(Path::new("pipelines/machines/ur10.toml")).unwrap();
    let dir = Path::new("data/raw/ur10-ipa-b");
    #[derive(serde::Deserialize)]
    struct DatasetToml {
        table: meta::ingest::table_session::TableSpec,
    }
    let text = std::fs::read_to_string(dir.join("dataset.toml")).unwrap();
    let spec = toml::from_str::<DatasetToml>(&text.replace("frame = \"fit\"", "")).unwrap().table;
    let bytes = std::fs::read(dir.join(&spec.file)).unwrap();
    let ing = meta::ingest::table_session::ingest(&bytes, &spec.file, &spec, &ur10).unwrap();
    let obs: Vec<identify::Observation> = ing
        .poses
        .iter()
        .filter(|p| p.set == meta::dataset::Set::Identify)
        .map(|p| identify::Observation { q: p.q.clone(), y: p.y(), std: None, rot: None, axes: None, cov: None })
        .collect();
    let start = identify::registration::start(&ur10, &ur10.nominal(), &obs).unwrap().start;
    let free: Vec<usize> = ur10
        .identified()
        .into_iter()
        .filter(|&i| !["d5", "a5", "tool_rx", "tool_ry", "tool_rz"].contains(&ur10.params[i].name.as_str()))
        .collect();
    let sigma = identify::position_only(ur10.sigma);
    let problem10 = Problem::new(&ur10, &obs, free, sigma).unwrap();
    let fit10 = identify::solve(&problem10, &start, &opts);
    eprintln!("ur10: {} poses, {} iterations, {:?}", obs.len(), fit10.iterations, fit10.termination);
    c.bench_function("identify_ur10_series_b_1002_poses_23_params", |b| {
        b.iter(|| identify::solve(black_box(&problem10), black_box(&start), &opts))
    });
    c.bench_function("identifiability_100_poses", |b| {
        b.iter(|| identify::identifiability::analyse(black_box(&problem), &m.nominal(), &opts.identifiability))
    });
    let cols = Columns::new(&m, &m.identified());
    let mut jac = vec![0.0; 6 * 16];
    let chain = kinematics::Chain::new(&m, &truth);
    c.bench_function("pose_and_jacobian", |b| b.iter(|| chain.pose_and_jacobian(black_box(&qs[0]), &cols, &mut jac)));
    c.bench_function("pose", |b| b.iter(|| chain.pose(black_box(&qs[0]))));
    c.bench_function("chain_prepare", |b| b.iter(|| kinematics::Chain::new(&m, black_box(&truth))));
}

criterion_group! {
    name = benches;
    // no HTML plots: they need a system font, which meta does not rely on
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
