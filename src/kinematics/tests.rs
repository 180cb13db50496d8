use super::*;
use crate::machine::{Machine, Unit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

/// Eq. (6) of the paper: the closed form at nominal angles.
fn closed_form(l: [f64; 4], q: &[f64]) -> Pose {
    let [l1, l2, l3, l4] = l;
    let (y, x, z, a, b) = (q[0], q[1], q[2], q[3] * DEG, q[4] * DEG);
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    [
        x - l3 + l3 * cb - l4 * sb,
        y + l2 - l1 * sa - l2 * ca + l3 * sa * sb + l4 * sa * cb,
        z - l1 + l4 + l1 * ca - l2 * sa - l3 * ca * sb - l4 * ca * cb,
        sb,
        -sa * cb,
        ca * cb,
    ]
}

fn random_q(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<f64> {
    m.joints.iter().map(|j| rng.random_range(j.range.0..=j.range.1)).collect()
}

#[test]
fn chain_matches_closed_form_over_full_strokes() {
    let m = compound5();
    let p = m.nominal();
    let l = ["L1", "L2", "L3", "L4"].map(|n| p[m.param_index(n).unwrap()]);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..1000 {
        let q = random_q(&m, &mut rng);
        let got = pose(&m, &p, &q);
        let want = closed_form(l, &q);
        for r in 0..3 {
            assert!((got[r] - want[r]).abs() < 1e-9, "position {r} at {q:?}: {} vs {}", got[r], want[r]);
        }
        for r in 3..6 {
            assert!((got[r] - want[r]).abs() < 1e-12, "axis {r} at {q:?}");
        }
    }
}

#[test]
fn closed_form_holds_for_other_link_lengths() {
    // Eq. (6) holds for any L1..L4 at nominal angles: a check that each L is one parameter.
    let m = compound5();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..100 {
        let mut p = m.nominal();
        let mut l = [0.0; 4];
        for (i, n) in ["L1", "L2", "L3", "L4"].iter().enumerate() {
            l[i] = rng.random_range(-500.0..500.0);
            p[m.param_index(n).unwrap()] = l[i];
        }
        let q = random_q(&m, &mut rng);
        let got = pose(&m, &p, &q);
        let want = closed_form(l, &q);
        for r in 0..6 {
            assert!((got[r] - want[r]).abs() < 1e-9);
        }
    }
}

#[test]
fn zero_pose_is_identity_tcp_frame() {
    let m = compound5();
    let t = transform(&m, &m.nominal(), &[0.0; 5]);
    let err = (t - Matrix4::identity()).abs().max();
    assert!(err < 1e-12, "T07 at the zero pose differs from identity by {err}\n{t}");
}

#[test]
fn plus_ninety_alpha2_breaks_the_identity_frame() {
    // The printed Table 1 value: this is why the file says -90.
    let m = compound5();
    let mut p = m.nominal();
    p[m.param_index("alpha2").unwrap()] = 90.0;
    let t = transform(&m, &p, &[0.0; 5]);
    assert!((t - Matrix4::identity()).abs().max() > 0.5);
}

fn numeric_jacobian(m: &Machine, p: &[f64], q: &[f64], free: &[usize]) -> Vec<f64> {
    let k = free.len();
    let mut out = vec![0.0; 6 * k];
    for (c, &pi) in free.iter().enumerate() {
        let h = 1e-6 * (1.0 + p[pi].abs());
        let mut pp = p.to_vec();
        pp[pi] += h;
        let fp = pose(m, &pp, q);
        pp[pi] -= 2.0 * h;
        let fm = pose(m, &pp, q);
        for r in 0..6 {
            out[r * k + c] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    out
}

#[test]
fn jacobian_matches_central_differences() {
    let m = compound5();
    let all: Vec<usize> = (0..m.params.len()).collect(); // including a1, a2, a3, d4
    let cols = Columns::new(&m, &all);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut jac = vec![0.0; 6 * all.len()];
    for _ in 0..200 {
        let mut p = m.nominal();
        for (i, v) in p.iter_mut().enumerate() {
            *v += match m.params[i].unit {
                Unit::Deg => rng.random_range(-3.0..3.0),
                Unit::Mm => rng.random_range(-20.0..20.0),
            };
        }
        let q = random_q(&m, &mut rng);
        let f = pose_and_jacobian(&m, &p, &q, &cols, &mut jac);
        assert_eq!(f, pose(&m, &p, &q));
        let num = numeric_jacobian(&m, &p, &q, &all);
        for (i, (a, n)) in jac.iter().zip(num.iter()).enumerate() {
            assert!((a - n).abs() < 1e-6 * (1.0 + n.abs()), "entry {i}: analytic {a} numeric {n}");
        }
    }
}

#[test]
fn jacobian_of_a_subset_is_the_matching_columns() {
    let m = compound5();
    let all: Vec<usize> = (0..m.params.len()).collect();
    let free = m.identified();
    let q = [-100.0, -200.0, -50.0, 3.0, -4.0];
    let p = m.nominal();
    let mut full = vec![0.0; 6 * all.len()];
    let mut sub = vec![0.0; 6 * free.len()];
    pose_and_jacobian(&m, &p, &q, &Columns::new(&m, &all), &mut full);
    pose_and_jacobian(&m, &p, &q, &Columns::new(&m, &free), &mut sub);
    for r in 0..6 {
        for (c, &pi) in free.iter().enumerate() {
            assert_eq!(sub[r * free.len() + c], full[r * all.len() + pi]);
        }
    }
}

#[test]
fn hm_link_matches_its_definition() {
    // Trans(z,d) Rot(x,alpha) Rot(y,beta) built from elementary rotations
    let (d, a, b): (f64, f64, f64) = (12.5, 0.3, -0.7);
    let rx =
        Matrix4::new(1.0, 0.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 0.0, 1.0);
    let ry =
        Matrix4::new(b.cos(), 0.0, b.sin(), 0.0, 0.0, 1.0, 0.0, 0.0, -b.sin(), 0.0, b.cos(), 0.0, 0.0, 0.0, 0.0, 1.0);
    let mut tz = Matrix4::identity();
    tz[(2, 3)] = d;
    assert!((hm(d, a, b) - tz * rx * ry).abs().max() < 1e-15);
}

#[test]
fn in_place_link_frames_match_the_link_matrices() {
    // the chain applies links to a frame in place; dh() and hm() are the textbook forms
    let start = Frame {
        x: Vector3::new(0.0, 1.0, 0.0),
        y: Vector3::new(0.0, 0.0, 1.0),
        z: Vector3::new(1.0, 0.0, 0.0),
        o: Vector3::new(1.0, -2.0, 3.0),
    };
    let (t, d, a, al): (f64, f64, f64, f64) = (0.4, 12.0, -7.5, -1.1);
    let mut f = start;
    f.apply_dh(t.sin_cos(), d, a, al.sin_cos());
    assert!((f.matrix() - start.matrix() * dh(t, d, a, al)).abs().max() < 1e-12);
    let mut f = start;
    f.apply_hm(d, t.sin_cos(), al.sin_cos());
    assert!((f.matrix() - start.matrix() * hm(d, t, al)).abs().max() < 1e-12);
    // modified D-H and the 6-DoF frame, against products of elementary transforms
    let mut f = start;
    f.apply_mdh(al.sin_cos(), a, t.sin_cos(), d);
    let mdh = rot(0, al) * trans([a, 0.0, 0.0]) * rot(2, t) * trans([0.0, 0.0, d]);
    assert!((f.matrix() - start.matrix() * mdh).abs().max() < 1e-12);
    let (rx, ry, rz) = (0.3f64, -0.8f64, 2.1f64);
    let mut f = start;
    f.apply_frame([d, a, -3.0], rx.sin_cos(), ry.sin_cos(), rz.sin_cos());
    let frame = trans([d, a, -3.0]) * rot(0, rx) * rot(1, ry) * rot(2, rz);
    assert!((f.matrix() - start.matrix() * frame).abs().max() < 1e-12);
}

/// An elementary rotation about axis 0 (x), 1 (y) or 2 (z), as a 4x4 matrix.
fn rot(axis: usize, angle: f64) -> Matrix4<f64> {
    let axis = [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()][axis];
    nalgebra::Rotation3::from_axis_angle(&axis, angle).to_homogeneous()
}

fn trans(t: [f64; 3]) -> Matrix4<f64> {
    Matrix4::new_translation(&Vector3::new(t[0], t[1], t[2]))
}

/// A random serial chain as a machine file: 2-8 joints, prismatic or revolute, each
/// driving one field of its own D-H, H-M, modified D-H or frame link, every field its
/// own parameter, some fixed links between them; or of a `urdf` link, its motion `q`.
fn random_chain_toml(spec: &[(bool, u8, u8, bool)], values: &[f64]) -> String {
    let mut s = String::from("[machine]\nname = \"random\"\n");
    let mut params = String::new();
    let mut links = String::new();
    let mut v = values.iter().copied().cycle();
    let mut next = |unit: &str| {
        let x = v.next().unwrap_or(0.3);
        if unit == "deg" { x * 170.0 } else { x * 400.0 }
    };
    for (k, &(prismatic, kind, field, fixed_after)) in spec.iter().enumerate() {
        s += &format!(
            "[[joint]]\nname = \"q{k}\"\nkind = \"{}\"\nrange = [-100.0, 100.0]\n",
            if prismatic { "prismatic" } else { "revolute" }
        );
        // (field, unit) of the link; the joint drives one field of its unit
        let want = if prismatic { "mm" } else { "deg" };
        let urdf_fields: &[(&str, &str)] =
            &[("x", "mm"), ("y", "mm"), ("z", "mm"), ("roll", "deg"), ("pitch", "deg"), ("yaw", "deg"), ("q", want)];
        let (type_name, fields): (&str, &[(&str, &str)]) = match kind % 5 {
            0 => ("dh", &[("theta", "deg"), ("d", "mm"), ("a", "mm"), ("alpha", "deg")]),
            1 => ("hm", &[("d", "mm"), ("alpha", "deg"), ("beta", "deg")]),
            2 => ("mdh", &[("alpha", "deg"), ("a", "mm"), ("theta", "deg"), ("d", "mm")]),
            3 => ("frame", &[("x", "mm"), ("y", "mm"), ("z", "mm"), ("rx", "deg"), ("ry", "deg"), ("rz", "deg")]),
            _ => ("urdf", urdf_fields),
        };
        let candidates: Vec<&str> = fields.iter().filter(|f| f.1 == want).map(|f| f.0).collect();
        let driven = if type_name == "urdf" { "q" } else { candidates[field as usize % candidates.len()] };
        links += &format!("[[link]]\nname = \"l{k}\"\ntype = \"{type_name}\"\n");
        if type_name == "urdf" {
            // a slanted axis of any length (the reader makes it a unit vector)
            let (a, b, c) = (next("mm"), next("mm"), next("mm"));
            links += &format!(
                "motion = \"{}\"\naxis = [{}, {}, {}]\n",
                if prismatic { "prismatic" } else { "revolute" },
                a,
                b,
                c + 1.0
            );
        }
        for (f, unit) in fields {
            let p = format!("{f}_{k}");
            params += &format!(
                "[[parameter]]\nname = \"{p}\"\nunit = \"{unit}\"\nnominal = {}\nidentify = true\n",
                next(unit)
            );
            // the driven field also carries a parameter times a function of the joint
            // and a function of the joint alone (compliance-like terms)
            let joint = if *f == driven {
                params += &format!(
                    "[[parameter]]\nname = \"c{k}\"\nunit = \"{unit}\"\nnominal = {}\nidentify = true\n",
                    0.01 * next(unit)
                );
                format!(" + q{k} + c{k} * cos(q{k} + 10) + 0.001 * q{k} * sin(q{k})")
            } else {
                String::new()
            };
            links += &format!("{f} = \"{p}{joint}\"\n");
        }
        if fixed_after {
            for (f, unit) in [("theta", "deg"), ("d", "mm"), ("a", "mm"), ("alpha", "deg")] {
                let p = format!("{f}_f{k}");
                params += &format!(
                    "[[parameter]]\nname = \"{p}\"\nunit = \"{unit}\"\nnominal = {}\nidentify = true\n",
                    next(unit)
                );
            }
            links += &format!(
                "[[link]]\nname = \"f{k}\"\ntype = \"dh\"\ntheta = \"theta_f{k}\"\nd = \"d_f{k}\"\na = \"a_f{k}\"\nalpha = \"alpha_f{k}\"\n"
            );
        }
    }
    s + &params + &links
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 200, ..Default::default() })]

    /// The "a new machine is a new file" promise: for any chain, the analytic
    /// Jacobian is the derivative of the pose (central differences).
    #[test]
    fn analytic_jacobian_matches_central_differences_on_random_chains(
        spec in proptest::collection::vec((proptest::bool::ANY, 0u8..5, 0u8..4, proptest::bool::ANY), 2..=8),
        values in proptest::collection::vec(-1.0f64..1.0, 8..40),
        q in proptest::collection::vec(-90.0f64..90.0, 8),
    ) {
        let text = random_chain_toml(&spec, &values);
        let m = Machine::from_toml(&text, Path::new("random.toml")).expect("a valid random chain");
        let p = m.nominal();
        let q = &q[..m.joints.len()];
        let free: Vec<usize> = (0..m.params.len()).collect();
        let cols = Columns::new(&m, &free);
        let n = free.len();
        let mut jac = vec![0.0; 6 * n];
        let f0 = pose_and_jacobian(&m, &p, q, &cols, &mut jac);
        let at = pose(&m, &p, q);
        for r in 0..6 {
            proptest::prop_assert!((f0[r] - at[r]).abs() < 1e-9, "the pose with the Jacobian is the pose");
        }
        for c in 0..n {
            let h = 1e-5;
            let mut pp = p.clone();
            pp[c] += h;
            let up = pose(&m, &pp, q);
            pp[c] -= 2.0 * h;
            let down = pose(&m, &pp, q);
            for r in 0..6 {
                let numeric = (up[r] - down[r]) / (2.0 * h);
                let analytic = jac[r * n + c];
                let scale = if m.params[c].unit == Unit::Deg { 1.0 } else { 0.01 };
                proptest::prop_assert!(
                    (numeric - analytic).abs() <= 1e-5 * (1.0 + analytic.abs()) + 1e-7 / scale,
                    "{} row {r}: analytic {analytic} numeric {numeric}\n{text}", m.params[c].name
                );
            }
        }
    }
}
