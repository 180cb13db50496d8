//! meta: calibration of multi-axis machine tools from laser-tracker measurements,
//! after Wu & Shen 2021 (D-H + Hayati-Mirmirani model, weighted Levenberg-Marquardt).
//!
//! The binary is a thin shell over [`cli`]; every stage lives here as a library.
//! The modules form layers, each importing only from those below it (a test,
//! `tests/architecture.rs`, holds them to it):
//!
//! 1. foundations: [`error`], then [`units`], [`time`], [`rng`], [`progress`],
//!    [`atomic`], [`version`], [`stats`], [`text`], [`nc`], then [`accuracy`],
//!    [`uncertainty`] and [`table`]
//! 2. the model: [`machine`], [`kinematics`], [`identify`]
//! 3. the dataset contract and the simulator: [`dataset`], [`simulate`]
//! 4. the stages: [`ingest`], [`fit`], [`compensate`], [`export`], then [`report`]
//! 5. a session in memory: [`calibration`] (a session's files in; a fit, its report
//!    and compensated commands out, nothing read from or written to disk)
//! 6. sequences of stages: [`pipeline`] and [`project`], then [`nightly`]
//! 7. the command line: [`cmd`], then [`cli`]
//!
//! As a library, on data in memory ([`calibration`]): a session's files in, a fit, its
//! report and compensated commands out, nothing read from or written to disk:
//! ```
//! use meta::calibration::Session;
//! use meta::machine::builtin;
//! use meta::simulate::{self, SimSpec};
//!
//! // a simulated session of the paper's machine, its SA export and axis log in memory
//! let machine = builtin::builtin("compound5").unwrap().unwrap();
//! let spec = SimSpec::paper(&machine, machine.nominal(), 60, 12, 7);
//! let files = simulate::sa_writer::render(&machine, &simulate::simulate(&machine, &spec), &Default::default());
//! let (exports, axes): (Vec<_>, Vec<_>) = files.into_iter().partition(|(name, _)| name != "axes.csv");
//!
//! let session = Session::from_exports("demo", &exports, ("axes.csv", &axes[0].1), &machine, &Default::default()).unwrap();
//! let request = meta::fit::Request { folds: 0, bootstrap: 0, ..Default::default() };
//! let calibrated = session.calibrate(&request, &meta::progress::Silent).unwrap();
//!
//! // the identified model, proved on the verify poses
//! let table4 = calibrated.verification().unwrap();
//! assert!(table4.after.position_mean < 0.15);
//! assert!(calibrated.parameters().iter().any(|(name, _, std)| name == "L4" && *std > 0.0));
//! // its report, drawn in memory
//! let report = calibrated.report().unwrap();
//! assert!(report.markdown.starts_with("# Calibration report: demo"));
//! assert_eq!(report.figures.len(), 12); // with the TCP uncertainty map
//! // and the axis commands that put the identified machine on nominal targets
//! let targets = meta::compensate::Targets::Commands(vec![vec![-100.0, -200.0, -50.0, 2.0, 3.0]]);
//! let commands = calibrated.compensate(&targets);
//! assert_eq!(commands[0].status, meta::compensate::Status::Ok);
//! ```

// `!(x > 0.0)` is how a value that must be positive refuses a NaN too: the form the
// lint asks for (`partial_cmp`) would hide that intent
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accuracy;
pub mod atomic;
pub mod calibration;
pub mod cli;
pub mod cmd;
pub mod compensate;
pub mod dataset;
pub mod error;
pub mod export;
pub mod fit;
pub mod identify;
pub mod ingest;
pub mod kinematics;
pub mod machine;
pub mod nc;
pub mod nightly;
pub mod pipeline;
pub mod plan;
pub mod progress;
pub mod project;
pub mod report;
pub mod rng;
pub mod simulate;
pub mod stats;
pub mod table;
pub mod text;
pub mod time;
pub mod uncertainty;
pub mod units;
pub mod version;
