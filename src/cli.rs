//! Command line and the one exit-code policy of meta.
//!
//! Exit codes (a scheduler can act on them):
//! - 0: success
//! - 1: failure of meta or of the system (I/O, a bug)
//! - 2: wrong usage (bad flags, bad flag values)
//! - 3: data error: an input file or definition cannot be used (the message names
//!   the file, the line and what to do)
//! - 4: drift alarm: a session of a nightly run is out of control (a shift or a trend)
//! - 5: another `meta run` holds the lock of the processed root
//! - 6: a toleranced machine does not conform (ISO 14253-1: its error minus U is
//!   beyond the limit at a verify pose)
//! - 7: a toleranced machine's conformity is not proven (error + U beyond the limit,
//!   error - U within it)

use crate::cmd::say_err;
use crate::cmd::{self, Outcome};
use crate::error::{Classified, Kind};
use clap::{Parser, Subcommand};
use std::process::ExitCode;

pub const EXIT_OK: u8 = 0;
pub const EXIT_FAILURE: u8 = 1;
pub const EXIT_USAGE: u8 = 2;
pub const EXIT_DATA: u8 = 3;
pub const EXIT_DRIFT: u8 = 4;
pub const EXIT_LOCKED: u8 = 5;
pub const EXIT_NOT_CONFORMING: u8 = 6;
pub const EXIT_NOT_PROVEN: u8 = 7;

fn long_version() -> &'static str {
    static V: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    V.get_or_init(crate::version::long)
}

#[derive(Parser, Debug)]
#[command(
    name = "meta",
    version = long_version(),
    about = "Calibrate multi-axis machine tools from laser-tracker measurements (Wu & Shen 2021)",
    after_help = "Exit codes: 0 success, 1 failure (I/O, internal), 2 wrong usage, 3 data error (bad input), 4 drift alarm (meta run, nightly), 5 another run holds the lock, 6 does not conform to the tolerance, 7 conformity not proven."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Corrected axis commands for targets (poses or nominal commands), and a grid table.
    Compensate(cmd::compensate::Args),
    /// The identified machine in a file a controller or another program loads: ISO 230-1
    /// errors, LinuxCNC, SINUMERIK, ISG, Heidenhain tables, URDF, ur_calibration.
    Export(cmd::export::Args),
    /// Read a raw session folder (SA exports + axis log) into poses in the base frame.
    Ingest(cmd::ingest::Args),
    /// Set up a measurement project in a folder: pipelines, data and report folders,
    /// cron and systemd units.
    Init(cmd::init::Args),
    /// The machine definitions built into meta (`meta machines show compound5`).
    Machines(cmd::machines::Args),
    /// Identify the parameters of an ingested dataset; verify, cross-validate, bootstrap.
    Fit(cmd::fit::Args),
    /// Figures (PNG, SVG) and one page (report.md, report.html) of a fitted dataset.
    Report(cmd::report::Args),
    /// Plan the calibration poses: the fewest for the parameters' std, sequenced, as
    /// an axes.csv (plan.csv) and plan.json.
    Plan(cmd::plan::Args),
    /// Run a pipeline: ingest, fit and report (default pipelines/demo.toml); nightly
    /// pipelines process every new session and track drift.
    Run(cmd::run::Args),
    /// Write a simulated calibration session (SA export(s), axes.csv, truth.toml).
    Simulate(cmd::simulate::Args),
    /// Check a calibration on another session: its chain kept, the base frame and the
    /// tool point identified again (`meta verify NEW --model FITTED`).
    Verify(cmd::verify::Args),
    /// Check a fit's uncertainty budget by Monte Carlo (JCGM 101): the fit run again as
    /// it was, with N draws of its inputs (`meta uncertainty DATASET --monte-carlo N`).
    Uncertainty(cmd::uncertainty::Args),
}

/// The kind of one cause of an error, if it is of a type of the library. Every error
/// type of the library is listed here (tests/architecture.rs checks it).
fn kind_of(cause: &(dyn std::error::Error + 'static)) -> Option<Kind> {
    macro_rules! classified {
        ($($t:ty),* $(,)?) => {
            $(if let Some(e) = cause.downcast_ref::<$t>() {
                return Some(e.kind());
            })*
        };
    }
    classified!(
        crate::error::DataError,
        crate::error::UsageError,
        crate::atomic::Refused,
        crate::machine::MachineError,
        crate::identify::IdentifyError,
        crate::ingest::sa::SaError,
        crate::ingest::axes::AxisLogError,
        crate::ingest::session::IngestError,
        crate::plan::build::PlanError,
        crate::plan::output::NcError,
        crate::nightly::spc::SpcError,
        crate::nightly::lock::LockError,
        crate::report::layout::RecordError,
    );
    None
}

/// Exit code for an error: the gravest kind among its causes (a held lock over a
/// usage error over a data error); a cause of no library type is a failure (1).
pub fn exit_code(err: &anyhow::Error) -> u8 {
    let kind = err.chain().filter_map(kind_of).max().unwrap_or(Kind::Failure);
    match kind {
        Kind::Failure => EXIT_FAILURE,
        Kind::Data => EXIT_DATA,
        Kind::Usage => EXIT_USAGE,
        Kind::Locked => EXIT_LOCKED,
    }
}

/// Exit code of a command that did not fail.
pub fn outcome_code(o: Outcome) -> u8 {
    match o {
        Outcome::Done => EXIT_OK,
        Outcome::Drift => EXIT_DRIFT,
        Outcome::SessionsFailed => EXIT_DATA,
        Outcome::DoesNotConform => EXIT_NOT_CONFORMING,
        Outcome::NotProven => EXIT_NOT_PROVEN,
    }
}

pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { EXIT_USAGE } else { EXIT_OK });
        }
    };
    let result = match cli.command {
        Command::Compensate(args) => cmd::compensate::run(args),
        Command::Export(args) => cmd::export::run(args),
        Command::Ingest(args) => cmd::ingest::run(args),
        Command::Init(args) => cmd::init::run(args),
        Command::Machines(args) => cmd::machines::run(args),
        Command::Fit(args) => cmd::fit::run(args),
        Command::Plan(args) => cmd::plan::run(args),
        Command::Report(args) => cmd::report::run(args),
        Command::Run(args) => cmd::run::run(args),
        Command::Simulate(args) => cmd::simulate::run(args),
        Command::Verify(args) => cmd::verify::run(args),
        Command::Uncertainty(args) => cmd::uncertainty::run(args),
    };
    match result {
        Ok(o) => ExitCode::from(outcome_code(o)),
        Err(e) => {
            // a name or path in the message is shown with its control characters
            // escaped (a folder named with a newline cannot forge a log line)
            say_err!("error: {}", crate::text::shown_lines(&crate::error::chain_message(&e)));
            ExitCode::from(exit_code(&e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_of_error_has_its_exit_code_whatever_wraps_it() {
        let held = crate::nightly::lock::LockError::Held { path: "/r/.lock".into(), holder: "pid 1".into() };
        let io = std::io::Error::new(std::io::ErrorKind::StorageFull, "disk full");
        let cases: Vec<(anyhow::Error, u8)> = vec![
            (anyhow::Error::new(held).context("nightly run"), EXIT_LOCKED),
            (anyhow::Error::new(crate::plan::build::PlanError::NothingIdentified("m".into())), EXIT_DATA),
            (anyhow::Error::new(crate::error::UsageError("--fix".into())).context("fit"), EXIT_USAGE),
            (anyhow::Error::new(crate::identify::IdentifyError::SearchBound { rounds: 4 }), EXIT_FAILURE),
            (anyhow::Error::new(io).context("writing"), EXIT_FAILURE),
            (anyhow::anyhow!("a bug"), EXIT_FAILURE),
        ];
        for (e, code) in cases {
            assert_eq!(exit_code(&e), code, "{e:#}");
        }
    }
}
