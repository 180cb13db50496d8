//! `meta plan`: the calibration poses to measure, chosen for the parameters' predicted
//! std, sequenced for a short session, written as an axes.csv that ingest and
//! `meta simulate --poses` read.

use super::{Outcome, parse_stroke};
use crate::error::DataError;
use crate::plan::{self, Criterion};
use std::path::{Path, PathBuf};

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum CriterionArg {
    /// The largest ratio of a parameter's predicted std to its target.
    Minimax,
    /// D-optimal: the largest determinant of the information.
    D,
    /// A-optimal: the smallest sum of the relative variances.
    A,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The machine: a built-in by name or a machine file.
    #[arg(long, default_value = "compound5")]
    pub machine: String,
    /// Identification poses to plan.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub poses: u32,
    /// Verification poses, drawn separately from the remaining candidates.
    #[arg(long, default_value_t = 20)]
    pub verify: usize,
    /// Candidate joint vectors (Halton points inside the strokes).
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u32).range(1..))]
    pub candidates: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Stroke of a joint for the candidates, NAME=LO:HI (default: the machine's
    /// `measure`, the half strokes).
    #[arg(long, value_parser = parse_stroke)]
    pub stroke: Vec<(String, f64, f64)>,
    #[arg(long, value_enum, default_value_t = CriterionArg::Minimax)]
    pub criterion: CriterionArg,
    /// Axis speed for the sequencing, NAME=SPEED (mm/s or deg/s; default 50 mm/s for a
    /// prismatic joint, 10 deg/s for a revolute one).
    #[arg(long, value_parser = parse_speed)]
    pub speed: Vec<(String, f64)>,
    /// Spindle retraction for P' written into plan.csv (mm), where the machine
    /// measures its tool axis.
    #[arg(long, default_value_t = 150.0)]
    pub retract: f64,
    /// Plan for positions only (an SMR, a table of TCPs): the tool axis is not measured.
    #[arg(long)]
    pub positions_only: bool,
    /// Output folder (plan.csv, plan.json).
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_speed(s: &str) -> Result<(String, f64), String> {
    let (name, v) = s.split_once('=').ok_or("expected NAME=SPEED, e.g. X=50")?;
    let v: f64 = v.trim().parse().map_err(|_| format!("speed `{v}` is not a number"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err(format!("speed {v} must be positive"));
    }
    Ok((name.trim().to_string(), v))
}

/// Poses that random candidates give, as the default target of the std: N random.
const RANDOM_REFERENCE: usize = 100;

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let machine = crate::machine::builtin::resolve(&args.machine, Path::new("."))?;
    let strokes = super::strokes(&machine, &args.stroke)?;
    let mut speeds: Vec<f64> = machine
        .joints
        .iter()
        .map(|j| if j.kind == crate::machine::JointKind::Prismatic { 50.0 } else { 10.0 })
        .collect();
    for (name, v) in &args.speed {
        let j = machine
            .joint_index(name)
            .ok_or_else(|| DataError(format!("--speed {name}=...: machine {} has no joint {name}", machine.name)))?;
        speeds[j] = *v;
    }
    let n = args.poses as usize;
    let count = args.candidates as usize;
    if n + args.verify > count {
        return Err(DataError(format!(
            "{n} poses and {} verify poses are more than the {count} candidates: raise --candidates",
            args.verify
        ))
        .into());
    }
    let cands = plan::halton(&strokes, count, (args.seed as usize).wrapping_mul(7919) % 1_000_000);
    let sigma = if args.positions_only { crate::identify::position_only(machine.sigma) } else { machine.sigma };
    let mut free = machine.identified();
    let mut held = Vec::new();
    if machine.auto_identify {
        // what the poses cannot determine is held, as the fit holds it (from the
        // first 500 candidates: the analysis only needs them to span the strokes)
        (free, held) = plan::auto_free(&machine, &free, sigma, &cands[..count.min(500)]);
    }
    let b = plan::blocks(&machine, &free, sigma, &cands)
        .ok_or_else(|| DataError(format!("machine {}: no parameter is identified", machine.name)))?;
    // the target: N random candidates' std (seeded), which a plan must beat
    let mut rng = crate::rng::stream(args.seed, crate::rng::streams::POSES);
    let mut pool: Vec<usize> = (0..count).collect();
    use rand::seq::SliceRandom;
    pool.shuffle(&mut rng);
    let random: Vec<usize> = pool[..RANDOM_REFERENCE.min(count)].to_vec();
    let names: Vec<String> = free.iter().map(|&i| machine.params[i].name.clone()).collect();
    let target = plan::predicted_std(&b, &random).ok_or_else(|| {
        DataError(format!(
            "{RANDOM_REFERENCE} random poses in these strokes cannot determine the {} identified parameters: widen the strokes or fix parameters in the machine file",
            names.len()
        ))
    })?;
    let criterion = match args.criterion {
        CriterionArg::Minimax => Criterion::Minimax,
        CriterionArg::D => Criterion::D,
        CriterionArg::A => Criterion::A,
    };
    let chosen = plan::choose(&b, n, &target, criterion, 3)
        .and_then(|p| plan::predicted_std(&b, &p.chosen).map(|s| (p, s)))
        .ok_or_else(|| {
            DataError(format!(
                "{n} poses cannot determine the {} identified parameters of {}: plan more poses",
                names.len(),
                machine.name
            ))
        })?;
    let (p, planned_std) = chosen;
    let same_n_random: Vec<usize> = pool[..n].to_vec();
    let random_std = plan::predicted_std(&b, &same_n_random);
    // verify poses: the next random candidates not chosen
    let verify: Vec<usize> = pool.iter().copied().filter(|i| !p.chosen.contains(i)).take(args.verify).collect();
    let qs: Vec<Vec<f64>> = p.chosen.iter().map(|&i| cands[i].clone()).collect();
    let order = plan::sequence::sequence(&qs, &speeds);
    let planned_time = plan::sequence::travel_time(&qs, &order, &speeds);
    let given_time = plan::sequence::travel_time(&qs, &(0..qs.len()).collect::<Vec<_>>(), &speeds);
    let axis = crate::identify::axis_measured(&sigma);
    let mut csv = String::from("pose");
    for j in &machine.joints {
        csv += &format!(",{}[{}]", j.name, j.kind.unit().as_str());
    }
    csv += ",retract[mm],set\n";
    let retract = if axis { format!("{:.4}", args.retract) } else { String::new() };
    for (k, &o) in order.iter().enumerate() {
        let values: Vec<String> = qs[o].iter().map(|v| format!("{v:.4}")).collect();
        csv += &format!("P{:03},{},{retract},identify\n", k + 1, values.join(","));
    }
    for (k, &i) in verify.iter().enumerate() {
        let values: Vec<String> = cands[i].iter().map(|v| format!("{v:.4}")).collect();
        csv += &format!("V{:03},{},{retract},verify\n", k + 1, values.join(","));
    }
    let ratio = |s: &[f64]| s.iter().zip(&target).map(|(a, t)| a / t).fold(0.0, f64::max);
    let json = serde_json::json!({
        "machine": machine.name,
        "criterion": format!("{criterion:?}").to_lowercase(),
        "poses": n,
        "verify": verify.len(),
        "candidates": count,
        "seed": args.seed,
        "target": format!("the predicted std of {RANDOM_REFERENCE} random candidates"),
        "parameters": names,
        "held": held,
        "positions_only": args.positions_only,
        "target_std": target,
        "planned_std": planned_std,
        "random_std": random_std,
        "planned_max_ratio": ratio(&planned_std),
        "random_max_ratio": random_std.as_deref().map(ratio),
        "planned_indices": plan::indices(&b, &p.chosen),
        "random_indices": plan::indices(&b, &same_n_random),
        "exchanges": p.exchanges,
        "travel_time_s": planned_time,
        "travel_time_unsequenced_s": given_time,
    });
    std::fs::create_dir_all(&args.out)?;
    crate::atomic::write(&args.out.join("plan.csv"), csv.as_bytes())?;
    crate::atomic::write(&args.out.join("plan.json"), serde_json::to_string_pretty(&json)?.as_bytes())?;
    println!(
        "planned {n} poses of {} ({:?}, {count} candidates): every parameter's predicted std at most {:.3} of {RANDOM_REFERENCE} random poses' ({n} random: {})",
        machine.name,
        criterion,
        ratio(&planned_std),
        random_std.as_deref().map_or("not determined".to_string(), |s| format!("{:.3}", ratio(s)))
    );
    if !held.is_empty() {
        println!("identify = \"auto\": {} held at nominal, which these strokes cannot separate", held.join(", "));
    }
    println!("sequenced: axis travel {planned_time:.0} s, against {given_time:.0} s in the order chosen");
    println!("wrote plan.csv ({n} identify + {} verify poses) and plan.json to {}", verify.len(), args.out.display());
    Ok(Outcome::Done)
}
