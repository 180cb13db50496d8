//! The uncertainty budget of the identified parameters (GUM, JCGM 100, first order).
//! Each entry is an input of the measurement carried to the parameters by the fit's
//! response to a shift of the data, `dθ = C J'W dy` (C the fit's `(J'WJ)^-1`):
//!
//! - random per point (the tracker's MPE, the SMR's centring, the machine file's
//!   sigmas, the tool axis's): `Σ_i G_i S_i G_iᵀ`, with `G_i dy = C J_i'W_i dy` and
//!   `S_i` that input's covariance at pose `i`. Together they are exactly `C`, since
//!   the fit weighs each pose by the inverse of their sum;
//! - the residual scatter beyond them (Type A): the part of the cluster sandwich that
//!   exceeds `C`, where the poses scatter more than the inputs say;
//! - common to every point (the machine's expansion to 20 °C, the air's refraction):
//!   `g gᵀ u²`, with `g` the response to the shift the input makes of every point;
//! - the base frame's registration (its own line fits, `frame_uncertainty`).
//!
//! The entries are uncorrelated by construction, so their covariances add. An input
//! the session has no data for is listed with the reason, never counted as zero.

use super::frame_uncertainty::Response;
use crate::identify::{FitOutcome, Observation, Problem};
use crate::machine::{Machine, Sigma};
use crate::uncertainty::{BudgetSettings, Instrument};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// One entry of the budget.
#[derive(Debug, Clone)]
pub struct Entry {
    pub name: &'static str,
    /// "A" (from the poses' scatter) or "B" (from a stated bound or model).
    pub kind: &'static str,
    /// What the input is, or why it is not included.
    pub basis: String,
    /// The input's standard uncertainty where it is one number (the relative
    /// expansion, the refractive index), with its unit.
    pub input_u: Option<(f64, &'static str)>,
    /// Its covariance of the free parameters; None: not included.
    pub covariance: Option<DMatrix<f64>>,
}

/// Where the base frame's share comes from.
#[derive(Debug, Clone, Copy)]
pub enum FrameShare<'a> {
    /// Propagated from the frame's line fits (their straightness over their strokes).
    Lines(&'a crate::fit::frame_uncertainty::FrameUncertainty),
    /// The frame is identified with the model: its share is in the points' entries.
    InFit,
    /// The frame's lines give no estimate.
    Unknown,
}

/// What the budget is formed from: the final fit and the poses it used.
pub struct Inputs<'a> {
    pub machine: &'a Machine,
    /// The identify poses the final fit used (rejected ones left out).
    pub obs: &'a [Observation],
    /// Temperature (°C), pressure (hPa), humidity (%) of each, where logged.
    pub env: &'a [Option<[f64; 3]>],
    pub fit: &'a FitOutcome,
    pub sigma: Sigma,
    pub instrument: Option<&'a Instrument>,
    pub settings: BudgetSettings,
    /// The cluster sandwich of the fit (None with too few poses).
    pub cluster: Option<&'a DMatrix<f64>>,
    pub frame: FrameShare<'a>,
    /// The fit's loss: a robust one answers to the data with its final weights.
    pub loss: crate::identify::robust::Loss,
}

/// The parameters' covariance from a random input with these factor columns per pose.
type RandomInput<'a> = dyn Fn(&dyn Fn(usize) -> Vec<[f64; 6]>) -> DMatrix<f64> + 'a;

/// The budget: its entries and their sum.
#[derive(Debug, Clone)]
pub struct Budget {
    pub entries: Vec<Entry>,
    /// The combined covariance of the free parameters (the entries' sum).
    pub total: DMatrix<f64>,
    /// The machine temperature the expansion entry is at (°C), where known.
    pub temperature_c: Option<f64>,
    /// The change of each free parameter from the measured temperature to 20 °C
    /// (not applied: the parameters are the machine's as measured).
    pub correction_to_20c: Option<DVector<f64>>,
}

impl Budget {
    /// The combined standard uncertainty of free parameter `c`.
    pub fn u(&self, c: usize) -> f64 {
        self.total[(c, c)].max(0.0).sqrt()
    }
}

/// The budget of `inp`'s fit. None where the fit's problem cannot be formed again.
pub fn budget(inp: &Inputs) -> Option<Budget> {
    let (problem, c) = responding(inp)?;
    let lin = problem.linearise(&inp.fit.params);
    let c = &c;
    // the response of the free parameters to shifts `dy(i)` of every pose
    let response = super::frame_uncertainty::response(&problem, &lin, c);
    // a random input of covariance factor columns `factor(i)` at each pose
    let random = |factor: &dyn Fn(usize) -> Vec<[f64; 6]>| -> DMatrix<f64> {
        let m = c.nrows();
        let mut out = DMatrix::zeros(m, m);
        for i in 0..inp.obs.len() {
            let jt = lin.jt.columns(6 * i, 6);
            for f in factor(i) {
                let a = c * (jt * DVector::from_row_slice(&problem.weigh_shift(i, f)));
                out += &a * a.transpose();
            }
        }
        out
    };
    let mut entries = point_entries(inp, &random);
    entries.push(scatter_entry(inp, c, &entries));
    let (temperature, correction) = expansion_entry(inp, &response, &mut entries);
    entries.push(refraction_entry(inp, &response));
    entries.push(frame_entry(inp, &response));
    let m = c.nrows();
    let total = entries.iter().filter_map(|e| e.covariance.as_ref()).fold(DMatrix::zeros(m, m), |a, b| a + b);
    Some(Budget { entries, total, temperature_c: temperature, correction_to_20c: correction })
}

/// Column `k` of a 3x3 factor, placed in the position rows.
fn position_column(f: &Matrix3<f64>, k: usize) -> [f64; 6] {
    [f[(0, k)], f[(1, k)], f[(2, k)], 0.0, 0.0, 0.0]
}

/// The random inputs of each point: the tracker's MPE and the SMR's centring where
/// `[tracker]` describes them, else the machine file's x y z sigmas; the averaging
/// spread of a tracker log; the tool axis's (or orientation's) sigmas.
fn point_entries(inp: &Inputs, random: &RandomInput) -> Vec<Entry> {
    let cols = |f: Matrix3<f64>| (0..3).map(|k| position_column(&f, k)).collect::<Vec<_>>();
    let mut out = Vec::new();
    match inp.instrument {
        Some(ins) => {
            let t = Vector3::from(ins.position_base_mm);
            let point = |i: usize| Vector3::new(inp.obs[i].y[0], inp.obs[i].y[1], inp.obs[i].y[2]);
            let mpe = &ins.mpe;
            out.push(Entry {
                name: "tracker",
                kind: "B",
                basis: format!(
                    "MPE ±({} µm + {} µm/m) along the beam, ±({} µm + {} µm/m) across it, {}, from the tracker at {:?} mm (base frame)",
                    mpe.distance_um, mpe.distance_um_per_m, mpe.transverse_um, mpe.transverse_um_per_m,
                    mpe.distribution.describe(), ins.position_base_mm.map(|v| (v * 1000.0).round() / 1000.0)
                ),
                input_u: None,
                covariance: Some(random(&|i| {
                    let s = mpe.point_covariance(&point(i), &t);
                    cols(nalgebra::Cholesky::new(s).map_or(Matrix3::zeros(), |c| c.l()))
                })),
            });
            out.push(match ins.smr_centring_um {
                Some(b) => {
                    let u = mpe.distribution.standard(b) / 1000.0;
                    Entry {
                        name: "smr_centring",
                        kind: "B",
                        basis: format!("±{b} µm, each point, every direction"),
                        input_u: Some((u, "mm")),
                        covariance: Some(random(&|_| cols(Matrix3::identity() * u))),
                    }
                }
                None => not_included("smr_centring", "no smr_centring_um in [tracker]"),
            });
        }
        None => {
            out.push(not_included(
                "tracker",
                "no [tracker] mpe for this session: the machine file's sigma stands for it",
            ));
            out.push(not_included("smr_centring", "no [tracker] smr_centring_um for this session"));
            out.push(Entry {
                name: "points_sigma",
                kind: "B",
                basis: format!("the machine file's (or --sigma) x y z sigmas {:?} mm, a priori", &inp.sigma[..3]),
                input_u: None,
                covariance: Some(random(&|_| {
                    cols(Matrix3::from_diagonal(&Vector3::new(inp.sigma[0], inp.sigma[1], inp.sigma[2])))
                })),
            });
        }
    }
    if inp.obs.iter().any(|o| o.std.is_some()) {
        out.push(Entry {
            name: "averaging",
            kind: "A",
            basis: "the spread of each point's tracker samples (its dwell window)".into(),
            input_u: None,
            covariance: Some(random(&|i| {
                let s = inp.obs[i].std.unwrap_or([0.0; 3]);
                cols(Matrix3::from_diagonal(&Vector3::new(s[0], s[1], s[2])))
            })),
        });
    } else {
        out.push(Entry {
            kind: "A",
            ..not_included("averaging", "each point is one reading (no tracker log's dwell window to average)")
        });
    }
    if crate::identify::axis_measured(&inp.sigma) {
        let rotation = inp.obs.first().is_some_and(|o| o.rot.is_some());
        out.push(Entry {
            name: if rotation { "orientation_sigma" } else { "tool_axis_sigma" },
            kind: "B",
            basis: format!("the machine file's i j k sigmas {:?} rad, a priori", &inp.sigma[3..]),
            input_u: None,
            covariance: Some(random(&|_| {
                (0..3)
                    .map(|k| {
                        let mut f = [0.0; 6];
                        f[3 + k] = inp.sigma[3 + k];
                        f
                    })
                    .collect()
            })),
        });
    }
    out
}

/// The problem whose rows the parameters answer to and its `(J'WJ)^-1`: the fit's
/// own for least squares; for a robust loss the problem weighed by the loss' final
/// weights (the IRLS solution's: `dθ = (J'W̃J)^-1 J'W̃ dy`), whose inverse is the
/// bread of the fit's sandwich, not the sandwich.
fn responding<'a>(inp: &Inputs<'a>) -> Option<(Problem<'a>, DMatrix<f64>)> {
    let problem = Problem::new(inp.machine, inp.obs, inp.fit.free.clone(), inp.sigma).ok()?;
    if inp.loss == crate::identify::robust::Loss::None {
        return Some((problem, inp.fit.covariance.clone()));
    }
    let lin = problem.linearise(&inp.fit.params);
    let w: Vec<f64> =
        (0..inp.obs.len()).map(|i| inp.loss.weight((lin.rw.rows(6 * i, 6).norm_squared() / 6.0).sqrt())).collect();
    let weighted = problem.with_pose_weights(w);
    let lw = weighted.linearise(&inp.fit.params);
    let bread = (&lw.jt * lw.jt.transpose()).try_inverse()?;
    Some((weighted, bread))
}

fn not_included(name: &'static str, why: &str) -> Entry {
    Entry { name, kind: "B", basis: format!("not included: {why}"), input_u: None, covariance: None }
}

/// The poses' scatter beyond the stated inputs: the part of the cluster sandwich
/// above the inputs' sum (its positive eigen-directions), Type A; where the reduced
/// chi2 says the poses scatter as the inputs state, nothing (the sandwich's own
/// sampling noise would only inflate U: simulated sessions covered 98.4 % at k = 2
/// with it, tests/uncertainty_coverage.rs).
fn scatter_entry(inp: &Inputs, c: &DMatrix<f64>, points: &[Entry]) -> Entry {
    if super::resample::scaled_std_factor(inp.fit) == 1.0 {
        let (lo, hi) = super::thresholds::CHI2_RANGE;
        return Entry {
            kind: "A",
            ..not_included(
                "scatter",
                &format!(
                    "the poses scatter as the inputs state (reduced chi2 {:.3}, within {lo}..{hi})",
                    inp.fit.reduced_chi2
                ),
            )
        };
    }
    let Some(k) = inp.cluster else {
        return Entry { kind: "A", ..not_included("scatter", "too few poses for the cluster sandwich") };
    };
    let stated = points.iter().filter_map(|e| e.covariance.as_ref()).fold(c * 0.0, |a, b| a + b);
    let d = k - stated;
    let e = nalgebra::SymmetricEigen::new((&d + d.transpose()) * 0.5);
    let clipped = e.eigenvalues.map(|v| v.max(0.0));
    let above = &e.eigenvectors * DMatrix::from_diagonal(&clipped) * e.eigenvectors.transpose();
    Entry {
        name: "scatter",
        kind: "A",
        basis: format!(
            "the poses' residual scatter beyond the inputs above (cluster sandwich over {} poses, reduced chi2 {:.3})",
            inp.obs.len(),
            inp.fit.reduced_chi2
        ),
        input_u: None,
        covariance: Some(above),
    }
}

/// The machine's expansion to the 20 °C of ISO 1: every point scaled about the base
/// origin by `α (T - 20)`, of standard uncertainty `expansion_u(T)`.
fn expansion_entry(inp: &Inputs, response: &Response, entries: &mut Vec<Entry>) -> (Option<f64>, Option<DVector<f64>>) {
    let logged: Vec<f64> = inp.env.iter().filter_map(|e| e.map(|e| e[0])).filter(|t| t.is_finite()).collect();
    let (t, from) = if !logged.is_empty() {
        (logged.iter().sum::<f64>() / logged.len() as f64, format!("the mean of {} logged temperatures", logged.len()))
    } else if let Some(t) = inp.settings.temperature_c {
        (t, "[uncertainty] temperature_c".to_string())
    } else {
        entries.push(not_included(
            "temperature",
            "no temperature logged or given: set [uncertainty] temperature_c (°C) for the expansion to 20 °C",
        ));
        return (None, None);
    };
    let u = inp.settings.expansion_u(t);
    let g = response(&|i| {
        let y = &inp.obs[i].y;
        [y[0], y[1], y[2], 0.0, 0.0, 0.0]
    });
    entries.push(Entry {
        name: "temperature",
        kind: "B",
        basis: format!(
            "expansion to 20 °C at {t:.2} °C ({from}): α {:.2e}/K ±{:.0} % (rectangular), u(T) {} K",
            inp.settings.alpha_per_k,
            inp.settings.alpha_bound_rel * 100.0,
            inp.settings.temperature_u_k
        ),
        input_u: Some((u, "1 (relative length)")),
        covariance: Some(&g * g.transpose() * (u * u)),
    });
    (Some(t), Some(&g * (-inp.settings.alpha_per_k * (t - 20.0))))
}

/// The air's refractive index behind every range: the points scaled about the
/// tracker by the index's uncertainty at the logged weather.
fn refraction_entry(inp: &Inputs, response: &Response) -> Entry {
    let Some(ins) = inp.instrument else {
        return not_included("refraction", "the tracker's position is not known (no [tracker] mpe)");
    };
    let weather: Vec<[f64; 3]> =
        inp.env.iter().filter_map(|e| *e).filter(|e| e.iter().all(|v| v.is_finite())).collect();
    if weather.is_empty() {
        return not_included("refraction", "no weather logged (a tracker log's temperature, pressure and humidity)");
    }
    let mean = |k: usize| weather.iter().map(|w| w[k]).sum::<f64>() / weather.len() as f64;
    let (t, p, h) = (mean(0), mean(1), mean(2));
    let u = inp.settings.refraction_u(p, t, h);
    let at = ins.position_base_mm;
    let g = response(&|i| {
        let y = &inp.obs[i].y;
        [y[0] - at[0], y[1] - at[1], y[2] - at[2], 0.0, 0.0, 0.0]
    });
    Entry {
        name: "refraction",
        kind: "B",
        basis: format!(
            "the refractive index at {p:.1} hPa, {t:.2} °C, {h:.0} % (NIST shop-floor formula): the station's u {} K, {} hPa, {} %",
            inp.settings.air_temperature_u_k, inp.settings.pressure_u_hpa, inp.settings.humidity_u_pct
        ),
        input_u: Some((u, "1 (relative range)")),
        covariance: Some(&g * g.transpose() * (u * u)),
    }
}

fn frame_entry(inp: &Inputs, response: &Response) -> Entry {
    match inp.frame {
        FrameShare::Lines(fu) => Entry {
            name: "frame",
            kind: "A",
            basis: "the base frame's registration: its lines' straightness over their strokes".into(),
            input_u: None,
            covariance: Some(super::frame_uncertainty::share(response, inp.obs, fu, inp.fit.free.len())),
        },
        FrameShare::InFit => Entry {
            basis: "in the entries above: the base frame is identified with the model".into(),
            ..not_included("frame", "")
        },
        FrameShare::Unknown => not_included("frame", "the frame's lines have too few points to estimate it"),
    }
}

#[cfg(test)]
#[path = "budget_tests.rs"]
mod tests;
