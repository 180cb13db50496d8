//! `meta plan`: the calibration poses to measure, chosen for the parameters' predicted
//! std, sequenced for a short session, written as an axes.csv that ingest and
//! `meta simulate --poses` read.

use super::{Outcome, parse_stroke};
use crate::error::DataError;
use crate::plan::Criterion;
use crate::plan::build::{self, Built, Request, Target};
use crate::plan::output;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The machine: a built-in by name or a machine file.
    #[arg(long, default_value = "compound5")]
    pub machine: String,
    /// Identification poses to plan (with --target-std: leave out to find the fewest).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), required_unless_present_any = ["target_std", "iso9283", "iso230_2"])]
    pub poses: Option<u32>,
    /// The std to reach, a TOML file: `[std]` with a std per parameter (mm or deg), or
    /// `ratio` and `random` (a ratio to the predicted std of that many random poses).
    /// Without --poses, the fewest poses that meet it are planned.
    #[arg(long)]
    pub target_std: Option<PathBuf>,
    /// Verification poses, drawn separately from the remaining candidates.
    #[arg(long, default_value_t = build::DEFAULT_VERIFY)]
    pub verify: usize,
    /// Candidate joint vectors (Halton points inside the strokes).
    #[arg(long, default_value_t = build::DEFAULT_CANDIDATES as u32, value_parser = clap::value_parser!(u32).range(1..))]
    pub candidates: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Stroke of a joint for the candidates, NAME=LO:HI (default: the machine's
    /// `measure`, the half strokes).
    #[arg(long, value_parser = parse_stroke)]
    pub stroke: Vec<(String, f64, f64)>,
    #[arg(long, value_enum, default_value_t = Criterion::Minimax)]
    pub criterion: Criterion,
    /// Axis speed for the sequencing, NAME=SPEED (mm/s or deg/s; default 50 mm/s for a
    /// prismatic joint, 10 deg/s for a revolute one).
    #[arg(long, value_parser = parse_speed)]
    pub speed: Vec<(String, f64)>,
    /// Spindle retraction for P' written into plan.csv (mm), where the machine
    /// measures its tool axis.
    #[arg(long, default_value_t = build::DEFAULT_RETRACT_MM, value_parser = positive)]
    pub retract: f64,
    /// Plan for positions only (an SMR, a table of TCPs): the tool axis is not measured.
    #[arg(long)]
    pub positions_only: bool,
    /// Also write plan.nc, the G-code program (joints named X, Y, Z, A, B, C, ...),
    /// its moves in machine coordinates.
    #[arg(long)]
    pub nc: bool,
    /// plan.nc's dialect: machine-coordinate moves and the dwell in the control's own
    /// words and unit.
    #[arg(long, value_enum, default_value_t = crate::nc::Dialect::Linuxcnc, requires = "nc")]
    pub nc_dialect: crate::nc::Dialect,
    /// Dwell at each pose in plan.nc for the tracker (s).
    #[arg(long, default_value_t = build::DEFAULT_DWELL_S, value_parser = dwell)]
    pub dwell: f64,
    #[command(flatten)]
    pub iso: super::IsoFlags,
    /// Output folder (plan.csv, plan.parquet, plan.json, plan.nc; iso9283.csv,
    /// iso230-2-AXIS.csv for the test poses).
    #[arg(long)]
    pub out: PathBuf,
}

fn positive(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err(format!("{v} must be positive"));
    }
    Ok(v)
}

/// A dwell of at least 1 ms (Fanuc's unit).
fn dwell(s: &str) -> Result<f64, String> {
    let v = positive(s)?;
    if v < 1e-3 {
        return Err(format!("{v} s is below the 1 ms a control's dwell can say"));
    }
    Ok(v)
}

fn parse_speed(s: &str) -> Result<(String, f64), String> {
    let (name, v) = s.split_once('=').ok_or("expected NAME=SPEED, e.g. X=50")?;
    let v: f64 = v.trim().parse().map_err(|_| format!("speed `{v}` is not a number"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err(format!("speed {v} must be positive"));
    }
    Ok((name.trim().to_string(), v))
}

/// The plan of `args`, built, written and told.
pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let machine = crate::machine::builtin::resolve(&args.machine, Path::new("."))?;
    let settings = Settings {
        stroke: args.stroke.clone(),
        speed: args.speed.clone(),
        poses: args.poses.map(|n| n as usize),
        target_std: args.target_std.clone(),
        verify: args.verify,
        candidates: args.candidates as usize,
        seed: args.seed,
        criterion: args.criterion,
        positions_only: args.positions_only,
        retract: args.retract,
        nc: args.nc.then_some(NcSettings { dwell_s: args.dwell, dialect: args.nc_dialect }),
    };
    if args.iso.any() {
        for line in write_tests(&machine, &args.iso, &args.stroke, args.seed, &args.out, &settings)? {
            say!("{line}");
        }
        if settings.poses.is_none() && settings.target_std.is_none() {
            return Ok(Outcome::Done);
        }
    }
    for line in execute(&machine, &settings, &args.out)? {
        say!("{line}");
    }
    Ok(Outcome::Done)
}

/// The standards' test poses as axis logs (`set` verify) in `out`; what to tell.
fn write_tests(
    machine: &crate::machine::Machine,
    iso: &super::IsoFlags,
    stroke: &[(String, f64, f64)],
    seed: u64,
    out: &Path,
    settings: &Settings,
) -> anyhow::Result<Vec<String>> {
    let strokes = super::strokes(machine, stroke)?;
    let axis = !settings.positions_only && crate::identify::axis_measured(&machine.sigma);
    let mut said = Vec::new();
    for (name, poses) in iso.poses(machine, &strokes, seed)? {
        let rows: Vec<crate::simulate::AxisRow> = poses
            .into_iter()
            .map(|(id, q)| crate::simulate::AxisRow {
                id,
                q,
                retract: axis.then_some(settings.retract),
                set: Some(crate::dataset::Set::Verify),
            })
            .collect();
        let path = out.join(&name);
        crate::atomic::write(&path, &crate::simulate::sa_writer::axes_csv(machine, &rows))?;
        said.push(format!(
            "wrote {} test poses to {} (held for verification; measure them with the calibration's poses, or append them to its axis log)",
            rows.len(),
            path.display()
        ));
    }
    Ok(said)
}

/// A plan's settings, from the flags or a pipeline's `[plan]`.
#[derive(Debug, Clone)]
pub struct Settings {
    pub stroke: Vec<(String, f64, f64)>,
    pub speed: Vec<(String, f64)>,
    pub poses: Option<usize>,
    pub target_std: Option<PathBuf>,
    pub verify: usize,
    pub candidates: usize,
    pub seed: u64,
    pub criterion: Criterion,
    pub positions_only: bool,
    pub retract: f64,
    pub nc: Option<NcSettings>,
}

/// Plans with `settings`, writes the plan into `out`; returns what to tell the user.
pub fn execute(machine: &crate::machine::Machine, settings: &Settings, out: &Path) -> anyhow::Result<Vec<String>> {
    if settings.nc.is_some() {
        // before planning: the plan with --nc keeps only poses its program can retract
        crate::plan::output::nc_axes(machine)?;
    }
    let target = match &settings.target_std {
        Some(path) => {
            let text = crate::text::read(path).map_err(|e| DataError(format!("--target-std: {e}")))?;
            Target::parse(&text, path)?
        }
        None => Target::default(),
    };
    let mut speeds = build::default_speeds(machine);
    for (name, v) in &settings.speed {
        let j = machine
            .joint_index(name)
            .ok_or_else(|| DataError(format!("speed {name}=...: machine {} has no joint {name}", machine.name)))?;
        if !(*v > 0.0 && v.is_finite()) {
            return Err(DataError(format!("speed {name}={v}: give a positive speed")).into());
        }
        speeds[j] = *v;
    }
    let req = Request {
        strokes: super::strokes(machine, &settings.stroke)?,
        speeds,
        poses: settings.poses,
        verify: settings.verify,
        candidates: settings.candidates,
        seed: settings.seed,
        criterion: settings.criterion,
        positions_only: settings.positions_only,
        target,
        retract: settings.retract,
        linear_retraction: settings.nc.is_some(),
    };
    let built = build::build(machine, &req)?;
    let files = write(out, machine, &req, &built, settings.retract, settings.nc)?;
    Ok(summary(&built, &req, &files, out))
}

/// plan.nc's settings.
#[derive(Debug, Clone, Copy)]
pub struct NcSettings {
    pub dwell_s: f64,
    pub dialect: crate::nc::Dialect,
}

/// Writes the plan's files into `out`; returns their names.
pub fn write(
    out: &Path,
    machine: &crate::machine::Machine,
    req: &Request,
    built: &Built,
    retract: f64,
    nc: Option<NcSettings>,
) -> anyhow::Result<Vec<&'static str>> {
    let axis = !req.positions_only && crate::identify::axis_measured(&machine.sigma);
    let rows = output::rows(built, axis.then_some(retract));
    let program = match nc {
        Some(n) => {
            let header = format!(
                "meta plan: {}, {} identify + {} verify poses, seed {}",
                built.machine,
                built.identify.len(),
                built.verify.len(),
                built.seed
            );
            Some(output::nc(machine, &rows, &req.speeds, n.dwell_s, n.dialect, &header)?)
        }
        None => None,
    };
    let json = output::PlanJson::of(built, built.verify.len(), req.poses);
    output::write(out, machine, &rows, &json, program.as_deref())
        .map_err(|e| e.context(format!("writing the plan to {}", out.display())))?;
    let mut files = vec!["plan.csv", "plan.parquet", "plan.json"];
    if program.is_some() {
        files.push("plan.nc");
    }
    Ok(files)
}

/// What a plan tells its user.
pub fn summary(built: &Built, req: &Request, files: &[&str], out: &Path) -> Vec<String> {
    let n = built.identify.len();
    let mut lines = Vec::new();
    if let Some((_, r)) = built.search.iter().find(|s| s.0 == n)
        && req.poses.is_none()
    {
        lines.push(format!(
            "the fewest poses that meet the target ({}): {n}, at {r:.3} of it ({} plans tried)",
            built.target,
            built.search.len()
        ));
    }
    lines.push(format!(
        "planned {n} poses of {} ({:?}, {} candidates): every parameter's predicted std at most {:.3} of the target ({}; {n} random: {})",
        built.machine,
        built.criterion,
        built.candidates,
        built.planned_max_ratio,
        built.target,
        built.random_max_ratio.map_or("not determined".to_string(), |r| format!("{r:.3}"))
    ));
    if let (Some(p), Some(r)) = (built.scatter_max_ratio, built.scatter_random_max_ratio) {
        lines.push(format!(
            "with the tips' noise (P and P' measured, what the fitted values scatter by): at most {p:.3} of the target's ({n} random: {r:.3})"
        ));
    }
    if built.unreachable > 0 {
        lines.push(format!(
            "plan.nc retracts P' with the linear axes: {} candidates whose retraction leaves an axis' range were left out",
            built.unreachable
        ));
    }
    if !built.held.is_empty() {
        lines.push(format!(
            "identify = \"auto\": {} held at nominal, which these strokes cannot separate",
            built.held.join(", ")
        ));
    }
    lines.push(format!(
        "sequenced: axis travel {:.0} s, against {:.0} s in the order chosen",
        built.travel_time_s, built.travel_time_unsequenced_s
    ));
    lines.push(format!(
        "wrote {} ({n} identify + {} verify poses) to {}",
        files.join(", "),
        built.verify.len(),
        out.display()
    ));
    lines
}
