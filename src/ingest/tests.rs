//! Ingest against simulated sessions with known truth, and against broken input.

use super::axes::Set;
use super::frame::Construction;
use super::session::{IngestError, IngestOptions, Ingested, ingest};
use crate::identify::{self, FitOptions, Problem};
use crate::kinematics;
use crate::machine::Machine;
use crate::simulate::{self, Dialect, LengthUnit, LineEnding, NameFormat, Placement, Separator, SimSpec, sa_writer};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

fn table3(m: &Machine) -> Vec<f64> {
    let t = simulate::TruthFile::parse(include_str!("../../pipelines/table3-truth.toml"), Path::new("t")).unwrap();
    m.values_from(&t.parameters).unwrap()
}

fn spec(m: &Machine, truth: Vec<f64>, noise: f64) -> SimSpec {
    SimSpec {
        truth,
        placement: Placement { rotation_deg: [17.0, -31.0, 122.0], translation_mm: [2210.5, -845.25, 1333.0] },
        noise_mm: [noise; 3],
        retract_mm: 150.0,
        n_identify: 60,
        n_verify: 12,
        strokes: m.joints.iter().map(|j| j.measure).collect(),
        line_points: 10,
        seed: 9,
        given: Vec::new(),
        tests: Default::default(),
    }
}

fn exact() -> Dialect {
    Dialect { decimals: 12, ..Dialect::default() }
}

fn run(m: &Machine, files: Vec<(String, Vec<u8>)>, opts: &IngestOptions) -> Result<Ingested, IngestError> {
    let (sa, axes): (Vec<_>, Vec<_>) = files.into_iter().partition(|(n, _)| n != "axes.csv");
    ingest(&sa, ("axes.csv", &axes[0].1), m, opts)
}

fn ingest_sim(m: &Machine, sp: &SimSpec, d: &Dialect, opts: &IngestOptions) -> (simulate::Session, Ingested) {
    let s = simulate::simulate(m, sp);
    let ing = run(m, sa_writer::render(m, &s, d), opts).unwrap();
    (s, ing)
}

#[test]
fn nominal_machine_noise_free_gives_the_model_frame_poses() {
    let m = compound5();
    let sp = spec(&m, m.nominal(), 0.0);
    let (s, ing) = ingest_sim(&m, &sp, &exact(), &IngestOptions::default());
    assert!(ing.rejects.is_empty(), "{:?}", ing.rejects);
    assert_eq!(ing.poses.len(), s.poses.len());
    for (p, t) in ing.poses.iter().zip(&s.poses) {
        assert_eq!(p.pose, t.id);
        assert_eq!(p.q, t.q);
        for k in 0..3 {
            assert!((p.xyz[k] - t.pose[k]).abs() < 1e-6, "{} xyz {k}: {} vs {}", p.pose, p.xyz[k], t.pose[k]);
            assert!((p.ijk[k] - t.pose[3 + k]).abs() < 1e-9, "{} ijk {k}", p.pose);
        }
        assert_eq!(p.set, t.set);
    }
    assert!(ing.frame.squareness_deg.abs() < 1e-7);
}

/// With geometry errors the measured frame is the model frame moved by a small rigid
/// transform: origin at the true TCP at zero, y along the true Y motion, the X motion
/// fixing the plane. The ingested poses are the true ones after exactly that transform.
#[test]
fn with_geometry_errors_poses_match_after_the_frame_transform() {
    let m = compound5();
    let truth = table3(&m);
    let sp = spec(&m, truth.clone(), 0.0);
    let (s, ing) = ingest_sim(&m, &sp, &exact(), &IngestOptions::default());
    let dir = |j: usize| {
        let mut q = vec![0.0; 5];
        q[j] = 1.0;
        let a = kinematics::pose(&m, &truth, &q);
        q[j] = -1.0;
        let b = kinematics::pose(&m, &truth, &q);
        Vector3::new(a[0] - b[0], a[1] - b[1], a[2] - b[2]).normalize()
    };
    let ly = dir(m.joint_index("Y").unwrap());
    let lx = dir(m.joint_index("X").unwrap());
    let y = ly;
    let z = lx.cross(&ly).normalize();
    let x = y.cross(&z);
    let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    let o = kinematics::pose(&m, &truth, &[0.0; 5]);
    let o = Vector3::new(o[0], o[1], o[2]);
    assert!((r - Matrix3::identity()).abs().max() > 1e-5, "the transform should not be trivial");
    for (p, t) in ing.poses.iter().zip(&s.poses) {
        let want = r * (Vector3::new(t.pose[0], t.pose[1], t.pose[2]) - o);
        let axis = r * Vector3::new(t.pose[3], t.pose[4], t.pose[5]);
        for k in 0..3 {
            assert!((p.xyz[k] - want[k]).abs() < 1e-6, "{} xyz {k}", p.pose);
            assert!((p.ijk[k] - axis[k]).abs() < 1e-9, "{} ijk {k}", p.pose);
        }
    }
}

#[test]
fn every_dialect_gives_the_same_poses() {
    let m = compound5();
    let sp = spec(&m, table3(&m), 0.02);
    let (_, reference) = ingest_sim(&m, &sp, &Dialect::default(), &IngestOptions::default());
    let base = Dialect::default();
    let dialects = vec![
        Dialect { separator: Separator::Tab, ..base.clone() },
        Dialect { names: NameFormat::GroupPoint, ..base.clone() },
        Dialect { names: NameFormat::Point, ..base.clone() },
        Dialect { line_ending: LineEnding::Crlf, bom: true, ..base.clone() },
        Dialect { line_ending: LineEnding::Cr, ..base.clone() },
        Dialect { header: false, ..base.clone() },
        Dialect { split: true, ..base.clone() },
        Dialect { unit: LengthUnit::M, ..base.clone() },
        Dialect { unit: LengthUnit::Cm, ..base.clone() },
        Dialect { axes_angle_rad: true, axes_length: LengthUnit::M, ..base.clone() },
    ];
    // where a pose was read (file, line) differs with the dialect; what was read not
    let located = |p: &[super::session::PoseRow]| -> Vec<super::session::PoseRow> {
        p.iter().map(|r| super::session::PoseRow { source: "".into(), line: 0, ..r.clone() }).collect()
    };
    for d in dialects {
        let (_, ing) = ingest_sim(&m, &sp, &d, &IngestOptions::default());
        assert_eq!(located(&ing.poses), located(&reference.poses), "dialect {d:?}");
    }
    // inches and feet are not decimal: the written values round differently
    for unit in [LengthUnit::In, LengthUnit::Ft] {
        let d = Dialect { unit, decimals: 9, ..base.clone() };
        let (_, ing) = ingest_sim(&m, &sp, &d, &IngestOptions::default());
        for (a, b) in ing.poses.iter().zip(&reference.poses) {
            for k in 0..3 {
                assert!((a.xyz[k] - b.xyz[k]).abs() < 2e-6);
            }
        }
    }
}

/// 1.5 times Table 3's deviations: the X-Y squareness that the paper's frame cannot
/// represent (model.md).
fn squareness_truth(m: &Machine) -> Vec<f64> {
    let t = table3(m);
    m.nominal().iter().zip(&t).map(|(n, v)| n + 1.5 * (v - n)).collect()
}

fn verification_error_after_fit(construction: Construction) -> f64 {
    let m = compound5();
    let mut sp = spec(&m, squareness_truth(&m), 0.0);
    sp.n_identify = 100;
    sp.n_verify = 20;
    let opts = IngestOptions { construction, ..IngestOptions::default() };
    let (_, ing) = ingest_sim(&m, &sp, &exact(), &opts);
    assert!(ing.frame.squareness_deg.abs() > 0.005, "squareness {}", ing.frame.squareness_deg);
    let ident = super::observations(&ing.poses, Set::Identify);
    let verify = super::observations(&ing.poses, Set::Verify);
    let problem = Problem::new(&m, &ident, m.identified(), m.sigma).unwrap();
    let fit = identify::identify(&problem, &m.nominal(), &FitOptions::default()).unwrap();
    let r = identify::residuals(&m, &fit.params, &verify);
    r.iter().map(|e| identify::error_norms(e).0).sum::<f64>() / r.len() as f64
}

#[test]
fn first_joint_frame_leaves_no_systematic_error() {
    let e = verification_error_after_fit(Construction::FirstJoint);
    assert!(e < 0.001, "mean verification error {e} mm");
}

#[test]
fn paper_frame_leaves_a_systematic_error() {
    let e = verification_error_after_fit(Construction::Paper);
    assert!(e > 0.02, "mean verification error {e} mm: the paper's frame should not fit a non-square machine");
}

/// A fit that reached its minimum says so. Once in 100 sessions (isotropic noise,
/// sigmas to match, the tracker metres away at an arbitrary rotation) the solver used
/// to end in lambda runaway: the residuals are differences of coordinates of 1000 mm,
/// and every step after the minimum was rejected by rounding. Here 200 sessions with
/// random placements (any rotation, up to 10 m away) and noise of 0 to 0.1 mm, with the
/// right sigmas and with sigmas 3x off, all end converged.
#[test]
fn fits_at_their_minimum_end_converged_for_any_tracker_placement() {
    use rand::Rng;
    let m = compound5();
    let truth = table3(&m);
    let mut worst = Vec::new();
    for seed in 0..200u64 {
        let mut rng = crate::rng::stream(seed, 77);
        let placement = Placement {
            rotation_deg: [
                rng.random_range(-180.0..180.0),
                rng.random_range(-90.0..90.0),
                rng.random_range(-180.0..180.0),
            ],
            translation_mm: std::array::from_fn(|_| rng.random_range(-10_000.0..10_000.0) / 3f64.sqrt()),
        };
        let noise: f64 = if seed % 20 == 0 { 0.0 } else { rng.random_range(0.0..0.1) };
        let sp = SimSpec {
            placement,
            noise_mm: [noise; 3],
            n_identify: 100,
            n_verify: 0,
            seed,
            ..spec(&m, truth.clone(), noise)
        };
        let (_, ing) = ingest_sim(&m, &sp, &exact(), &IngestOptions::default());
        let obs = super::observations(&ing.poses, Set::Identify);
        let s = noise.max(1e-4);
        let matched = [s, s, s, s * 2f64.sqrt() / 150.0, s * 2f64.sqrt() / 150.0, s * 2f64.sqrt() / 150.0];
        for factor in [1.0, 3.0] {
            let sigma = matched.map(|v| v * factor);
            let p = Problem::new(&m, &obs, m.identified(), sigma).unwrap();
            let fit = identify::solve(&p, &m.nominal(), &FitOptions::default());
            if !fit.converged() {
                worst.push(format!("seed {seed}, noise {noise:.3}, sigmas x{factor}: {:?}", fit.termination));
            }
        }
    }
    assert!(worst.is_empty(), "{} of 400 fits did not end converged:\n{}", worst.len(), worst.join("\n"));
}

/// A point of a base-frame line far from the line of the others is rejected with its
/// reason and the frame is built without it; an origin off the lines is a warning
/// naming it; clean sessions have neither.
#[test]
fn line_outliers_are_rejected_and_an_origin_off_the_lines_is_named() {
    let m = compound5();
    let truth = table3(&m);
    let sp = SimSpec { noise_mm: [0.03, 0.07, 0.05], ..spec(&m, truth, 0.03) };
    let clean = |seed: u64| {
        let sp = SimSpec { seed, ..sp.clone() };
        ingest_sim(&m, &sp, &Dialect::default(), &IngestOptions::default()).1
    };
    for seed in 0..50u64 {
        let ing = clean(seed);
        assert!(ing.rejects.is_empty(), "seed {seed}: {:?}", ing.rejects);
        assert!(!ing.warnings.iter().any(|w| w.contains("origin")), "seed {seed}: {:?}", ing.warnings);
    }
    let reference = clean(3);
    let mut s = simulate::simulate(&m, &SimSpec { seed: 3, ..sp.clone() });
    let up = sp.placement.rotation() * Vector3::z();
    s.points.iter_mut().find(|p| p.id == "LX05").unwrap().tracker += up * 0.8;
    s.points.iter_mut().find(|p| p.id == "O").unwrap().tracker += up * 1.0;
    let ing = run(&m, sa_writer::render(&m, &s, &Dialect::default()), &IngestOptions::default()).unwrap();
    assert_eq!(ing.rejects.len(), 1, "{:?}", ing.rejects);
    assert_eq!(ing.rejects[0].name, "LX05");
    assert!(ing.rejects[0].reason.contains("from the fitted line of axis X"), "{}", ing.rejects[0].reason);
    assert!(ing.warnings.iter().any(|w| w.contains("the origin `O` is") && w.contains("axis")), "{:?}", ing.warnings);
    // the line without the outlier is the clean session's within its own uncertainty
    // (one point fewer, about 1e-4 rad), far from where the outlier pulls it
    let (a, b) = (Vector3::from(ing.frame.lines[1].direction), Vector3::from(reference.frame.lines[1].direction));
    assert!(a.angle(&b) < 1e-4, "X line direction moved {} rad", a.angle(&b));
}
