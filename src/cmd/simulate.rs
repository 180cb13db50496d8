//! `meta simulate`: write a simulated calibration session.

use super::{Outcome, parse_list, parse_stroke};
use crate::error::DataError;
use crate::machine::Machine;
use crate::simulate::{self, Dialect, LengthUnit, LineEnding, NameFormat, Separator, SimSpec, TruthFile};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Session folder to write (replaced whole if it exists).
    #[arg(long)]
    pub out: PathBuf,
    /// The machine: a built-in by name (`meta machines` lists them) or a machine file.
    #[arg(long, default_value = "compound5")]
    pub machine: String,
    /// True parameter values ([parameters] name = value; others stay nominal),
    /// optionally a [tracker] placement. Default: the nominal machine.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Number of identification poses.
    #[arg(long, default_value_t = 100)]
    pub identify: usize,
    /// Number of verification poses.
    #[arg(long, default_value_t = 20)]
    pub verify: usize,
    /// Measure these poses (an axes.csv, e.g. the plan.csv of `meta plan`) in place
    /// of random ones; --identify and --verify are then ignored.
    #[arg(long, value_name = "CSV")]
    pub poses: Option<PathBuf>,
    /// Point noise, 1 sigma in mm: one value (isotropic) or x,y,z along the base axes.
    #[arg(long, default_value = "0.03,0.07,0.05", value_parser = super::parse_noise)]
    pub noise: [f64; 3],
    /// Spindle retraction between P and P' (mm).
    #[arg(long, default_value = "150", value_parser = super::parse_positive)]
    pub retract: f64,
    /// Points on each base-frame line (X alone, Y alone).
    #[arg(long, default_value_t = 12)]
    pub line_points: usize,
    /// Stroke of a joint for the poses, e.g. `X=-280:0` (repeatable; default: the
    /// machine's `measure`, the half strokes).
    #[arg(long, value_parser = parse_stroke)]
    pub stroke: Vec<(String, f64, f64)>,
    /// Tracker rotation about x,y,z (deg).
    #[arg(long, value_parser = parse_list::<3>, allow_hyphen_values = true)]
    pub tracker_rotation: Option<[f64; 3]>,
    /// Tracker translation x,y,z (mm).
    #[arg(long, value_parser = parse_list::<3>, allow_hyphen_values = true)]
    pub tracker_translation: Option<[f64; 3]>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// SA export separator.
    #[arg(long, value_enum, default_value = "comma")]
    pub separator: Separator,
    /// SA export name columns.
    #[arg(long, value_enum, default_value = "collection-group-point")]
    pub names: NameFormat,
    /// Length unit of the SA export.
    #[arg(long, value_enum, default_value = "mm")]
    pub unit: LengthUnit,
    #[arg(long, value_enum, default_value = "lf")]
    pub line_ending: LineEnding,
    /// Start the SA export with a UTF-8 byte-order mark.
    #[arg(long)]
    pub bom: bool,
    /// Leave out the `//` header lines.
    #[arg(long)]
    pub no_header: bool,
    /// Write frame points and poses into separate files.
    #[arg(long)]
    pub split: bool,
    /// Decimals of the coordinates in mm.
    #[arg(long, default_value_t = 6)]
    pub decimals: usize,
    /// Length unit of the axis log.
    #[arg(long, value_enum, default_value = "mm")]
    pub axes_length_unit: LengthUnit,
    /// Write rotary axes in rad in the axis log.
    #[arg(long)]
    pub axes_rad: bool,
    /// Leave out the set column (ingest then splits identify/verify itself).
    #[arg(long)]
    pub no_set: bool,
    /// Write an unattended session instead of SA exports: tracker.log.csv (time-stamped
    /// samples) and axes.log.csv (arrive / leave per pose), with a dataset.toml that
    /// gives the clock offset.
    #[arg(long)]
    pub tracker_log: bool,
    /// With --tracker-log: samples per second.
    #[arg(long, default_value = "50", value_parser = super::parse_positive)]
    pub rate: f64,
    /// With --tracker-log: tracker clock minus machine clock (s).
    #[arg(long, default_value = "0.25", allow_hyphen_values = true, value_parser = super::parse_finite)]
    pub clock_offset: f64,
    /// With --tracker-log: share of dwells whose beam breaks.
    #[arg(long, default_value = "0", value_parser = super::parse_share)]
    pub beam_breaks: f64,
    /// With --tracker-log: share of dwells where the machine never settles.
    #[arg(long, default_value = "0", value_parser = super::parse_share)]
    pub unsettled: f64,
    #[command(flatten)]
    pub iso: super::IsoFlags,
    /// The machine's repeatability at the test poses: each attained position scattered
    /// by this much (mm, 1 sigma, every direction).
    #[arg(long, default_value = "0.005", value_parser = super::parse_finite)]
    pub repeatability: f64,
    /// A linear axis' lost motion on reversal at its ISO 230-2 runs (mm): a target
    /// approached down is reached this much short of one approached up.
    #[arg(long, default_value = "0", value_parser = super::parse_finite)]
    pub reversal: f64,
    /// Also identify the machine from the simulated poses (tracker frame known) and
    /// print the result.
    #[arg(long)]
    pub fit: bool,
    /// With --fit: hold these parameters at nominal (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// With --fit: identify these as well (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let machine = crate::machine::builtin::resolve(&args.machine, Path::new("."))?;
    let truth_file = match &args.truth {
        Some(p) => TruthFile::load(p).map_err(DataError)?,
        None => TruthFile::default(),
    };
    let truth = machine
        .values_from(&truth_file.parameters)
        .map_err(|e| DataError(format!("{}: {e}", args.truth.as_deref().unwrap_or(Path::new("")).display())))?;
    let mut placement = truth_file.tracker.unwrap_or_default();
    if let Some(r) = args.tracker_rotation {
        placement.rotation_deg = r;
    }
    if let Some(t) = args.tracker_translation {
        placement.translation_mm = t;
    }
    let noise_mm = args.noise;
    let strokes = super::strokes(&machine, &args.stroke)?;
    if !(args.repeatability >= 0.0 && args.reversal >= 0.0) {
        return Err(
            crate::error::UsageError("--repeatability and --reversal are lengths of 0 or more (mm)".into()).into()
        );
    }
    let tests = simulate::TestRuns {
        poses: args.iso.poses(&machine, &strokes, args.seed)?.into_iter().flat_map(|(_, p)| p).collect(),
        repeatability_mm: args.repeatability,
        reversal_mm: args.reversal,
    };
    let spec = SimSpec {
        truth: truth.clone(),
        placement,
        noise_mm,
        retract_mm: args.retract,
        n_identify: args.identify,
        n_verify: args.verify,
        strokes,
        line_points: args.line_points,
        seed: args.seed,
        given: match &args.poses {
            Some(path) => given_poses(path, &machine)?,
            None => Vec::new(),
        },
        tests,
    };
    let dialect = Dialect {
        separator: args.separator,
        names: args.names,
        unit: args.unit,
        line_ending: args.line_ending,
        bom: args.bom,
        header: !args.no_header,
        split: args.split,
        decimals: args.decimals,
        axes_length: args.axes_length_unit,
        axes_angle_rad: args.axes_rad,
        write_set: !args.no_set,
        ..Dialect::default()
    };
    let session = simulate::simulate(&machine, &spec);
    let tracker = args.tracker_log.then(|| simulate::tracker_writer::TrackerLogSpec {
        rate_hz: args.rate,
        clock_offset_s: args.clock_offset,
        beam_breaks: args.beam_breaks,
        unsettled: args.unsettled,
        ..Default::default()
    });
    let files = simulate::output::files(&machine, &session, &spec, &dialect, tracker.as_ref())?;
    simulate::output::write(&args.out, &files)?;
    let n_tests = spec.tests.poses.len();
    say!(
        "wrote {} ({} identify + {} verify poses{}, {} points) to {}",
        machine.name,
        session.poses.iter().filter(|p| p.set == crate::dataset::Set::Identify).count(),
        session.poses.iter().filter(|p| p.set == crate::dataset::Set::Verify).count() - n_tests,
        if n_tests > 0 { format!(" + {n_tests} ISO test poses") } else { String::new() },
        session.points.len(),
        args.out.display()
    );
    if args.fit {
        let free = crate::fit::free_parameters(&machine, &args.fix, &args.free)?;
        let k = simulate::output::fit_known_frame(&machine, &session, &spec, free)?;
        print_fit(&machine, &k, &spec.truth);
    }
    Ok(Outcome::Done)
}

fn print_fit(machine: &Machine, k: &simulate::output::KnownFrameFit, truth: &[f64]) {
    let fit = &k.fit;
    say!(
        "\nidentified from {} (tracker frame known): {}, {} iterations, reduced chi2 {:.3}",
        crate::text::count(k.identify_poses, "pose", "poses"),
        fit.termination.describe(),
        fit.iterations,
        fit.reduced_chi2
    );
    say!(
        "{:<8} {:>6} {:>12} {:>12} {:>12} {:>10} {:>8}",
        "param",
        "unit",
        "nominal",
        "truth",
        "identified",
        "std",
        "z"
    );
    for (c, &i) in fit.free.iter().enumerate() {
        let p = &machine.params[i];
        say!(
            "{:<8} {:>6} {:>12.4} {:>12.4} {:>12.4} {:>10.5} {:>8.2}",
            p.name,
            p.unit.as_str(),
            p.nominal,
            truth[i],
            fit.identified[c],
            fit.std[c],
            (fit.identified[c] - truth[i]) / fit.std[c]
        );
    }
    if let Some((n, (pb, ob), (pa, oa))) = k.verification {
        say!(
            "verification on {n} poses: position error {pb:.4} -> {pa:.4} mm, orientation error {ob:.3e} -> {oa:.3e} rad"
        );
    }
}

/// The poses of an axes.csv (a plan): id, joint values, and whether it identifies (a
/// row without a set identifies). A bad file stops with its line; bad rows likewise,
/// since a plan is measured whole.
fn given_poses(path: &Path, machine: &crate::machine::Machine) -> anyhow::Result<Vec<(String, Vec<f64>, bool)>> {
    let file = std::fs::File::open(path)
        .map_err(|e| DataError(format!("cannot read {}: {}", path.display(), crate::error::io_reason(&e))))?;
    let log =
        crate::ingest::axes::parse(file, &path.display().to_string(), machine).map_err(|e| DataError(e.to_string()))?;
    if let Some(b) = log.bad_lines.first() {
        return Err(DataError(format!("{}, line {}: {}: fix the plan", path.display(), b.line, b.reason)).into());
    }
    if log.rows.is_empty() {
        return Err(DataError(format!("{}: no poses", path.display())).into());
    }
    Ok(log.rows.into_iter().map(|r| (r.id.to_string(), r.q, r.set != Some(crate::dataset::Set::Verify))).collect())
}
