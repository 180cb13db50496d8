//! `meta fit`: identification, verification, cross-validation and bootstrap of an
//! ingested dataset, written beside the ingest outputs.

use crate::cli::{DataError, EXIT_OK};
use crate::fit::{self, FitReport, Settings};
use crate::identify::FitOptions;
use crate::ingest::output::{self as ingest_output, InputHash};
use crate::machine::Machine;
use anyhow::Context;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Processed dataset folder (the output of `meta ingest`).
    pub dataset: PathBuf,
    /// Machine definition.
    #[arg(long, default_value = "pipelines/compound5.toml")]
    pub machine: PathBuf,
    /// Folds of the cross-validation over the identify poses (0: none).
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Bootstrap replicates of the identification (0: none).
    #[arg(long, default_value_t = 1000)]
    pub bootstrap: usize,
    /// Seed of the fold assignment and the bootstrap resamples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Measurement sigmas x,y,z (mm), i,j,k (rad); default: the machine file's.
    #[arg(long, value_parser = super::parse_list::<6>, allow_hyphen_values = true)]
    pub sigma: Option<[f64; 6]>,
    /// Hold these parameters at nominal (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Identify these as well (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<String>,
}

/// The settings of a fit from the command line (or a pipeline) and the machine.
pub fn settings(
    machine: &Machine,
    folds: usize,
    bootstrap: usize,
    seed: u64,
    sigma: Option<[f64; 6]>,
    fix: &[String],
    free: &[String],
) -> anyhow::Result<Settings> {
    if folds == 1 {
        return Err(
            DataError("--folds 1 leaves nothing to train on: use 0 (no cross-validation) or 2 or more".into()).into()
        );
    }
    let sigma = sigma.unwrap_or(machine.sigma);
    if sigma.iter().any(|s| !(*s > 0.0)) {
        return Err(DataError(format!("--sigma {sigma:?}: every sigma must be a positive number")).into());
    }
    Ok(Settings {
        folds,
        bootstrap,
        seed,
        sigma,
        free: super::free_parameters(machine, fix, free)?,
        frame_uncertainty: None,
        lm: FitOptions::default(),
    })
}

/// Input hashes of a fit: the raw files (from `frame.json`), `poses.parquet` and the
/// machine file.
fn inputs(
    dataset: &Path,
    machine_file: &Path,
    machine: &Machine,
) -> anyhow::Result<(Vec<InputHash>, serde_json::Value)> {
    let frame_path = dataset.join("frame.json");
    let frame: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&frame_path)
            .map_err(|e| DataError(format!("cannot read {}: {e}: run `meta ingest` first", frame_path.display())))?,
    )
    .map_err(|e| DataError(format!("{}: not valid JSON ({e}): run `meta ingest` again", frame_path.display())))?;
    if let Some(m) = frame.get("machine").and_then(|m| m.as_str()) {
        if m != machine.name {
            return Err(DataError(format!(
                "{} was ingested for machine `{m}`, but --machine is `{}`: give the same machine file",
                dataset.display(),
                machine.name
            ))
            .into());
        }
    }
    let mut out: Vec<InputHash> =
        frame.get("inputs").and_then(|v| serde_json::from_value(v.clone()).ok()).unwrap_or_default();
    for (name, path) in [("poses.parquet", dataset.join("poses.parquet")), ("machine", machine_file.to_path_buf())] {
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        out.push(ingest_output::hash(name, &bytes));
    }
    Ok((out, frame))
}

/// Fit the dataset in `dir` and write the outputs beside it; returns the report.
pub fn fit_dataset(
    dir: &Path,
    machine_file: &Path,
    machine: &Machine,
    settings: &Settings,
) -> anyhow::Result<(Vec<fit::PoseIn>, FitReport)> {
    let poses = fit::output::load_poses(&dir.join("poses.parquet"), machine)?;
    let (inputs, frame) = inputs(dir, machine_file, machine)?;
    let mut settings = settings.clone();
    settings.frame_uncertainty = fit::frame_uncertainty::from_frame_json(&frame, machine);
    let settings = &settings;
    let total = (settings.folds + settings.bootstrap) as u64;
    let bar = if std::io::stdout().is_terminal() && total > 0 {
        let b = indicatif::ProgressBar::new(total);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})") {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_message("folds and bootstrap");
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let rep = fit::run(machine, &poses, settings, &|| bar.inc(1))
        .map_err(|e| DataError(format!("{}: {e}", dir.display())))?;
    bar.finish_and_clear();
    fit::output::write_all(dir, machine, &poses, &rep, settings, &inputs)
        .with_context(|| format!("writing the fit to {}", dir.display()))?;
    Ok((poses, rep))
}

/// The lines `meta fit` prints.
pub fn summary(machine: &Machine, rep: &FitReport, dir: &Path) -> String {
    let f = &rep.fit;
    let mut s = format!(
        "identified {} parameters from {} poses: {}, {} iterations, reduced chi2 {:.3}\n",
        f.names.len(),
        rep.n_identify,
        f.termination.describe(),
        f.iterations,
        f.reduced_chi2
    );
    s += &format!(
        "{:<8} {:>5} {:>12} {:>12} {:>10} {:>10}\n",
        "param", "unit", "nominal", "identified", "std", "boot/cov"
    );
    for (c, &i) in f.free.iter().enumerate() {
        let p = &machine.params[i];
        let ratio = rep.bootstrap.as_ref().map(|b| format!("{:.2}", b.params[c].ratio)).unwrap_or_default();
        s += &format!(
            "{:<8} {:>5} {:>12.4} {:>12.4} {:>10.5} {:>10}\n",
            p.name,
            p.unit.as_str(),
            p.nominal,
            f.identified[c],
            f.std[c],
            ratio
        );
    }
    match &rep.verification {
        Some(t) => {
            s += &format!(
                "verification on {} poses: position error {:.4} -> {:.4} mm ({:.1} % less), orientation error {:.3e} -> {:.3e} rad ({:.1} % less)\n",
                rep.n_verify,
                t.before.position_mean,
                t.after.position_mean,
                fit::verify::reduction_pct(t.before.position_mean, t.after.position_mean),
                t.before.orientation_mean,
                t.after.orientation_mean,
                fit::verify::reduction_pct(t.before.orientation_mean, t.after.orientation_mean),
            )
        }
        None => s += "no verify poses: no verification (give some poses the set `verify` in the axis log)\n",
    }
    if let Some(cv) = &rep.cv {
        s += &format!(
            "cross-validation ({} folds, {} converged): position error {:.4} +- {:.4} mm held out vs {:.4} mm in sample (x{:.2})\n",
            cv.folds, cv.converged, cv.position_mean, cv.position_spread, cv.in_sample_position_mean, cv.position_ratio
        );
    }
    if let Some(b) = &rep.bootstrap {
        let flagged: Vec<&str> = b.params.iter().filter(|p| p.flagged).map(|p| p.name.as_str()).collect();
        s += &format!("bootstrap: {} of {} replicates converged", b.converged, b.replicates);
        if flagged.is_empty() {
            s += "; bootstrap and covariance std agree for every parameter\n";
        } else {
            s += &format!("; bootstrap/covariance std outside 0.67..1.5 for {}\n", flagged.join(", "));
        }
    }
    for w in warnings(rep) {
        s += &format!("warning: {w}\n");
    }
    s += &format!("wrote params, correlation, residuals, cv, bootstrap (.parquet) and fit.json to {}", dir.display());
    s
}

/// What a metrologist must not miss.
pub fn warnings(rep: &FitReport) -> Vec<String> {
    let mut w = Vec::new();
    let f = &rep.fit;
    if !f.converged() {
        w.push(format!("the identification did not converge: {}", f.termination.describe()));
    }
    if !(0.5..=2.0).contains(&f.reduced_chi2) {
        w.push(format!(
            "reduced chi2 is {:.3}, far from 1: the sigmas do not describe the measurement (or the model misses an error)",
            f.reduced_chi2
        ));
    }
    if let Some(cv) = &rep.cv {
        if cv.overfitting {
            w.push(format!(
                "held-out error is {:.2}x the in-sample error: the model overfits (fix some parameters or measure more poses)",
                cv.position_ratio.max(cv.orientation_ratio)
            ));
        }
        if cv.converged < cv.folds {
            w.push(format!(
                "{} of {} folds did not converge (reasons in cv.parquet)",
                cv.folds - cv.converged,
                cv.folds
            ));
        }
    }
    if let Some(b) = &rep.bootstrap {
        if b.converged < b.replicates {
            w.push(format!(
                "{} of {} bootstrap replicates did not converge (reasons in bootstrap.parquet)",
                b.replicates - b.converged,
                b.replicates
            ));
        }
    }
    w
}

pub fn run(args: Args) -> anyhow::Result<u8> {
    let machine = Machine::load(&args.machine)?;
    let settings = settings(&machine, args.folds, args.bootstrap, args.seed, args.sigma, &args.fix, &args.free)?;
    let (_, rep) = fit_dataset(&args.dataset, &args.machine, &machine, &settings)?;
    println!("{}", summary(&machine, &rep, &args.dataset));
    Ok(EXIT_OK)
}
