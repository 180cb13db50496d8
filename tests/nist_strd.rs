//! The solver on the 27 NIST StRD nonlinear regression problems
//! (`tests/data/nist-strd`, public domain), from both certified start points,
//! scored by LRE (correct significant digits) of the parameters and their standard
//! deviations. The bar is MINPACK's LM (scipy `least_squares(method="lm")`): LRE >= 4
//! on every parameter for 24 of 27 problems from start 1 and 25 of 27 from start 2.
//! The model functions are written here with analytic Jacobians, each checked against
//! central differences.

use meta::identify::lm::{self, FitOptions, LambdaRule, LeastSquares, Linearised};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

const PROBLEMS: [&str; 27] = [
    "Misra1a", "Chwirut2", "Chwirut1", "Lanczos3", "Gauss1", "Gauss2", "DanWood", "Misra1b", "Kirby2", "Hahn1",
    "Nelson", "MGH17", "Lanczos1", "Lanczos2", "Gauss3", "Misra1c", "Misra1d", "Roszman1", "ENSO", "MGH09", "Thurber",
    "BoxBOD", "Rat42", "MGH10", "Eckerle4", "Rat43", "Bennett5",
];

/// The NIST files, committed with the tests (public domain, copied unchanged with
/// their README from `../shared/data/nist-strd`), so that a fresh clone has them.
fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nist-strd")
}

struct Dataset {
    name: String,
    start: [Vec<f64>; 2],
    certified: Vec<f64>,
    certified_std: Vec<f64>,
    rss: f64,
    /// (y, x1[, x2])
    data: Vec<Vec<f64>>,
}

fn parse(name: &str) -> Dataset {
    let text = std::fs::read_to_string(data_dir().join(format!("{name}.dat"))).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut start1 = Vec::new();
    let mut start2 = Vec::new();
    let mut certified = Vec::new();
    let mut certified_std = Vec::new();
    let mut rss = f64::NAN;
    for l in &lines {
        let t = l.trim();
        if let Some(rest) = t.strip_prefix('b')
            && let Some((idx, vals)) = rest.split_once('=')
            && idx.trim().parse::<usize>().is_ok()
        {
            let v: Vec<f64> = vals.split_whitespace().filter_map(|s| s.parse().ok()).collect();
            if v.len() == 4 {
                start1.push(v[0]);
                start2.push(v[1]);
                certified.push(v[2]);
                certified_std.push(v[3]);
            }
        }
        if let Some(r) = t.strip_prefix("Residual Sum of Squares:") {
            rss = r.trim().parse().unwrap();
        }
    }
    let last_data = lines.iter().rposition(|l| l.starts_with("Data:")).unwrap();
    let data = lines[last_data + 1..]
        .iter()
        .map(|l| l.split_whitespace().filter_map(|s| s.parse::<f64>().ok()).collect::<Vec<_>>())
        .filter(|v| !v.is_empty())
        .collect();
    Dataset { name: name.into(), start: [start1, start2], certified, certified_std, rss, data }
}

/// The model at one observation: value and gradient in the parameters.
fn model(name: &str, b: &[f64], x: &[f64]) -> (f64, Vec<f64>) {
    let x1 = x[0];
    match name {
        "Misra1a" | "BoxBOD" => {
            let e = (-b[1] * x1).exp();
            (b[0] * (1.0 - e), vec![1.0 - e, b[0] * x1 * e])
        }
        "Chwirut1" | "Chwirut2" => {
            let e = (-b[0] * x1).exp();
            let d = b[1] + b[2] * x1;
            (e / d, vec![-x1 * e / d, -e / (d * d), -x1 * e / (d * d)])
        }
        "Lanczos1" | "Lanczos2" | "Lanczos3" => {
            let e: Vec<f64> = (0..3).map(|k| (-b[2 * k + 1] * x1).exp()).collect();
            let f = (0..3).map(|k| b[2 * k] * e[k]).sum();
            let mut g = vec![0.0; 6];
            for k in 0..3 {
                g[2 * k] = e[k];
                g[2 * k + 1] = -b[2 * k] * x1 * e[k];
            }
            (f, g)
        }
        "Gauss1" | "Gauss2" | "Gauss3" => {
            let e = (-b[1] * x1).exp();
            let mut f = b[0] * e;
            let mut g = vec![e, -b[0] * x1 * e, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            for (a, c, w) in [(2, 3, 4), (5, 6, 7)] {
                let u = x1 - b[c];
                let gk = (-(u * u) / (b[w] * b[w])).exp();
                f += b[a] * gk;
                g[a] = gk;
                g[c] = b[a] * gk * 2.0 * u / (b[w] * b[w]);
                g[w] = b[a] * gk * 2.0 * u * u / (b[w] * b[w] * b[w]);
            }
            (f, g)
        }
        "DanWood" => {
            let p = x1.powf(b[1]);
            (b[0] * p, vec![p, b[0] * p * x1.ln()])
        }
        "Misra1b" => {
            let u = 1.0 + b[1] * x1 / 2.0;
            (b[0] * (1.0 - u.powi(-2)), vec![1.0 - u.powi(-2), b[0] * x1 * u.powi(-3)])
        }
        "Kirby2" => {
            let n = b[0] + b[1] * x1 + b[2] * x1 * x1;
            let d = 1.0 + b[3] * x1 + b[4] * x1 * x1;
            (n / d, vec![1.0 / d, x1 / d, x1 * x1 / d, -n * x1 / (d * d), -n * x1 * x1 / (d * d)])
        }
        "Hahn1" | "Thurber" => {
            let p = [1.0, x1, x1 * x1, x1 * x1 * x1];
            let n: f64 = (0..4).map(|k| b[k] * p[k]).sum();
            let d = 1.0 + b[4] * p[1] + b[5] * p[2] + b[6] * p[3];
            let mut g: Vec<f64> = (0..4).map(|k| p[k] / d).collect();
            g.extend((1..4).map(|k| -n * p[k] / (d * d)));
            (n / d, g)
        }
        "Nelson" => {
            let x2 = x[1];
            let e = (-b[2] * x2).exp();
            (b[0] - b[1] * x1 * e, vec![1.0, -x1 * e, b[1] * x1 * x2 * e])
        }
        "MGH17" => {
            let (e4, e5) = ((-x1 * b[3]).exp(), (-x1 * b[4]).exp());
            (b[0] + b[1] * e4 + b[2] * e5, vec![1.0, e4, e5, -b[1] * x1 * e4, -b[2] * x1 * e5])
        }
        "Misra1c" => {
            let u = 1.0 + 2.0 * b[1] * x1;
            (b[0] * (1.0 - u.powf(-0.5)), vec![1.0 - u.powf(-0.5), b[0] * x1 * u.powf(-1.5)])
        }
        "Misra1d" => {
            let u = 1.0 + b[1] * x1;
            (b[0] * b[1] * x1 / u, vec![b[1] * x1 / u, b[0] * x1 / (u * u)])
        }
        "Roszman1" => {
            let d = x1 - b[3];
            let v = b[2] / d;
            let s = 1.0 / (PI * (1.0 + v * v));
            (b[0] - b[1] * x1 - v.atan() / PI, vec![1.0, -x1, -s / d, -s * b[2] / (d * d)])
        }
        "ENSO" => {
            let w = 2.0 * PI * x1;
            let t0 = w / 12.0;
            let (t4, t7) = (w / b[3], w / b[6]);
            let f = b[0]
                + b[1] * t0.cos()
                + b[2] * t0.sin()
                + b[4] * t4.cos()
                + b[5] * t4.sin()
                + b[7] * t7.cos()
                + b[8] * t7.sin();
            let d4 = (b[4] * t4.sin() - b[5] * t4.cos()) * w / (b[3] * b[3]);
            let d7 = (b[7] * t7.sin() - b[8] * t7.cos()) * w / (b[6] * b[6]);
            (f, vec![1.0, t0.cos(), t0.sin(), d4, t4.cos(), t4.sin(), d7, t7.cos(), t7.sin()])
        }
        "MGH09" => {
            let n = x1 * x1 + x1 * b[1];
            let d = x1 * x1 + x1 * b[2] + b[3];
            (b[0] * n / d, vec![n / d, b[0] * x1 / d, -b[0] * n * x1 / (d * d), -b[0] * n / (d * d)])
        }
        "Rat42" => {
            let e = (b[1] - b[2] * x1).exp();
            let u = 1.0 + e;
            (b[0] / u, vec![1.0 / u, -b[0] * e / (u * u), b[0] * x1 * e / (u * u)])
        }
        "MGH10" => {
            let e = (b[1] / (x1 + b[2])).exp();
            (b[0] * e, vec![e, b[0] * e / (x1 + b[2]), -b[0] * e * b[1] / ((x1 + b[2]) * (x1 + b[2]))])
        }
        "Eckerle4" => {
            let z = (x1 - b[2]) / b[1];
            let e = (-0.5 * z * z).exp();
            (b[0] / b[1] * e, vec![e / b[1], b[0] * e * (z * z - 1.0) / (b[1] * b[1]), b[0] / b[1] * e * z / b[1]])
        }
        "Rat43" => {
            let e = (b[1] - b[2] * x1).exp();
            let u = 1.0 + e;
            let p = u.powf(-1.0 / b[3]);
            let q = u.powf(-1.0 / b[3] - 1.0);
            (b[0] * p, vec![p, -b[0] * q * e / b[3], b[0] * x1 * e * q / b[3], b[0] * p * u.ln() / (b[3] * b[3])])
        }
        "Bennett5" => {
            let w = b[1] + x1;
            let p = w.powf(-1.0 / b[2]);
            (b[0] * p, vec![p, -b[0] * w.powf(-1.0 / b[2] - 1.0) / b[2], b[0] * p * w.ln() / (b[2] * b[2])])
        }
        other => panic!("no model for {other}"),
    }
}

/// Nelson fits log(y).
fn response(name: &str, y: f64) -> f64 {
    if name == "Nelson" { y.ln() } else { y }
}

struct Nist<'a> {
    d: &'a Dataset,
}

impl LeastSquares for Nist<'_> {
    fn n_params(&self) -> usize {
        self.d.certified.len()
    }
    fn n_residuals(&self) -> usize {
        self.d.data.len()
    }
    fn linearise(&self, b: &[f64]) -> Linearised {
        let (n, m) = (self.n_residuals(), self.n_params());
        let mut rw = DVector::zeros(n);
        let mut jt = DMatrix::zeros(m, n);
        for (i, row) in self.d.data.iter().enumerate() {
            let (f, g) = model(&self.d.name, b, &row[1..]);
            rw[i] = response(&self.d.name, row[0]) - f;
            for j in 0..m {
                jt[(j, i)] = g[j];
            }
        }
        Linearised { rw, jt }
    }
}

/// Correct significant digits of `c` against the certified `t` (11 when equal to
/// the 11 digits NIST certifies).
fn lre(c: f64, t: f64) -> f64 {
    if !c.is_finite() {
        return 0.0;
    }
    let rel = if t == 0.0 { (c - t).abs() } else { ((c - t) / t).abs() };
    if rel == 0.0 { 11.0 } else { (-rel.log10()).clamp(0.0, 11.0) }
}

struct Score {
    params: f64,
    std: f64,
    rss: f64,
}

fn score(d: &Dataset, start: usize, rule: LambdaRule) -> Score {
    let p = Nist { d };
    let opts = FitOptions { rule, max_iterations: 1000, ..Default::default() };
    let s = lm::minimise(&p, &d.start[start], &opts);
    let (n, m) = (d.data.len() as f64, d.certified.len() as f64);
    let params = s.x.iter().zip(&d.certified).map(|(c, t)| lre(*c, *t)).fold(11.0, f64::min);
    let std = (0..d.certified.len())
        .map(|j| lre((s.covariance[(j, j)] * s.chi2 / (n - m)).sqrt(), d.certified_std[j]))
        .fold(11.0, f64::min);
    if params < 4.0 {
        println!(
            "  {} start {} {rule:?}: {:?} after {} iterations, lambda {:e}",
            d.name,
            start + 1,
            s.termination,
            s.iterations,
            s.lambda
        );
    }
    Score { params, std, rss: lre(s.chi2, d.rss) }
}

#[test]
fn every_model_jacobian_matches_central_differences() {
    for name in PROBLEMS {
        let d = parse(name);
        assert_eq!(d.certified.len(), d.start[0].len(), "{name}");
        assert!(d.data.len() > d.certified.len() && d.rss.is_finite(), "{name}: {} rows", d.data.len());
        for b in [&d.start[0], &d.start[1], &d.certified] {
            for row in d.data.iter().step_by(7) {
                let (_, g) = model(name, b, &row[1..]);
                for j in 0..b.len() {
                    // central differences, Richardson-extrapolated (h and h/2)
                    let central = |h: f64| {
                        let (mut up, mut down) = (b.clone(), b.clone());
                        up[j] += h;
                        down[j] -= h;
                        (model(name, &up, &row[1..]).0 - model(name, &down, &row[1..]).0) / (2.0 * h)
                    };
                    let h = 1e-5 * b[j].abs().max(1e-12);
                    let num = (4.0 * central(0.5 * h) - central(h)) / 3.0;
                    assert!(
                        (num - g[j]).abs() <= 1e-6 * (1.0 + g[j].abs()),
                        "{name} b{}: analytic {} numeric {num} at {b:?} x {:?}",
                        j + 1,
                        g[j],
                        &row[1..]
                    );
                }
            }
        }
    }
}

/// The table of the README: LRE of the parameters (min over them) and of the stds,
/// from each start, with both lambda rules.
#[test]
fn the_solver_solves_at_least_as_many_nist_problems_as_minpack() {
    let mut solved = [[0usize; 2]; 2];
    let mut table = String::from(
        "| problem | start 1 Gavin | start 1 Nielsen | start 2 Gavin | start 2 Nielsen |\n|---|---|---|---|---|\n",
    );
    for name in PROBLEMS {
        let d = parse(name);
        let mut cells = Vec::new();
        // the start indexes the tally and the problem's starts
        #[allow(clippy::needless_range_loop)]
        for start in 0..2 {
            for (r, rule) in [LambdaRule::Gavin, LambdaRule::Nielsen].into_iter().enumerate() {
                let s = score(&d, start, rule);
                if s.params >= 4.0 {
                    solved[r][start] += 1;
                    // Lanczos1's certified RSS (1.4e-25) is the rounding of its data: its
                    // stds, which scale with sqrt(RSS), are rounding too in f64
                    if d.rss > 1e-20 {
                        assert!(
                            s.std >= 4.0,
                            "{name} start {}: parameters LRE {:.1} but stds {:.1}",
                            start + 1,
                            s.params,
                            s.std
                        );
                    }
                }
                cells.push(format!("{:.1} / {:.1} (rss {:.1})", s.params, s.std, s.rss));
            }
        }
        // columns: start 1 Gavin, start 1 Nielsen, start 2 Gavin, start 2 Nielsen
        table += &format!("| {name} | {} |\n", cells.join(" | "));
    }
    println!("{table}");
    println!(
        "solved (parameters LRE >= 4): Gavin {:?}, Nielsen {:?} (start 1, start 2); MINPACK [24, 25]",
        solved[0], solved[1]
    );
    let default = match FitOptions::default().rule {
        LambdaRule::Gavin => solved[0],
        LambdaRule::Nielsen => solved[1],
    };
    assert!(default[0] >= 24 && default[1] >= 25, "the default rule solves {default:?}, MINPACK [24, 25]");
}
