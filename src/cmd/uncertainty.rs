//! `meta uncertainty DATASET --monte-carlo N`: a fitted dataset's fit run again as it
//! was (the request its fit.json records), with Monte Carlo draws of the budget's
//! inputs checking GUM's uncertainties (JCGM 101). The fit's outputs are written
//! again (the same, as any rerun), `uncertainty.json` with its Monte Carlo section.

use super::Outcome;
use crate::dataset::{self, fit_json};
use crate::error::DataError;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A fitted dataset (a folder `meta fit` wrote to).
    pub dataset: PathBuf,
    /// Monte Carlo draws of the inputs, at least 1000 (JCGM 101 suggests 10^6 for 95 %
    /// intervals to two significant digits; 10,000 gives their ends to about 3 %).
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(crate::fit::monte_carlo::MIN_DRAWS as u64..=crate::fit::monte_carlo::MAX_DRAWS as u64))]
    pub monte_carlo: u64,
    /// Seed of the draws (default: the fit's seed); the folds and the bootstrap keep the fit's.
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let path = args.dataset.join(dataset::FIT);
    if !path.exists() {
        return Err(DataError(format!(
            "{}: not fitted (no {}): run `meta fit {}` first",
            args.dataset.display(),
            dataset::FIT,
            args.dataset.display()
        ))
        .into());
    }
    let fit = fit_json::read(&path)?;
    let recorded = fit.request.ok_or_else(|| {
        DataError(format!(
            "{}: written by a meta that did not record what the fit was asked: run `meta fit` on it again",
            path.display()
        ))
    })?;
    let mut request: crate::fit::Request = serde_json::from_value(recorded).map_err(|e| {
        DataError(format!(
            "{}: its request is not one this meta reads ({e}): run `meta fit` on it again",
            path.display()
        ))
    })?;
    request.monte_carlo = args.monte_carlo as usize;
    request.monte_carlo_seed = args.seed.or(request.monte_carlo_seed);
    let progress = super::progress::Terminal::new();
    let f = crate::fit::fit_dataset(&args.dataset, None, &request, &progress)?;
    let Some(a) = &f.report.uncertainty else {
        return Err(DataError("the fit gave no uncertainty budget".into()).into());
    };
    if let Some(mc) = &a.monte_carlo {
        say!("{}", table(&f.machine, &f.report, a, mc));
    }
    // the fit's tolerance, judged again: the exit code says it
    if let Some(c) = &a.conformity {
        say!("{}", super::conformity_line(c));
    }
    say!("wrote {}", args.dataset.join(dataset::UNCERTAINTY).display());
    Ok(Outcome::of_conformity(a.conformity.iter()))
}

/// The parameters' GUM and Monte Carlo intervals side by side, and the statement.
fn table(
    machine: &crate::machine::Machine,
    report: &crate::fit::FitReport,
    a: &crate::fit::assess::Assessment,
    mc: &crate::dataset::uncertainty_json::MonteCarloJson,
) -> String {
    let mut s = format!(
        "Monte Carlo (JCGM 101): {} draws, seed {}; intervals of 95.45 % (GUM's k = 2)\n{:<10} {:>5} {:>12} {:>11} {:>25} {:>11} {:>7} {:>7}\n",
        mc.draws, mc.seed, "param", "unit", "value", "GUM U", "Monte Carlo interval", "MC U", "MC/GUM", "ends<δ"
    );
    for (c, p) in mc.parameters.iter().enumerate() {
        let unit = machine.params[report.fit.free[c]].unit.as_str();
        s += &format!(
            "{:<10} {:>5} {:>12.5} {:>11.5} {:>12.5} {:>12.5} {:>11.5} {:>7.3} {:>7}\n",
            p.name,
            unit,
            report.fit.identified[c],
            2.0 * a.budget.u(c),
            p.low,
            p.high,
            p.expanded,
            p.ratio,
            if p.agrees { "yes" } else { "no" }
        );
    }
    s + &mc.statement
}
