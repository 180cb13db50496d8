//! Runs one identification of 100 poses many times, for a profiler:
//! `valgrind --tool=callgrind target/release/examples/profile_identify`.
use meta::identify::{self, FitOptions, Problem};
use meta::machine::Machine;
use meta::simulate::{TruthFile, model_frame_observations, random_joints};
use std::path::Path;

fn main() {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let t = TruthFile::load(Path::new("pipelines/table3-truth.toml")).unwrap();
    let truth = m.values_from(&t.parameters).unwrap();
    let strokes: Vec<(f64, f64)> = m.joints.iter().map(|j| j.measure).collect();
    let qs = random_joints(&strokes, 100, &mut meta::rng::stream(1, 0));
    let obs = model_frame_observations(&m, &truth, &qs, Some(&m.sigma), &mut meta::rng::stream(1, 1));
    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let mut it = 0;
    for _ in 0..n {
        it += identify::solve(&problem, &m.nominal(), &FitOptions::default()).iterations;
    }
    println!("{it}");
}
