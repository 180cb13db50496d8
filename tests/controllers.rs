//! Each compensation file corrects what it should, checked by an independent model of
//! how the controller applies it. The true machine is the paper's five-axis machine
//! with its geometry off nominal and the errors a rigid model lacks (a scale and two
//! pitch errors, tests/machines/compound5-pitch.toml); the file is exported from the
//! true parameters (a perfect identification) and read back by the parsers here, as
//! the controller reads it:
//! - LinuxCNC (usrmotintf.cc, control.c): type 0 triplets become trims `nominal -
//!   actual`, interpolated in nominal, the end trims held, added to the joint command;
//! - SINUMERIK LEC: the table value, interpolated between MIN and MAX at STEP, is taken
//!   off the axis' setpoint (a positive value moves the axis negative);
//! - SINUMERIK CEC and Heidenhain .COM: each table's value at the input axis' position
//!   is taken off the output axis' setpoint (the sign these controls use is not public:
//!   the model assumes LEC's, as the files say);
//! - SINUMERIK swivel data: CYCLE800's chain of the two rotary axes' vectors and
//!   offsets;
//! - ISG VOLCOMP (our reading of the documentation): the tool's error predicted from
//!   the location and component errors on the controller's nominal lines, taken off
//!   the linear axes;
//! - ROS ur_calibration: the YAML's joint origins chained with each joint's turn.
//!
//! Commands are drawn between the table points (held out), and the remaining error is
//! compared with what the format can carry: the per-axis files remove each axis' own
//! error to the interpolation error of their step (computed here from the true error's
//! curvature), and leave exactly the rest; `meta compensate` on the same machine removes
//! everything. The figures go to stderr (`--nocapture`).

use meta::compensate::{self, Targets, ik::IkOptions};
use meta::export::render::render;
use meta::export::{Fitted, Format, GridRequest};
use meta::kinematics::Chain;
use meta::machine::{Machine, Unit};
use nalgebra::{Matrix4, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn machine(path: &str) -> Machine {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path);
    Machine::from_toml(&std::fs::read_to_string(&path).unwrap(), &path).unwrap()
}

/// The true parameters: geometry off nominal (`geometry`), scale and pitch errors
/// (`pitch`).
fn truth(m: &Machine, geometry: bool, pitch: bool) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(27);
    let mut p = m.nominal();
    for (i, q) in m.params.iter().enumerate() {
        let d = rng.random_range(-1.0..1.0) * if q.unit == Unit::Deg { 0.02 } else { 0.2 };
        if geometry && q.identify {
            p[i] += d;
        }
    }
    if pitch {
        for (name, v) in [("kY", 3e-5), ("pY", 0.01), ("pX", 0.008)] {
            p[m.param_index(name).unwrap()] = v;
        }
    }
    p
}

fn fitted(m: &Machine, p: &[f64]) -> Fitted {
    Fitted { machine: m.clone(), identified: p.to_vec(), nominal: m.nominal(), fit_blake3: "0".repeat(64) }
}

fn files(m: &Machine, p: &[f64], format: Format) -> BTreeMap<String, String> {
    let r = render(&fitted(m, p), format, &GridRequest::default(), "test", false).unwrap();
    r.files.into_iter().map(|(n, b)| (n, String::from_utf8(b).unwrap())).collect()
}

/// Linear interpolation, ends held.
fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[xs.len() - 1] {
        return ys[ys.len() - 1];
    }
    let i = xs.iter().position(|v| *v > x).unwrap();
    ys[i - 1] + (x - xs[i - 1]) / (xs[i] - xs[i - 1]) * (ys[i] - ys[i - 1])
}

/// Held-out commands: random, with the rotary axes at 0 when `rotary_home`.
fn commands(m: &Machine, n: usize, rotary_home: bool) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(2027);
    (0..n)
        .map(|_| {
            m.joints
                .iter()
                .map(|j| {
                    if rotary_home && j.kind == meta::machine::JointKind::Revolute {
                        0.0
                    } else {
                        rng.random_range(j.range.0..j.range.1)
                    }
                })
                .collect()
        })
        .collect()
}

fn position(c: &Chain, q: &[f64]) -> Vector3<f64> {
    let p = c.pose(q);
    Vector3::new(p[0], p[1], p[2])
}

/// The interpolation error bound of the tables' default steps (51 points over the
/// travel) for the true pitch terms: h^2/8 max|f''|.
fn interpolation_bound(m: &Machine) -> f64 {
    let h = |j: usize| (m.joints[j].range.1 - m.joints[j].range.0) / 50.0;
    let k = |deg_per_mm: f64| (deg_per_mm.to_radians()).powi(2);
    0.01 * k(0.3) * h(0) * h(0) / 8.0 + 0.008 * k(0.7) * h(1) * h(1) / 8.0
}

struct Figures {
    uncorrected: f64,
    meta: f64,
    file: f64,
    /// max |file residual - the part the format cannot carry|
    beside_expected: f64,
    /// max |uncorrected error - that part|: what the format can carry, uncorrected
    carried: f64,
}

/// Apply `setpoint` (the controller's change of the commands) on the true machine;
/// compare with `expected` (the error the format leaves).
fn run(
    m: &Machine,
    p: &[f64],
    cmds: &[Vec<f64>],
    setpoint: impl Fn(&[f64]) -> Vec<f64>,
    expected: impl Fn(&[f64]) -> Vector3<f64>,
) -> Figures {
    let nominal = m.nominal();
    let (nom, tru) = (Chain::new(m, &nominal), Chain::new(m, p));
    let meta_rows = compensate::compensate(m, &nominal, p, &Targets::Commands(cmds.to_vec()), &IkOptions::default());
    let mut f = Figures { uncorrected: 0.0, meta: 0.0, file: 0.0, beside_expected: 0.0, carried: 0.0 };
    for (q, row) in cmds.iter().zip(&meta_rows) {
        let target = position(&nom, q);
        f.uncorrected = f.uncorrected.max((position(&tru, q) - target).norm());
        f.carried = f.carried.max((position(&tru, q) - target - expected(q)).norm());
        f.meta = f.meta.max((position(&tru, &row.corrected) - target).norm());
        let residual = position(&tru, &setpoint(q)) - target;
        f.file = f.file.max(residual.norm());
        f.beside_expected = f.beside_expected.max((residual - expected(q)).norm());
    }
    f
}

fn report(name: &str, f: &Figures, bound: f64) {
    eprintln!(
        "{name}: max error uncorrected {:.5} mm, meta compensate {:.2e} mm, through the file {:.5} mm; \
         of what the format carries: {:.5} mm uncorrected, {:.2e} mm through the file (bound {bound:.2e})",
        f.uncorrected, f.meta, f.file, f.carried, f.beside_expected
    );
}

/// The true machine with every error, and the bound of what a table of the default
/// step leaves of its own errors (interpolation, and 2e-5 mm of second-order terms:
/// a pitch error times a squareness).
fn pitched() -> (Machine, f64, Vec<f64>) {
    let m = machine("tests/machines/compound5-pitch.toml");
    let bound = interpolation_bound(&m) + 2e-5;
    let p = truth(&m, true, true);
    (m, bound, p)
}

/// LinuxCNC's reading of a type-0 COMP_FILE: (nominal, forward trim).
fn linuxcnc_trims(text: &str) -> (Vec<f64>, Vec<f64>) {
    let mut n = Vec::new();
    let mut t = Vec::new();
    for line in text.lines() {
        let v: Vec<f64> = line.split_whitespace().filter_map(|w| w.parse().ok()).collect();
        assert_eq!(v.len(), 3, "LinuxCNC would stop reading at `{line}`");
        if let Some(last) = n.last() {
            assert!(v[0] > *last, "compensation values must increase");
        }
        n.push(v[0]);
        t.push(v[0] - v[1]);
    }
    assert!(n.len() <= 256);
    (n, t)
}

/// The true machine with its scale and pitch terms taken out: what per-axis
/// positioning tables leave.
fn without_pitch(m: &Machine, p: &[f64]) -> Vec<f64> {
    let mut g = p.to_vec();
    for name in ["kY", "pY", "pX"] {
        g[m.param_index(name).unwrap()] = 0.0;
    }
    g
}

#[test]
fn linuxcnc_tables_remove_each_joints_positioning_and_leave_the_rest() {
    let m = machine("tests/machines/compound5-pitch.toml");
    let bound = interpolation_bound(&m) + 2e-5;
    for geometry in [false, true] {
        let p = truth(&m, geometry, true);
        let f = files(&m, &p, Format::Linuxcnc);
        let trims: Vec<_> = m.joints.iter().map(|j| linuxcnc_trims(&f[&format!("{}.comp", j.name)])).collect();
        assert!(f["linuxcnc.ini"].contains("[JOINT_0]\n# axis Y") && f["linuxcnc.ini"].contains("COMP_FILE_TYPE = 0"));
        let geo = Chain::new(&m, &without_pitch(&m, &p));
        let nom = Chain::new(&m, &m.nominal());
        let cmds = commands(&m, 300, false);
        let fig = run(
            &m,
            &p,
            &cmds,
            |q| q.iter().zip(&trims).map(|(c, (n, t))| c + interp(n, t, *c)).collect(),
            |q| position(&geo, q) - position(&nom, q),
        );
        report(&format!("linuxcnc, geometry off nominal: {geometry}"), &fig, bound);
        assert!(fig.beside_expected < bound, "the file leaves more than the errors it cannot carry");
        assert!(fig.meta < 1e-6);
        if !geometry {
            assert!(fig.file < fig.uncorrected / 50.0, "positioning errors only: the file must remove them");
        }
    }
}

/// SINUMERIK's reading of `$NAME[..]=value` lines: key (inside the brackets) -> value.
fn siemens(text: &str, name: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|l| l.strip_prefix(&format!("${name}[")))
        .filter_map(|l| l.split_once("]="))
        .map(|(k, v)| (k.to_string(), v.trim().to_string()))
        .collect()
}

/// An equidistant table: its value at `x`, ends held.
struct Equidistant {
    values: Vec<f64>,
    min: f64,
    step: f64,
    max: f64,
}

impl Equidistant {
    fn at(&self, x: f64) -> f64 {
        let xs: Vec<f64> = (0..self.values.len()).map(|i| self.min + i as f64 * self.step).collect();
        assert!((xs[xs.len() - 1] - self.max).abs() < 1e-6, "MAX is not MIN + (points - 1) STEP");
        interp(&xs, &self.values, x)
    }
}

fn lec_tables(text: &str, m: &Machine) -> Vec<Equidistant> {
    let values = siemens(text, "AA_ENC_COMP");
    let get = |what: &str, axis: &str| -> f64 {
        siemens(text, &format!("AA_ENC_COMP_{what}"))[&format!("0,{axis}")].parse().unwrap()
    };
    m.joints
        .iter()
        .map(|j| {
            let mut v = Vec::new();
            while let Some(x) = values.get(&format!("0,{},{}", v.len(), j.name)) {
                v.push(x.parse::<f64>().unwrap());
            }
            Equidistant { values: v, min: get("MIN", &j.name), step: get("STEP", &j.name), max: get("MAX", &j.name) }
        })
        .collect()
}

#[test]
fn sinumerik_lec_removes_each_axis_positioning() {
    let (m, bound, p) = pitched();
    let f = files(&m, &p, Format::SinumerikLec);
    let text = &f[""];
    assert!(text.starts_with("%_N_AX_EEC_INI\n") && text.trim_end().ends_with("M17"));
    let lec = lec_tables(text, &m);
    assert!(lec.iter().all(|t| t.values.len() == 200), "the default is 200 points");
    let geo = Chain::new(&m, &without_pitch(&m, &p));
    let nom = Chain::new(&m, &m.nominal());
    let fig = run(
        &m,
        &p,
        &commands(&m, 300, false),
        |q| q.iter().zip(&lec).map(|(c, t)| c - t.at(*c)).collect(),
        |q| position(&geo, q) - position(&nom, q),
    );
    report("sinumerik-lec", &fig, bound);
    assert!(fig.beside_expected < bound);
    assert!(f["sign-test.mpf"].contains("G4 F3") && f["sign-test.mpf"].contains("SUPA"));
}

fn cec_tables(text: &str, m: &Machine) -> Vec<(usize, usize, Equidistant)> {
    let values = siemens(text, "AN_CEC");
    let axis = |what: &str, t: usize| -> usize {
        let name = siemens(text, &format!("AN_CEC_{what}"))[&t.to_string()].trim_matches(['(', ')']).to_string();
        m.joint_index(&name).unwrap()
    };
    let num =
        |what: &str, t: usize| -> f64 { siemens(text, &format!("AN_CEC_{what}"))[&t.to_string()].parse().unwrap() };
    let mut out = Vec::new();
    for t in 0.. {
        let mut v = Vec::new();
        while let Some(x) = values.get(&format!("{t},{}", v.len())) {
            v.push(x.parse::<f64>().unwrap());
        }
        if v.is_empty() {
            break;
        }
        assert_eq!(siemens(text, "AN_CEC_DIRECTION")[&t.to_string()], "0");
        out.push((
            axis("INPUT_AXIS", t),
            axis("OUTPUT_AXIS", t),
            Equidistant { values: v, min: num("MIN", t), step: num("STEP", t), max: num("MAX", t) },
        ));
    }
    out
}

/// What no table of the linear axes carries, with the rotary axes at home: the tool's
/// offset at home (a tool or work offset; every table is relative to home).
fn home_offset(m: &Machine, p: &[f64]) -> Vector3<f64> {
    let q = vec![0.0; m.joints.len()];
    position(&Chain::new(m, p), &q) - position(&Chain::new(m, &m.nominal()), &q)
}

#[test]
fn sinumerik_lec_and_cec_together_remove_the_linear_axes_errors() {
    let (m, bound, p) = pitched();
    let lec = lec_tables(&files(&m, &p, Format::SinumerikLec)[""], &m);
    let cec_files = files(&m, &p, Format::SinumerikCec);
    assert!(cec_files[""].contains("NOT PUBLIC"));
    let cec = cec_tables(&cec_files[""], &m);
    assert_eq!(cec.len(), 6, "every ordered pair of the three linear axes");
    let offset = home_offset(&m, &p);
    let fig = run(
        &m,
        &p,
        &commands(&m, 300, true),
        |q| {
            let mut s: Vec<f64> = q.iter().zip(&lec).map(|(c, t)| c - t.at(*c)).collect();
            for (input, output, t) in &cec {
                s[*output] -= t.at(q[*input]);
            }
            s
        },
        |_| offset,
    );
    report("sinumerik-lec + sinumerik-cec, rotary axes at home", &fig, bound);
    assert!(fig.beside_expected < bound);
    assert!(fig.beside_expected < (fig.uncorrected - offset.norm()) / 20.0);
}

#[test]
fn heidenhain_tables_remove_the_linear_axes_errors() {
    let (m, bound, p) = pitched();
    let f = files(&m, &p, Format::Heidenhain);
    // the .CMA names each input axis' table; each table's columns are the axes it moves
    let cma: Vec<&str> = f["COMP.CMA"].lines().collect();
    assert!(cma[0] == "BEGIN COMP.CMA MM" && cma[cma.len() - 1] == "[END]");
    let heads: Vec<&str> = cma[1].split_whitespace().collect();
    let row: Vec<&str> = cma[2].split_whitespace().collect();
    assert_eq!(row[1], "*");
    let mut tables = Vec::new();
    for (axis, com) in heads[2..].iter().zip(&row[2..]) {
        let text = &f[*com];
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], format!("BEGIN {com} MM"));
        assert_eq!(lines[lines.len() - 1], "[END]");
        // fixed width: a column starts where its name starts
        let header = lines[1];
        let cols: Vec<(usize, &str)> =
            header.match_indices(|c: char| !c.is_whitespace()).fold(Vec::new(), |mut acc, (i, _)| {
                if i == 0 || header.as_bytes()[i - 1] == b' ' {
                    acc.push((i, header[i..].split_whitespace().next().unwrap()));
                }
                acc
            });
        let field = |line: &str, k: usize| -> f64 {
            let end = cols.get(k + 1).map_or(line.len(), |c| c.0.min(line.len()));
            line[cols[k].0..end].trim().parse().unwrap()
        };
        let rows = &lines[2..lines.len() - 1];
        let pos: Vec<f64> = rows.iter().map(|l| field(l, 1)).collect();
        for (k, col) in cols.iter().enumerate().skip(2) {
            let out = m.joint_index(col.1).unwrap();
            let vals: Vec<f64> = rows.iter().map(|l| field(l, k)).collect();
            tables.push((m.joint_index(axis).unwrap(), out, pos.clone(), vals));
        }
    }
    let offset = home_offset(&m, &p);
    // 5 decimals in the file: 5e-6 mm of rounding per table, 3 tables on an axis
    let fig = run(
        &m,
        &p,
        &commands(&m, 300, true),
        |q| {
            let mut s = q.to_vec();
            for (input, output, x, v) in &tables {
                s[*output] -= interp(x, v, q[*input]);
            }
            s
        },
        |_| offset,
    );
    report("heidenhain, rotary axes at home", &fig, bound + 3e-5);
    assert!(fig.beside_expected < bound + 3e-5);
    assert!(f["SIGNTEST.H"].contains("M91") && f["SIGNTEST.H"].contains("CYCL DEF 9.1 DWELL 3"));
}

#[test]
fn swivel_data_chain_the_rotary_axes_as_calibrated() {
    let m = machine("tests/machines/compound5-pitch.toml");
    let p = truth(&m, true, false);
    let text = &files(&m, &p, Format::SinumerikCarr)[""];
    let carr: BTreeMap<usize, f64> = text
        .lines()
        .filter_map(|l| l.strip_prefix("$TC_CARR"))
        .filter_map(|l| l.split_once("[1]="))
        .filter_map(|(k, v)| Some((k.parse().ok()?, v.parse().ok()?)))
        .collect();
    let vec3 = |first: usize| Vector3::new(carr[&first], carr[&(first + 1)], carr[&(first + 2)]);
    let (i1, i2, i3, v1, v2) = (vec3(1), vec3(4), vec3(15), vec3(7), vec3(10));
    assert!((i1 + i2 + i3).norm() < 1e-6, "the offsets close the chain");
    let tru = Chain::new(&m, &p);
    let home = position(&tru, &[0.0; 5]);
    let mut rng = ChaCha8Rng::seed_from_u64(800);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let (a, b) = (rng.random_range(-14.0..14.0_f64), rng.random_range(-14.0..14.0_f64));
        let r = |v: &Vector3<f64>, deg: f64| {
            Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*v), deg.to_radians())
        };
        let moved = r(&v1, a) * (i1 + r(&v2, b) * i2) - (i1 + i2);
        let direct = position(&tru, &[0.0, 0.0, 0.0, a, b]) - home;
        worst = worst.max((moved - direct).norm());
    }
    eprintln!("sinumerik-carr: the swivel chain against the true machine, A and B over +-14 deg: {worst:.2e} mm");
    assert!(worst < 1e-6, "{worst} mm");
}

fn yaml_origins(text: &str) -> Vec<Matrix4<f64>> {
    let mut out = Vec::new();
    let mut cur: BTreeMap<String, f64> = BTreeMap::new();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let t = line.trim();
        if let Some((k, v)) = t.split_once(": ")
            && let Ok(v) = v.parse::<f64>()
        {
            cur.insert(k.to_string(), v);
            if k == "yaw" {
                let r = Rotation3::from_euler_angles(cur["roll"], cur["pitch"], cur["yaw"]);
                let mut m = r.to_homogeneous();
                m[(0, 3)] = cur["x"] * 1000.0;
                m[(1, 3)] = cur["y"] * 1000.0;
                m[(2, 3)] = cur["z"] * 1000.0;
                out.push(m);
            }
        }
    }
    out
}

#[test]
fn ur_calibration_yaml_chains_to_the_identified_robot() {
    let m = machine("pipelines/machines/ur10.toml");
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let mut p = m.nominal();
    for (i, q) in m.params.iter().enumerate() {
        if q.identify {
            p[i] += rng.random_range(-1.0..1.0) * if q.unit == Unit::Deg { 0.3 } else { 2.0 };
        }
    }
    let text = &files(&m, &p, Format::UrCalibration)[""];
    assert!(
        text.contains("kinematics:\n  shoulder:")
            && text.contains("hash: calib_meta_")
            && text.contains("cannot be reproduced")
    );
    let origins = yaml_origins(text);
    assert_eq!(origins.len(), 6);
    let chain = Chain::new(&m, &p);
    // meta's chain is the base frame (tracker -> robot), the YAML's six joints, then a
    // fixed flange and tool: the transform after wrist_3 must not depend on q
    let frame = frame_of(&m, &p);
    let yaml_fk = |q: &[f64]| -> Matrix4<f64> {
        let mut t = frame;
        for (o, qi) in origins.iter().zip(q) {
            t = t * o * Rotation3::from_axis_angle(&Vector3::z_axis(), qi.to_radians()).to_homogeneous();
        }
        t
    };
    let after = |q: &[f64]| yaml_fk(q).try_inverse().unwrap() * chain.transform(q);
    let at_home = after(&[0.0; 6]);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        let q: Vec<f64> = (0..6).map(|_| rng.random_range(-180.0..180.0_f64)).collect();
        worst = worst.max((after(&q) - at_home).abs().max());
    }
    eprintln!("ur-calibration: the YAML's chain against the identified UR10: {worst:.2e} (mm, or rotation entries)");
    assert!(worst < 1e-9, "{worst}");
}

/// The base frame link's transform at `p` (the machine's first link).
fn frame_of(m: &Machine, p: &[f64]) -> Matrix4<f64> {
    let mut one = m.clone();
    one.links.truncate(1);
    Chain::new(&one, p).transform(&[0.0; 6])
}

/// The ISG_CSV file read as VOLCOMP reads it (our reading of the ISG documentation,
/// [I] in the reference): location errors by name, and per axis letter its component
/// errors against its position.
struct IsgFile {
    location: BTreeMap<String, f64>,
    components: BTreeMap<char, (Vec<f64>, Vec<[f64; 6]>)>,
}

fn isg_file(text: &str) -> IsgFile {
    let lines: Vec<&str> = text.lines().filter(|l| !l.starts_with("//")).collect();
    let blocks: Vec<&[&str]> = lines.split(|l| *l == "#").collect();
    let names: Vec<&str> = blocks[0][0].split_whitespace().collect();
    let values: Vec<f64> = blocks[0][1].split_whitespace().map(|v| v.parse().unwrap()).collect();
    let location = names.iter().map(|n| n.to_string()).zip(values).collect();
    let mut components = BTreeMap::new();
    for b in &blocks[1..] {
        let head: Vec<&str> = b[0].split_whitespace().collect();
        let letter = head[0].chars().next().unwrap();
        assert_eq!(head[1..], ["X", "Y", "Z", "A", "B", "C"].map(|c| format!("E{c}{letter}")));
        let rows: Vec<Vec<f64>> =
            b[1..].iter().map(|r| r.split_whitespace().map(|v| v.parse().unwrap()).collect()).collect();
        components.insert(
            letter,
            (rows.iter().map(|r| r[0]).collect(), rows.iter().map(|r| [r[1], r[2], r[3], r[4], r[5], r[6]]).collect()),
        );
    }
    IsgFile { location, components }
}

/// A joint's nominal axis line at home, as the controller's kinematics knows it: unit
/// direction and (rotary) the point nearest the tool.
fn nominal_line(nom: &Chain, j: usize, rotary: bool, tool: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let t0 = nom.transform(&[0.0; 5]);
    let motion = |x: f64| {
        let mut q = [0.0; 5];
        q[j] = x;
        nom.transform(&q) * t0.try_inverse().unwrap()
    };
    let d = (motion(1e-4) - motion(-1e-4)) / 2e-4;
    let w = Vector3::new(d[(2, 1)], d[(0, 2)], d[(1, 0)]);
    let v = Vector3::new(d[(0, 3)], d[(1, 3)], d[(2, 3)]);
    if !rotary {
        return (v.normalize(), *tool);
    }
    let u = w.normalize();
    let p = w.cross(&v) / w.norm_squared();
    (u, p + u * (tool - p).dot(&u))
}

#[test]
fn isg_volcomp_corrects_the_tool_position_everywhere() {
    let (m, _, p) = pitched();
    let f = files(&m, &p, Format::Isg);
    assert!(f["volcomp.lis"].contains("chain        YXZAB") && f["volcomp.lis"].contains("file_format[0] ISG_CSV"));
    let isg = isg_file(&f["errors.csv"]);
    let nom = Chain::new(&m, &m.nominal());
    let tool_n = position(&nom, &[0.0; 5]);
    let tool = tool_n + Vector3::new(isg.location["P0X"], isg.location["P0Y"], isg.location["P0Z"]);
    let letters = ['Y', 'X', 'Z', 'A', 'B'];
    // the calibrated lines: each nominal line tilted and (rotary) moved by its location
    // errors, named by the frame axes
    let lines: Vec<(Vector3<f64>, Vector3<f64>, bool)> = letters
        .iter()
        .enumerate()
        .map(|(j, &c)| {
            let rotary = "ABC".contains(c);
            let (u, point) = nominal_line(&nom, j, rotary, &tool_n);
            let get = |name: String| isg.location.get(&name).copied().unwrap_or(0.0);
            let tilt = Vector3::new(get(format!("A0{c}")), get(format!("B0{c}")), get(format!("C0{c}")));
            let shift = Vector3::new(get(format!("X0{c}")), get(format!("Y0{c}")), get(format!("Z0{c}")));
            let u = Rotation3::new(tilt) * u;
            (u, if rotary { point + shift } else { tool }, rotary)
        })
        .collect();
    // the tool point the errors predict at q: each axis' ideal motion about its
    // calibrated line, then its component errors, last axis first
    let predicted = |q: &[f64]| -> Vector3<f64> {
        let mut x = tool;
        for j in (0..5).rev() {
            let (u, point, rotary) = lines[j];
            let (pos, rows) = &isg.components[&letters[j]];
            let e: Vec<f64> =
                (0..6).map(|k| interp(pos, &rows.iter().map(|r| r[k]).collect::<Vec<_>>(), q[j])).collect();
            let (moved, pivot) = if rotary {
                let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(u), q[j].to_radians());
                (point + r * (x - point), point)
            } else {
                (x + u * q[j], point + u * q[j])
            };
            let r = Rotation3::new(Vector3::new(e[3], e[4], e[5]));
            x = pivot + r * (moved - pivot) + Vector3::new(e[0], e[1], e[2]);
        }
        x
    };
    // VOLCOMP takes the predicted error off the linear axes (their nominal directions
    // are the frame's y, x, z here)
    let lin: Vec<(usize, Vector3<f64>)> = (0..3).map(|j| (j, lines_nominal(&nom, j))).collect();
    let fig = run(
        &m,
        &p,
        &commands(&m, 300, false),
        |q| {
            let err = predicted(q) - position(&nom, q);
            let mut s = q.to_vec();
            for (j, u) in &lin {
                s[*j] -= err.dot(u);
            }
            s
        },
        |_| Vector3::zeros(),
    );
    // one correction, not iterated: the error's change over the correction is left
    // (0.2 mm times a slope of 1e-3 at most), and the tables' interpolation
    let bound = 3e-4;
    report("isg (VOLCOMP), all five axes", &fig, bound);
    assert!(fig.file < bound, "{} mm", fig.file);
    assert!(fig.file < fig.uncorrected / 100.0);
}

fn lines_nominal(nom: &Chain, j: usize) -> Vector3<f64> {
    nominal_line(nom, j, false, &Vector3::zeros()).0
}
