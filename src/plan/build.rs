//! A whole plan from a request, as `meta plan` and a `mode = "plan"` pipeline make it:
//! candidates, what they identify, the target, the choice (of N poses, or of the
//! fewest that meet the target), verify poses, the order of measurement, the
//! observability indices, and the curve of the criterion against the number of poses.

use super::{Criterion, Indices};
use crate::machine::{JointKind, Machine, Sigma};
use rand::seq::SliceRandom;

/// What the predicted stds are held against.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// `ratio` times the predicted std of `poses` random candidates (drawn with the
    /// plan's seed).
    Random { poses: usize, ratio: f64 },
    /// A std per named parameter, in its unit; parameters not named have none.
    Std(Vec<(String, f64)>),
}

impl Default for Target {
    fn default() -> Self {
        Target::Random { poses: 100, ratio: 1.0 }
    }
}

/// A target file (`--target-std`, a pipeline's `[plan] target_std`), TOML:
/// `[std]` with a std per parameter (mm or deg), or `ratio` and `random` (the ratio
/// to the predicted std of that many random poses).
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetFile {
    #[serde(default)]
    std: Option<std::collections::BTreeMap<String, f64>>,
    ratio: Option<f64>,
    random: Option<usize>,
}

impl Target {
    pub fn parse(text: &str, path: &std::path::Path) -> Result<Target, PlanError> {
        let bad = |why: String| PlanError::TargetFile { path: path.display().to_string(), why };
        let f: TargetFile = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        match (f.std, f.ratio, f.random) {
            (Some(std), None, None) => {
                if std.is_empty() {
                    return Err(bad("[std] names no parameter".into()));
                }
                if let Some((n, v)) = std.iter().find(|(_, v)| !(**v > 0.0 && v.is_finite())) {
                    return Err(bad(format!("the std of {n} is {v}: give a positive std in its unit")));
                }
                Ok(Target::Std(std.into_iter().collect()))
            }
            (None, ratio, random) if ratio.is_some() || random.is_some() => {
                let ratio = ratio.unwrap_or(1.0);
                let poses = random.unwrap_or(100);
                if !(ratio > 0.0 && ratio.is_finite()) || poses == 0 {
                    return Err(bad(format!("ratio {ratio} and random {poses} must be positive")));
                }
                Ok(Target::Random { poses, ratio })
            }
            _ => Err(bad(
                "give either [std] (a std per parameter) or ratio and random (a ratio to random poses), not both"
                    .into(),
            )),
        }
    }
}

/// What to plan.
#[derive(Debug, Clone)]
pub struct Request {
    /// Joint strokes the candidates are drawn in (chain order).
    pub strokes: Vec<(f64, f64)>,
    /// Axis speeds for the sequencing (mm/s, deg/s; chain order).
    pub speeds: Vec<f64>,
    /// Identification poses; None: the fewest that meet the target.
    pub poses: Option<usize>,
    pub verify: usize,
    pub candidates: usize,
    pub seed: u64,
    pub criterion: Criterion,
    pub positions_only: bool,
    pub target: Target,
    /// The spindle retraction of P' (mm): the tool axis' noise depends on it.
    pub retract: f64,
    /// P' is reached by the linear axes (plan.nc), so only candidates whose
    /// retraction stays in the axes' ranges are used.
    pub linear_retraction: bool,
}

/// One point of the curve that answers "how many poses?".
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CurvePoint {
    pub poses: usize,
    /// The largest predicted std over its target: the greedy D-optimal sequence's
    /// first `poses`, and the first `poses` random candidates.
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub planned: f64,
    #[serde(deserialize_with = "crate::dataset::json::f64_or_nan")]
    pub random: f64,
}

/// A plan with everything its files and report show.
#[derive(Debug, Clone)]
pub struct Built {
    pub machine: String,
    pub criterion: Criterion,
    pub candidates: usize,
    /// Candidates dropped because P' by the linear axes leaves a range.
    pub unreachable: usize,
    pub seed: u64,
    pub positions_only: bool,
    /// Parameters the plan identifies, and those `identify = "auto"` holds.
    pub names: Vec<String>,
    pub held: Vec<String>,
    /// How the target was set, in words, and the std it asks per parameter
    /// (infinite where none).
    pub target: String,
    pub target_std: Vec<f64>,
    pub planned_std: Vec<f64>,
    /// The same number of random candidates (None where they determine nothing).
    pub random_std: Option<Vec<f64>>,
    pub planned_max_ratio: f64,
    pub random_max_ratio: Option<f64>,
    /// What the values will scatter by, with the tips' noise (`tip_noise`): the
    /// sandwich std of the plan and of as many random poses, the target on the same
    /// footing (the random reference's sandwich std, or the given std), the largest
    /// ratios.
    pub scatter_std: Option<Vec<f64>>,
    pub scatter_random_std: Option<Vec<f64>>,
    pub scatter_target: Vec<f64>,
    pub scatter_max_ratio: Option<f64>,
    pub scatter_random_max_ratio: Option<f64>,
    pub planned_indices: Indices,
    pub random_indices: Indices,
    pub exchanges: usize,
    /// Joint vectors of the identify poses, in the order of measurement, and of the
    /// verify poses.
    pub identify: Vec<Vec<f64>>,
    pub verify: Vec<Vec<f64>>,
    pub travel_time_s: f64,
    pub travel_time_unsequenced_s: f64,
    pub curve: Vec<CurvePoint>,
    /// The search for the fewest poses: (poses, largest ratio) of each plan tried.
    pub search: Vec<(usize, f64)>,
}

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{poses} poses and {verify} verify poses are more than the {candidates} candidates: raise --candidates")]
    TooManyPoses { poses: usize, verify: usize, candidates: usize },
    #[error("machine {0}: no parameter is identified: mark parameters `identify = true` in the machine file")]
    NothingIdentified(String),
    #[error("the candidates cannot identify every parameter of {machine}: {why}")]
    NotIdentifiable { machine: String, why: String },
    #[error(
        "{poses} random poses in these strokes cannot determine the {params} identified parameters: widen the strokes or fix parameters in the machine file"
    )]
    RandomUndetermined { poses: usize, params: usize },
    #[error("{poses} poses cannot determine the {params} identified parameters of {machine}: plan more poses")]
    Undetermined { poses: usize, params: usize, machine: String },
    #[error(
        "none of the {candidates} candidates can be measured by plan.nc: each one's retraction of {retract} mm for P' by the linear axes leaves an axis' range; lower --retract, move the strokes away from the range ends, or leave out --nc"
    )]
    NoCandidates { candidates: usize, retract: f64 },
    #[error("target file {path}: {why}")]
    TargetFile { path: String, why: String },
    #[error(
        "the target is the std of {random} random poses, more than the {candidates} candidates to draw them from: raise --candidates or lower `random`"
    )]
    RandomBeyondCandidates { random: usize, candidates: usize },
    #[error("the target names {name}, which {machine} does not identify{held}: name one of {names}")]
    TargetParameter { name: String, machine: String, held: String, names: String },
    #[error(
        "no plan of up to {most} poses meets the target: {most} give {best:.3} times the target std of {worst}, and all {candidates} candidates together {all:.3}; relax the target, widen the strokes or add candidates"
    )]
    Unreachable { most: usize, best: f64, worst: String, candidates: usize, all: f64 },
}

impl crate::error::Classified for PlanError {
    fn kind(&self) -> crate::error::Kind {
        match self {
            PlanError::TooManyPoses { .. }
            | PlanError::NothingIdentified(_)
            | PlanError::NotIdentifiable { .. }
            | PlanError::RandomUndetermined { .. }
            | PlanError::Undetermined { .. }
            | PlanError::NoCandidates { .. }
            | PlanError::TargetFile { .. }
            | PlanError::RandomBeyondCandidates { .. }
            | PlanError::TargetParameter { .. }
            | PlanError::Unreachable { .. } => crate::error::Kind::Data,
        }
    }
}

/// Defaults of `meta plan` and a pipeline's `[plan]`: verify poses, candidates, the
/// spindle retraction of P' (mm), the dwell at each pose in plan.nc (s).
pub const DEFAULT_VERIFY: usize = 20;
pub const DEFAULT_CANDIDATES: usize = 10_000;
pub const DEFAULT_RETRACT_MM: f64 = 150.0;
pub const DEFAULT_DWELL_S: f64 = 3.0;

/// Exchange passes after the greedy start.
const PASSES: usize = 3;

/// The plan of `req` for `machine`.
// Long: the steps share the candidates' blocks, the random pool and the targets, and
// each is a call already.
pub fn build(machine: &Machine, req: &Request) -> Result<Built, PlanError> {
    let sigma = if req.positions_only { crate::identify::position_only(machine.sigma) } else { machine.sigma };
    let (cands, count, unreachable) = candidates(machine, req, sigma)?;
    // what the poses cannot determine is held, as the fit holds it; the analysis only
    // needs candidates that span the strokes, 500 of them
    let probe = &cands[..count.min(500)];
    let (free, held) = super::identified_free(machine, &machine.identified(), sigma, probe, machine.identify.holds())
        .map_err(|why| PlanError::NotIdentifiable { machine: machine.name.clone(), why })?;
    if free.is_empty() {
        return Err(PlanError::NothingIdentified(machine.name.clone()));
    }
    let b = super::blocks(machine, &free, sigma, &cands).ok_or(PlanError::NothingIdentified(machine.name.clone()))?;
    let names: Vec<String> = free.iter().map(|&i| machine.params[i].name.clone()).collect();
    // the random order of the candidates: the random reference, the verify poses
    let mut rng = crate::rng::stream(req.seed, crate::rng::streams::POSES);
    let mut pool: Vec<usize> = (0..count).collect();
    pool.shuffle(&mut rng);
    // the plan works on the paper's covariance (J'WJ)^-1 with the machine's sigmas, the
    // fit's `std`; what the values will scatter by, with the tips' noise (the sandwich,
    // the fit's `std_cluster`), is told beside it
    let noise = super::tip_noise(machine, sigma, &cands, req.retract);
    let reference_poses = match req.target {
        Target::Random { poses, .. } => poses,
        Target::Std(_) => 100,
    };
    if reference_poses > pool.len() {
        return Err(PlanError::RandomBeyondCandidates { random: reference_poses, candidates: pool.len() });
    }
    let reference: Vec<usize> = pool[..reference_poses].to_vec();
    let undetermined = || PlanError::RandomUndetermined { poses: reference_poses, params: names.len() };
    let info_reference = super::predicted_std(&b, &reference).ok_or_else(undetermined)?;
    let scatter_reference = super::sandwich_std(&b, &noise, &reference).ok_or_else(undetermined)?;
    let (target_std, target) = target_std(machine, &names, &held, &info_reference, &req.target)?;
    let scatter_target = match &req.target {
        Target::Random { ratio, .. } => scatter_reference.iter().map(|v| v * ratio).collect(),
        Target::Std(_) => target_std.clone(),
    };
    let ratio_of = |chosen: &[usize]| super::max_ratio(&b, chosen, &target_std);
    let most = count - req.verify;
    let rows = if crate::identify::axis_measured(&sigma) { 6 } else { 3 };
    let fewest_determined = names.len().div_ceil(rows);
    // one greedy sequence for the plan's start and the curve (twice the poses)
    let curve_last = |n: usize| (2 * n.max(fewest_determined)).max(20).min(most);
    let mut sequence = req.poses.and_then(|n| super::greedy(&b, curve_last(n)));
    let (plan, search) = match req.poses {
        Some(n) => (
            sequence
                .as_ref()
                .filter(|g| g.len() >= n)
                .and_then(|g| super::choose_from(&b, g[..n].to_vec(), &target_std, req.criterion, PASSES))
                .ok_or(PlanError::Undetermined { poses: n, params: names.len(), machine: machine.name.clone() })?,
            Vec::new(),
        ),
        None => fewest(&b, &target_std, &ratio_of, req.criterion, fewest_determined, most, &names)?,
    };
    let planned_std = super::predicted_std(&b, &plan.chosen).ok_or(PlanError::Undetermined {
        poses: plan.chosen.len(),
        params: names.len(),
        machine: machine.name.clone(),
    })?;
    let n = plan.chosen.len();
    let same_n_random: Vec<usize> = pool[..n].to_vec();
    let random_std = super::predicted_std(&b, &same_n_random);
    let scatter_std = super::sandwich_std(&b, &noise, &plan.chosen);
    let scatter_random_std = super::sandwich_std(&b, &noise, &same_n_random);
    let verify: Vec<usize> = pool.iter().copied().filter(|i| !plan.chosen.contains(i)).take(req.verify).collect();
    let qs: Vec<Vec<f64>> = plan.chosen.iter().map(|&i| cands[i].clone()).collect();
    let order = super::sequence::sequence(&qs, &req.speeds);
    let travel_time_s = super::sequence::travel_time(&qs, &order, &req.speeds);
    let travel_time_unsequenced_s = super::sequence::travel_time(&qs, &(0..n).collect::<Vec<_>>(), &req.speeds);
    if sequence.is_none() {
        sequence = super::greedy(&b, curve_last(n));
    }
    let curve = sequence.map_or_else(Vec::new, |g| curve(&g, &pool, &ratio_of, n));
    Ok(Built {
        machine: machine.name.clone(),
        criterion: req.criterion,
        candidates: cands.len(),
        unreachable,
        seed: req.seed,
        positions_only: req.positions_only,
        planned_max_ratio: super::worst_ratio(&planned_std, &target_std),
        random_max_ratio: random_std.as_deref().map(|s| super::worst_ratio(s, &target_std)),
        scatter_max_ratio: scatter_std.as_deref().map(|s| super::worst_ratio(s, &scatter_target)),
        scatter_random_max_ratio: scatter_random_std.as_deref().map(|s| super::worst_ratio(s, &scatter_target)),
        scatter_std,
        scatter_random_std,
        scatter_target,
        planned_indices: super::indices(&b, &plan.chosen),
        random_indices: super::indices(&b, &same_n_random),
        names,
        held,
        target,
        target_std,
        planned_std,
        random_std,
        exchanges: plan.exchanges,
        identify: order.iter().map(|&o| qs[o].clone()).collect(),
        verify: verify.iter().map(|&i| cands[i].clone()).collect(),
        travel_time_s,
        travel_time_unsequenced_s,
        curve,
        search,
    })
}

/// The candidate poses: Halton points of the strokes, then a grid of their ends and
/// middles, less those whose P' a linear retraction takes out of range; how many are
/// Halton points (the random reference and verify poses are drawn from those), and
/// how many were dropped. Refused when too few are left for the poses asked.
fn candidates(machine: &Machine, req: &Request, sigma: Sigma) -> Result<(Vec<Vec<f64>>, usize, usize), PlanError> {
    // Halton points fill the strokes; the grid of their ends and middles adds what
    // optimal designs favour, the boundary (compound5, 60 poses: 1.009 of the target
    // from Halton points alone, 0.98 with the grid)
    let halton = super::halton(&req.strokes, req.candidates, (req.seed as usize).wrapping_mul(7919) % 1_000_000);
    let ranges: Vec<(f64, f64)> = machine.joints.iter().map(|j| j.range).collect();
    let grid = super::stroke_grid(&req.strokes, &ranges, req.candidates);
    // the spindle retracts inward for P' by itself (the paper's way, by hand); a
    // program that retracts with the linear axes (plan.nc) must keep P' in their
    // ranges, so a candidate whose retraction leaves one is dropped
    let retract = (req.linear_retraction && crate::identify::axis_measured(&sigma)).then_some(req.retract);
    let chain = crate::kinematics::Chain::new(machine, &machine.nominal());
    let reachable = |q: &Vec<f64>| match retract.and_then(|r| super::retracted(machine, &chain, q, r)) {
        Some(back) => back.iter().zip(&ranges).all(|(v, (lo, hi))| (*lo..=*hi).contains(v)),
        None => true,
    };
    let generated = halton.len() + grid.len();
    let mut cands: Vec<Vec<f64>> = halton.into_iter().filter(reachable).collect();
    let count = cands.len();
    cands.extend(grid.into_iter().filter(reachable));
    let unreachable = generated - cands.len();
    if count == 0 {
        return Err(PlanError::NoCandidates { candidates: req.candidates, retract: req.retract });
    }
    if let Some(n) = req.poses
        && n + req.verify > count
    {
        return Err(PlanError::TooManyPoses { poses: n, verify: req.verify, candidates: count });
    }
    if req.verify >= count {
        return Err(PlanError::TooManyPoses { poses: 0, verify: req.verify, candidates: count });
    }
    Ok((cands, count, unreachable))
}

/// The target std per parameter and how it was set, in words.
fn target_std(
    machine: &Machine,
    names: &[String],
    held: &[String],
    reference: &[f64],
    target: &Target,
) -> Result<(Vec<f64>, String), PlanError> {
    match target {
        Target::Random { poses, ratio } => {
            let s = reference;
            let words = if *ratio == 1.0 {
                format!("the predicted std of {poses} random candidates")
            } else {
                format!("{ratio} times the predicted std of {poses} random candidates")
            };
            Ok((s.iter().map(|v| v * ratio).collect(), words))
        }
        Target::Std(given) => {
            let mut t = vec![f64::INFINITY; names.len()];
            for (name, v) in given {
                let Some(c) = names.iter().position(|n| n == name) else {
                    let held = if held.contains(name) {
                        " (identify = \"auto\" holds it: these poses cannot separate it)".to_string()
                    } else {
                        String::new()
                    };
                    return Err(PlanError::TargetParameter {
                        name: name.clone(),
                        machine: machine.name.clone(),
                        held,
                        names: names.join(", "),
                    });
                };
                t[c] = *v;
            }
            let units: Vec<String> = given
                .iter()
                .map(|(n, v)| {
                    let unit = machine.params.iter().find(|p| &p.name == n).map_or("", |p| p.unit.as_str());
                    format!("{n} {v} {unit}")
                })
                .collect();
            Ok((t, format!("a std per parameter: {}", units.join(", "))))
        }
    }
}

/// The fewest poses whose plan meets the target (largest ratio at most 1): doubling
/// from the fewest that determine the parameters, then bisection. The criterion does
/// not fall strictly with N for an exchange heuristic, so this is the fewest found.
fn fewest(
    b: &[nalgebra::DMatrix<f64>],
    target: &[f64],
    ratio_of: &dyn Fn(&[usize]) -> f64,
    criterion: Criterion,
    least: usize,
    most: usize,
    names: &[String],
) -> Result<(super::Plan, Vec<(usize, f64)>), PlanError> {
    let all: Vec<usize> = (0..b.len()).collect();
    let all_ratio = ratio_of(&all);
    let mut search = Vec::new();
    let mut tried: Vec<(usize, super::Plan, f64)> = Vec::new();
    let mut attempt = |n: usize, search: &mut Vec<(usize, f64)>| -> Option<(super::Plan, f64)> {
        if let Some((_, p, r)) = tried.iter().find(|t| t.0 == n) {
            return Some((p.clone(), *r));
        }
        let p = super::choose(b, n, target, criterion, PASSES)?;
        let r = ratio_of(&p.chosen);
        search.push((n, r));
        tried.push((n, p.clone(), r));
        Some((p, r))
    };
    let unreachable = |n: usize, r: f64, plan: Option<&super::Plan>| {
        let worst = plan
            .and_then(|p| super::predicted_std(b, &p.chosen))
            .and_then(|s| {
                (0..s.len())
                    .max_by(|&i, &j| (s[i] / target[i]).total_cmp(&(s[j] / target[j])))
                    .map(|i| names[i].clone())
            })
            .unwrap_or_default();
        PlanError::Unreachable { most: n, best: r, worst, candidates: b.len(), all: all_ratio }
    };
    let (mut lo, mut hi) = (least.saturating_sub(1), least.max(10).min(most));
    loop {
        let (plan, r) = attempt(hi, &mut search).ok_or_else(|| unreachable(hi, f64::INFINITY, None))?;
        if r <= 1.0 {
            break;
        }
        if hi == most || all_ratio > 1.0 {
            return Err(unreachable(hi, r, Some(&plan)));
        }
        lo = hi;
        hi = (2 * hi).min(most);
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        match attempt(mid, &mut search) {
            Some((_, r)) if r <= 1.0 => hi = mid,
            _ => lo = mid,
        }
    }
    let (plan, _) = attempt(hi, &mut search).ok_or_else(|| unreachable(hi, f64::INFINITY, None))?;
    search.sort_by_key(|s| s.0);
    Ok((plan, search))
}

/// The criterion against the number of poses, up to the length of the greedy
/// D-optimal sequence `greedy` (twice the plan's): the sequence's first k poses, and
/// the first k of the random order.
fn curve(greedy: &[usize], pool: &[usize], ratio_of: &dyn Fn(&[usize]) -> f64, n: usize) -> Vec<CurvePoint> {
    let last = greedy.len().min(pool.len());
    let step = (last / 24).max(1);
    let points: Vec<usize> = (1..=last).filter(|k| k % step == 0 || *k == n).collect();
    points
        .into_iter()
        .filter_map(|k| {
            let planned = ratio_of(&greedy[..k]);
            let random = ratio_of(&pool[..k]);
            (planned.is_finite() || random.is_finite()).then_some(CurvePoint { poses: k, planned, random })
        })
        .collect()
}

/// The default axis speeds: 50 mm/s for a prismatic joint, 10 deg/s for a revolute one.
pub fn default_speeds(machine: &Machine) -> Vec<f64> {
    machine.joints.iter().map(|j| if j.kind == JointKind::Prismatic { 50.0 } else { 10.0 }).collect()
}
