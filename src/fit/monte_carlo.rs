//! Monte Carlo as the check of the budget (JCGM 101). Each draw takes the inputs from
//! the distributions the budget states, centred on what was measured:
//!
//! - every point: the tracker's error along and across its beam and the SMR's
//!   centring, each from the MPE's distribution (rectangular by default), or the
//!   machine file's sigmas (normal) without a tracker; a tracker log's averaging
//!   spread (normal); the tool axis's or orientation's sigmas (normal);
//! - common to all points: the machine's expansion to 20 °C, `α (T - 20)` with `α`
//!   rectangular about its value and `T` normal about the recorded mean (the product,
//!   not its linearisation); the air's refractive index about the tracker;
//! - the base frame: a rotation and an origin shift drawn from the frame's own line
//!   fits, applied to every point as a rigid motion (what re-running ingest's frame
//!   on re-measured lines does, to first order in the lines' noise);
//! - the residual scatter beyond the inputs, where the budget includes it: at the
//!   parameters, normal with its covariance.
//!
//! The identification is solved again from the fit's solution, with the fit's free
//! parameters and weights. The intervals are probabilistically symmetric, of the
//! coverage probability GUM's k = 2 gives a normal distribution (95.45 %), so that the
//! two are compared like for like (at 95 % a normal interval is 1.96 u, 2 % short of
//! 2 u); the parameters' from the draws' quantiles, the TCP map's from the draws'
//! spread along GUM's worst direction at each point. Draw `r` takes the random stream
//! (seed, MONTE_CARLO + r): the result does not depend on the threads.

use super::assess::Assessment;
use super::{FitReport, Settings};
use crate::dataset::FrameJson;
use crate::dataset::uncertainty_json::{McParameter, MonteCarloJson};
use crate::identify::{self, FitOptions, Observation, Problem};
use crate::kinematics::Chain;
use crate::machine::Machine;
use crate::progress::Progress;
use crate::rng::{self, streams};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, SymmetricEigen, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

/// The largest number of draws (about five minutes of a 100-pose session on two cores).
pub const MAX_DRAWS: usize = 1_000_000;
/// The fewest: below, an interval's ends scatter by over 10 % of u from one seed to
/// the next, and the comparison with GUM would judge the draws, not the model.
pub const MIN_DRAWS: usize = 1000;

/// What a draw perturbs, gathered once from the fit and its budget.
struct Inputs<'a> {
    machine: &'a Machine,
    obs: &'a [Observation],
    frame: &'a FrameJson,
    settings: &'a Settings,
    /// The machine's mean temperature, where the expansion entry is included.
    temperature: Option<f64>,
    /// The refractive index's relative standard uncertainty, where included.
    refraction_u: Option<f64>,
    /// Square roots of the frame's rotation covariance and the origin's std.
    frame_draw: Option<(Matrix3<f64>, f64)>,
    /// A square root of the scatter entry's covariance, where included.
    scatter: Option<DMatrix<f64>>,
}

/// One draw's outcome: the free parameters, and the TCP's shift along GUM's worst
/// direction at each point of the map (None: the draw's solve did not converge).
type DrawOutcome = Option<(Vec<f64>, Vec<f32>)>;

/// The fit Monte Carlo checks: its machine, the session's frame, the identify poses
/// it used (the rejected left out), what it found and the settings it ran with.
pub struct Checked<'a> {
    pub machine: &'a Machine,
    pub frame: &'a FrameJson,
    pub obs: &'a [Observation],
    pub report: &'a FitReport,
    pub settings: &'a Settings,
}

/// Monte Carlo of `draws` draws from `seed` of the fit `f`, beside its GUM
/// assessment `a`.
pub fn monte_carlo(f: &Checked, a: &Assessment, draws: usize, seed: u64, progress: &dyn Progress) -> MonteCarloJson {
    let Checked { machine, frame, obs, report, settings } = *f;
    let included = |name: &str| a.budget.entries.iter().find(|e| e.name == name && e.covariance.is_some());
    let inputs = Inputs {
        machine,
        obs,
        frame,
        settings,
        temperature: included("temperature").and(a.budget.temperature_c),
        refraction_u: included("refraction").and_then(|e| e.input_u).map(|u| u.0),
        frame_draw: included("frame").and(settings.frame_uncertainty.as_ref()).map(|f| {
            let root = square_root(&DMatrix::from_fn(3, 3, |i, j| f.rotation_cov[i][j]));
            (root.fixed_view::<3, 3>(0, 0).into(), f.origin_std_mm)
        }),
        scatter: included("scatter").and_then(|e| e.covariance.as_ref()).map(square_root),
    };
    // GUM's worst direction at each point of the map, and the corrected TCP there
    let fit = &report.fit;
    let directions: Vec<Vector3<f64>> = a
        .map
        .par_iter()
        .map(|p| {
            let v = super::tcp_uncertainty::position_covariance(machine, &fit.params, &fit.free, &a.budget.total, &p.q);
            let e = SymmetricEigen::new(v);
            e.eigenvectors.column(e.eigenvalues.imax()).into_owned()
        })
        .collect();
    let lm = FitOptions { lambda0: Some(super::resample::warm_lambda(fit, &settings.lm)), ..settings.lm.clone() };
    progress.start("Monte Carlo draws", draws as u64);
    let outcomes: Vec<DrawOutcome> = (0..draws)
        .into_par_iter()
        .map(|r| {
            let out =
                one_draw(&inputs, fit, &lm, a, &directions, &mut rng::stream(seed, streams::MONTE_CARLO + r as u64));
            progress.step();
            out
        })
        .collect();
    progress.done();
    summarise(machine, fit, a, &outcomes, seed)
}

/// A symmetric square root of a covariance (its negative eigenvalues, rounding, as 0).
fn square_root(c: &DMatrix<f64>) -> DMatrix<f64> {
    let e = SymmetricEigen::new((c + c.transpose()) * 0.5);
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()));
    &e.eigenvectors * d * e.eigenvectors.transpose()
}

fn normal(rng: &mut impl Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn one_draw(
    inp: &Inputs,
    fit: &identify::FitOutcome,
    lm: &FitOptions,
    a: &Assessment,
    directions: &[Vector3<f64>],
    rng: &mut impl Rng,
) -> DrawOutcome {
    let obs = perturbed(inp, rng);
    // the fit's own estimator: least squares, or its robust loss
    let out = match inp.settings.loss {
        identify::robust::Loss::None => {
            let problem = Problem::new(inp.machine, &obs, fit.free.clone(), inp.settings.sigma).ok()?;
            identify::solve(&problem, &fit.params, lm)
        }
        loss => {
            identify::robust::fit_with_loss(inp.machine, &obs, &fit.free, inp.settings.sigma, &fit.params, lm, loss)
                .ok()?
                .0
        }
    };
    if !out.converged() {
        return None;
    }
    let mut values = out.identified.clone();
    if let Some(s) = &inp.scatter {
        let z = DVector::from_fn(values.len(), |_, _| normal(rng));
        for (v, d) in values.iter_mut().zip((s * z).iter()) {
            *v += d;
        }
    }
    let mut params = fit.params.clone();
    for (&i, v) in fit.free.iter().zip(&values) {
        params[i] = *v;
    }
    let (drawn, fitted) = (Chain::new(inp.machine, &params), Chain::new(inp.machine, &fit.params));
    let shifts = a
        .map
        .iter()
        .zip(directions)
        .map(|(p, d)| {
            let (x, y) = (drawn.pose(&p.q), fitted.pose(&p.q));
            (Vector3::new(x[0] - y[0], x[1] - y[1], x[2] - y[2]).dot(d)) as f32
        })
        .collect();
    Some((values, shifts))
}

/// The fit's poses with one draw of every input added.
fn perturbed(inp: &Inputs, rng: &mut impl Rng) -> Vec<Observation> {
    let bs = inp.frame.uncertainty.unwrap_or_default();
    // the common inputs first: one value for every point of the draw
    let expansion = inp.temperature.map(|t| {
        let alpha = bs.alpha_per_k * (1.0 + bs.alpha_bound_rel * rng.random_range(-1.0..=1.0));
        let t_drawn = t + bs.temperature_u_k * normal(rng);
        alpha * (t_drawn - 20.0) - bs.alpha_per_k * (t - 20.0)
    });
    let index = inp.refraction_u.map(|u| u * normal(rng));
    let frame = inp.frame_draw.map(|(root, origin_std)| {
        let w = root * Vector3::from_fn(|_, _| normal(rng));
        (Rotation3::new(w), Vector3::from_fn(|_, _| origin_std * normal(rng)))
    });
    let ins = inp.frame.instrument.as_ref();
    let sigma = inp.settings.sigma;
    let axis_measured = identify::axis_measured(&sigma);
    inp.obs
        .iter()
        .map(|o| {
            let mut o = o.clone();
            let y = Vector3::new(o.y[0], o.y[1], o.y[2]);
            // the sigmas are along the machine's axes (the base frame's, where the
            // points are in the tracker's)
            let along_axes = |v: Vector3<f64>| o.axes.map_or(v, |a| a * v);
            let mut p = match ins {
                Some(ins) => {
                    let at = Vector3::from(ins.position_base_mm);
                    let mut e = ins.mpe.sample_error(&y, &at, rng);
                    if let Some(b) = ins.smr_centring_um {
                        e += Vector3::from_fn(|_, _| ins.mpe.distribution.sample(b, rng) / 1000.0);
                    }
                    y + e
                }
                None => y + along_axes(Vector3::from_fn(|k, _| sigma[k] * normal(rng))),
            };
            if let Some(s) = o.std {
                p += Vector3::from_fn(|k, _| s[k] * normal(rng));
            }
            if let Some(eps) = expansion {
                p *= 1.0 + eps;
            }
            if let (Some(dn), Some(ins)) = (index, ins) {
                let at = Vector3::from(ins.position_base_mm);
                p = at + (p - at) * (1.0 + dn);
            }
            let mut axis = Vector3::new(o.y[3], o.y[4], o.y[5]);
            if axis_measured {
                let n = along_axes(Vector3::from_fn(|k, _| sigma[3 + k] * normal(rng)));
                match &mut o.rot {
                    Some(r) => *r = [r[0] + n.x, r[1] + n.y, r[2] + n.z],
                    None => axis += n,
                }
            }
            if let Some((rot, origin)) = &frame {
                p = rot * p - origin;
                axis = rot * axis;
            }
            o.y = [p.x, p.y, p.z, axis.x, axis.y, axis.z];
            o
        })
        .collect()
}

/// The draws' intervals beside GUM's, and the agreement JCGM 101 asks for.
fn summarise(
    machine: &Machine,
    fit: &identify::FitOutcome,
    a: &Assessment,
    outcomes: &[DrawOutcome],
    seed: u64,
) -> MonteCarloJson {
    let kept: Vec<&(Vec<f64>, Vec<f32>)> = outcomes.iter().flatten().collect();
    let parameters: Vec<McParameter> = fit
        .free
        .iter()
        .enumerate()
        .map(|(c, &i)| {
            let mut v: Vec<f64> = kept.iter().map(|d| d.0[c]).collect();
            v.sort_by(f64::total_cmp);
            let (low, high) = interval(&v);
            let (value, u) = (fit.identified[c], a.budget.u(c));
            let gum = super::uncertainty_output::K * u;
            let delta = numerical_tolerance(u);
            McParameter {
                name: machine.params[i].name.clone(),
                low,
                high,
                expanded: 0.5 * (high - low),
                ratio: 0.5 * (high - low) / gum,
                agrees: (value - gum - low).abs() <= delta && (value + gum - high).abs() <= delta,
            }
        })
        .collect();
    // the map: each point's interval half-width along GUM's worst direction
    let mc_map: Vec<f64> = (0..a.map.len())
        .into_par_iter()
        .map(|k| {
            let mut v: Vec<f64> = kept.iter().map(|d| f64::from(d.1[k])).collect();
            v.sort_by(f64::total_cmp);
            let (low, high) = interval(&v);
            0.5 * (high - low)
        })
        .collect();
    let tcp_mc = mc_map.iter().copied().fold(f64::NAN, f64::max);
    // the intervals' half-widths at each map point (tcp_map.parquet's U_mc_mm)
    let tcp_gum = a.map.iter().map(|p| p.expanded_worst).fold(f64::NAN, f64::max);
    let within = |r: f64| (0.9..=1.1).contains(&r);
    let within_10_pct = !kept.is_empty() && parameters.iter().all(|p| within(p.ratio)) && within(tcp_mc / tcp_gum);
    let within_10_pct = within_10_pct && kept.len() >= MIN_DRAWS;
    let statement = statement(&parameters, tcp_mc, tcp_gum, within_10_pct, kept.len(), outcomes.len());
    MonteCarloJson {
        draws: outcomes.len(),
        converged: kept.len(),
        seed,
        tolerance_rule: "δ = half a unit of the second significant digit of GUM's u (JCGM 101 7.9.2, 8.2)".into(),
        parameters,
        tcp_max_u_mm: tcp_mc,
        tcp_max_u_gum_mm: tcp_gum,
        within_10_pct,
        statement,
        tcp_u: mc_map,
    }
}

/// The coverage probability of the intervals: that of ±2 u for a normal distribution.
pub const COVERAGE: f64 = 0.954_499_736_103_641_6;

/// The probabilistically symmetric interval of coverage [`COVERAGE`] of sorted draws
/// (NaN without any).
pub(super) fn interval(sorted: &[f64]) -> (f64, f64) {
    if sorted.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let tail = 0.5 * (1.0 - COVERAGE);
    (crate::stats::quantile_sorted(sorted, tail), crate::stats::quantile_sorted(sorted, 1.0 - tail))
}

/// JCGM 101 7.9.2: `u` written with two significant digits as `c × 10^l`; δ = ½ 10^l.
pub fn numerical_tolerance(u: f64) -> f64 {
    if !(u > 0.0 && u.is_finite()) {
        return f64::NAN;
    }
    let l = u.log10().floor() - 1.0;
    0.5 * 10f64.powf(l)
}

fn statement(p: &[McParameter], tcp_mc: f64, tcp_gum: f64, within: bool, kept: usize, draws: usize) -> String {
    let agree = p.iter().filter(|x| x.agrees).count();
    let worst = p.iter().max_by(|a, b| (a.ratio - 1.0).abs().total_cmp(&(b.ratio - 1.0).abs()));
    let mut s = format!(
        "{kept} of {draws} draws converged; the TCP map's largest U {tcp_mc:.4} mm by Monte Carlo, {tcp_gum:.4} mm by GUM; {agree} of {} parameters' interval ends within δ of GUM's (JCGM 101's test, which needs 10^5 to 10^6 draws to pass where the two agree)",
        p.len()
    );
    if let Some(w) = worst {
        s += &format!(", the largest difference of U {} ({:+.1} %)", w.name, (w.ratio - 1.0) * 100.0);
    }
    s += if within {
        ": GUM's U is within 10 % of Monte Carlo's for every parameter and the map, and stands"
    } else if kept < MIN_DRAWS {
        ": too few draws converged to judge GUM; GUM's U stands"
    } else {
        ": GUM and Monte Carlo differ by more than 10 % (the model is not linear over the inputs' spread): Monte Carlo's intervals are the ones to use"
    };
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_numerical_tolerance_is_half_a_unit_of_the_second_digit() {
        for (u, d) in [(0.0123, 0.0005), (1.0, 0.05), (0.99, 0.005), (45.0, 0.5), (0.1, 0.005)] {
            assert!((numerical_tolerance(u) - d).abs() < 1e-12 * d, "{u}: {}", numerical_tolerance(u));
        }
        assert!(numerical_tolerance(0.0).is_nan());
    }

    #[test]
    fn a_square_root_squares_back() {
        let c = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let r = square_root(&c);
        assert!((&r * &r - &c).abs().max() < 1e-12);
    }
}
