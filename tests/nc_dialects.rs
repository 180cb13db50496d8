//! `meta plan --nc --nc-dialect D` for each dialect: the program is read back by a
//! parser of that dialect written here, and every move must be the plan's machine
//! axis positions (plan.csv, in machine coordinates: G53, SUPA or M91) and every dwell
//! the 3 s asked for, in the dialect's own unit (LinuxCNC and SINUMERIK seconds,
//! Fanuc milliseconds, Heidenhain's cycle 9 seconds).

use assert_cmd::Command;

/// A parsed program: moves (axis -> value) and dwells (s), in order.
#[derive(Debug, Default)]
struct Parsed {
    moves: Vec<Vec<(String, f64)>>,
    dwells: Vec<f64>,
    machine_coordinates: bool,
}

fn words(tokens: &[&str]) -> Vec<(String, f64)> {
    tokens
        .iter()
        .filter_map(|t| {
            let (axis, v) = t.split_at(1);
            if axis.is_empty() || !"XYZABC".contains(axis) {
                return None;
            }
            Some((axis.to_string(), v.parse::<f64>().ok()?))
        })
        .collect()
}

fn parse(dialect: &str, text: &str) -> Parsed {
    let mut p = Parsed { machine_coordinates: true, ..Default::default() };
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if dialect == "heidenhain" {
        // every block numbered from 0, in order
        for (i, l) in lines.iter_mut().enumerate() {
            let (n, rest) = l.split_once(' ').unwrap();
            assert_eq!(n.parse::<usize>().unwrap(), i, "block numbers");
            *l = rest.to_string();
        }
        assert!(lines[0].starts_with("BEGIN PGM ") && lines.last().unwrap().starts_with("END PGM "));
    }
    for l in &lines {
        let t: Vec<&str> = l.split_whitespace().collect();
        if t.is_empty() || l.starts_with('(') || l.starts_with(';') {
            continue;
        }
        match dialect {
            "linuxcnc" | "fanuc" => {
                if t[0] == "G4" {
                    let v: f64 = t[1].strip_prefix('P').unwrap().parse().unwrap();
                    assert!(dialect == "linuxcnc" || !t[1].contains('.'), "Fanuc's P takes no decimal point");
                    p.dwells.push(if dialect == "fanuc" { v / 1000.0 } else { v });
                } else if t[0] == "G53" {
                    p.moves.push(words(&t[1..]));
                } else if t[0].starts_with('G') && t[0] != "G90" && t[0] != "G21" && t[0] != "G94" {
                    p.machine_coordinates = false;
                }
            }
            "sinumerik" => {
                if t[0] == "G4" {
                    p.dwells.push(t[1].strip_prefix('F').unwrap().parse().unwrap());
                } else if t[0] == "G1" {
                    p.machine_coordinates &= t[1] == "SUPA";
                    p.moves.push(words(&t[2..]));
                }
            }
            "heidenhain" => {
                if l.starts_with("CYCL DEF 9.1 DWELL ") {
                    p.dwells.push(t[4].parse().unwrap());
                } else if t[0] == "L" {
                    p.machine_coordinates &= t.last() == Some(&"M91");
                    p.moves.push(words(&t[1..]));
                }
            }
            _ => unreachable!(),
        }
    }
    p
}

#[test]
fn a_dialect_without_nc_and_a_dwell_below_a_millisecond_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    for args in [&["--nc-dialect", "fanuc"][..], &["--nc", "--dwell", "0.0004"][..]] {
        Command::cargo_bin("meta")
            .unwrap()
            .args(["plan", "--poses", "20", "--candidates", "500", "--out"])
            .arg(dir.path().join("p"))
            .args(args)
            .assert()
            .code(2);
    }
}

#[test]
fn every_dialect_moves_in_machine_coordinates_and_dwells_3_s() {
    let dir = tempfile::tempdir().unwrap();
    for dialect in ["linuxcnc", "fanuc", "sinumerik", "heidenhain"] {
        let out = dir.path().join(dialect);
        Command::cargo_bin("meta")
            .unwrap()
            .args(["plan", "--poses", "20", "--verify", "3", "--candidates", "500", "--nc", "--nc-dialect", dialect])
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        let text = std::fs::read_to_string(out.join("plan.nc")).unwrap();
        assert!(text.contains(&format!("dialect {dialect}")), "{text}");
        let p = parse(dialect, &text);
        assert!(p.machine_coordinates, "{dialect}: a move outside machine coordinates");
        // plan.csv: the poses (and P' after each), axis columns in mm and deg
        let csv = std::fs::read_to_string(out.join("plan.csv")).unwrap();
        let mut rows = csv.lines();
        let head: Vec<String> =
            rows.next().unwrap().split(',').map(|h| h.split('[').next().unwrap().to_string()).collect();
        let mut expected: Vec<Vec<(String, f64)>> = Vec::new();
        for r in rows {
            let v: Vec<&str> = r.split(',').collect();
            expected.push(
                head.iter()
                    .zip(&v)
                    .filter(|(h, _)| h.len() == 1 && "XYZABC".contains(h.as_str()))
                    .map(|(h, x)| (h.clone(), x.parse().unwrap()))
                    .collect(),
            );
        }
        // each pose is followed by its retracted P' in the program, not in plan.csv:
        // the poses are every other move
        let poses: Vec<_> = p.moves.iter().step_by(2).collect();
        assert_eq!(poses.len(), expected.len(), "{dialect}");
        for (got, want) in poses.iter().zip(&expected) {
            for (axis, v) in want {
                let g = got.iter().find(|(a, _)| a == axis).unwrap_or_else(|| panic!("{dialect}: no {axis}")).1;
                assert!((g - v).abs() < 6e-5, "{dialect}: {axis} {g} not {v}");
            }
        }
        assert_eq!(p.dwells.len(), p.moves.len(), "{dialect}: a dwell after every move");
        assert!(p.dwells.iter().all(|d| (d - 3.0).abs() < 1e-9), "{dialect}: {:?}", p.dwells);
    }
}
