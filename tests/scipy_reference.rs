//! The identification agrees with an established solver on the same data:
//! scipy.optimize.least_squares (MINPACK LM) on poses made by
//! `tests/reference/make_scipy_reference.py`, with an independent numpy chain.

use meta::identify::{self, FitOptions, Observation, Problem};
use meta::machine::Machine;
use std::path::Path;

#[derive(serde::Deserialize)]
struct Reference {
    names: Vec<String>,
    identified: Vec<f64>,
    std: Vec<f64>,
    chi2: f64,
}

#[test]
fn identification_matches_scipy_least_squares() {
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml")).unwrap();
    let csv = std::fs::read_to_string("tests/reference/scipy_poses.csv").unwrap();
    let mut obs = Vec::new();
    let order = ["X", "Y", "Z", "A", "B"].map(|n| m.joint_index(n).unwrap());
    for line in csv.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
        let mut q = vec![0.0; 5];
        for (k, &j) in order.iter().enumerate() {
            q[j] = v[k];
        }
        obs.push(Observation {
            q,
            y: [v[5], v[6], v[7], v[8], v[9], v[10]],
            std: None,
            rot: None,
            axes: None,
            cov: None,
        });
    }
    assert_eq!(obs.len(), 100);
    let reference: Reference =
        serde_json::from_str(&std::fs::read_to_string("tests/reference/scipy_fit.json").unwrap()).unwrap();

    let problem = Problem::new(&m, &obs, m.identified(), m.sigma).unwrap();
    let fit = identify::identify(&problem, &m.nominal(), &FitOptions::default()).unwrap();
    assert!(fit.converged());
    assert_eq!(fit.names, reference.names);
    for c in 0..fit.names.len() {
        let diff = (fit.identified[c] - reference.identified[c]).abs();
        assert!(
            diff < 1e-3 * reference.std[c],
            "{}: meta {} scipy {} (diff {:.2e} std)",
            fit.names[c],
            fit.identified[c],
            reference.identified[c],
            diff / reference.std[c]
        );
        let std_rel = (fit.std[c] / reference.std[c] - 1.0).abs();
        assert!(std_rel < 1e-4, "{}: std {} vs {}", fit.names[c], fit.std[c], reference.std[c]);
    }
    assert!((fit.chi2 - reference.chi2).abs() < 1e-6 * reference.chi2);
}
