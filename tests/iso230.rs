//! The ISO 230-1 errors of a machine tool, derived through its axis lines
//! (src/export/iso230.rs), against closed forms and against the chain itself:
//! - a Cartesian machine with known squareness, scale and yaw (tests/machines/
//!   cartesian3.toml) gives exactly those errors, and no others;
//! - the paper's five-axis machine with every parameter off nominal is rebuilt from
//!   its location errors alone (a rigid model has no component errors) to 1e-9 mm
//!   over its strokes;
//! - a robot, whose joints are not along the frame's axes, is refused with the reason.

use meta::export::iso230;
use meta::kinematics::Chain;
use meta::machine::{Machine, Unit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

fn machine(path: &str) -> Machine {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path);
    Machine::from_toml(&std::fs::read_to_string(&path).unwrap(), &path).unwrap()
}

fn grid(m: &Machine, n: usize) -> Vec<Vec<f64>> {
    m.joints.iter().map(|j| j.spaced(n)).collect()
}

fn set(m: &Machine, values: &[(&str, f64)]) -> Vec<f64> {
    let mut p = m.nominal();
    for (name, v) in values {
        p[m.param_index(name).unwrap()] = *v;
    }
    p
}

#[test]
fn cartesian_errors_are_the_closed_forms() {
    let m = machine("tests/machines/cartesian3.toml");
    let (g, b, sx, ex) = (0.01_f64, -0.02_f64, 5e-5, 0.003_f64);
    let p = set(&m, &[("g", g), ("b", b), ("sx", sx), ("ex", ex)]);
    let e = iso230::errors(&m, &m.nominal(), &p, &grid(&m, 81)).unwrap();
    let letters: String = e.axes.iter().map(|a| a.letter).collect();
    assert_eq!(letters, "XYZ");
    assert!((e.location("EC0Y") - g.to_radians()).abs() < 1e-12, "EC0Y {}", e.location("EC0Y"));
    assert!((e.location("EB0Z") - b.to_radians()).abs() < 1e-12, "EB0Z {}", e.location("EB0Z"));
    for name in ["EB0X", "EC0X", "EA0Y", "EA0Z"] {
        assert!(e.location(name).abs() < 1e-12, "{name} = {}", e.location(name));
    }
    // X: the scale, and the yaw seen 100 mm beside the carriage as a positioning error
    let x = e.table(0).unwrap();
    for (i, &pos) in x.positions.iter().enumerate() {
        let yaw = ex.to_radians() * (0.5 * pos).to_radians().sin();
        assert!((x.values[5][i] - yaw).abs() < 1e-12, "ECX({pos})");
        let exx = sx * pos - 100.0 * yaw.sin();
        assert!((x.values[0][i] - exx).abs() < 1e-9, "EXX({pos}) = {} not {exx}", x.values[0][i]);
        let eyx = 100.0 * (yaw.cos() - 1.0);
        assert!((x.values[1][i] - eyx).abs() < 1e-9, "EYX({pos}) = {} not {eyx}", x.values[1][i]);
        for k in [2, 3, 4] {
            assert!(x.values[k][i].abs() < 1e-12, "{}({pos}) = {}", x.name(k), x.values[k][i]);
        }
    }
    for t in &e.components[1..] {
        assert!(t.values.iter().flatten().all(|v| v.abs() < 1e-9), "{} has component errors", t.axis.name);
    }
    assert!(e.cross_axis_mm < 1e-9, "cross-axis {}", e.cross_axis_mm);
}

#[test]
fn five_axis_machine_is_rebuilt_from_its_location_errors() {
    let m = machine("pipelines/machines/compound5.toml");
    let mut rng = ChaCha8Rng::seed_from_u64(230);
    for _ in 0..5 {
        let p: Vec<f64> = m
            .params
            .iter()
            .map(|q| q.nominal + rng.random_range(-1.0..1.0) * if q.unit == Unit::Deg { 0.05 } else { 0.5 })
            .collect();
        let e = iso230::errors(&m, &m.nominal(), &p, &grid(&m, 5)).unwrap();
        assert_eq!(e.axes.iter().map(|a| a.letter).collect::<String>(), "YXZAB");
        let most = e.components.iter().flat_map(|t| t.values.iter().flatten()).fold(0.0_f64, |a, v| a.max(v.abs()));
        assert!(most < 1e-9, "a rigid model has component errors up to {most}");
        let chain = Chain::new(&m, &p);
        for _ in 0..200 {
            let q: Vec<f64> = m.joints.iter().map(|j| rng.random_range(j.range.0..j.range.1)).collect();
            let fk = chain.pose(&q);
            let rebuilt = e.tool_at(&q);
            let d = ((fk[0] - rebuilt[0]).powi(2) + (fk[1] - rebuilt[1]).powi(2) + (fk[2] - rebuilt[2]).powi(2)).sqrt();
            assert!(d < 1e-9, "{d} mm at {q:?}");
        }
    }
}

#[test]
fn cartesian_machine_is_rebuilt_within_the_tables_interpolation() {
    let m = machine("tests/machines/cartesian3.toml");
    let p = set(&m, &[("g", 0.01), ("b", -0.02), ("sx", 5e-5), ("ex", 0.003)]);
    let e = iso230::errors(&m, &m.nominal(), &p, &grid(&m, 801)).unwrap();
    let chain = Chain::new(&m, &p);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let q: Vec<f64> = m.joints.iter().map(|j| rng.random_range(j.range.0..j.range.1)).collect();
        let fk = chain.pose(&q);
        let r = e.tool_at(&q);
        // 1 mm steps of a 720 mm sine of 0.0052 mm amplitude: interpolation < 1e-7 mm
        let d = ((fk[0] - r[0]).powi(2) + (fk[1] - r[1]).powi(2) + (fk[2] - r[2]).powi(2)).sqrt();
        assert!(d < 1e-6, "{d} mm at {q:?}");
    }
}

#[test]
fn a_robot_is_refused_with_the_reason() {
    let m = machine("pipelines/machines/ur10.toml");
    let err = iso230::errors(&m, &m.nominal(), &m.nominal(), &grid(&m, 3)).unwrap_err();
    assert!(err.contains("ISO 230-1") && err.contains("urdf"), "{err}");
}
