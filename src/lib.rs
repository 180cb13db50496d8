//! meta: calibration of multi-axis machine tools from laser-tracker measurements,
//! after Wu & Shen 2021 (D-H + Hayati-Mirmirani model, weighted Levenberg-Marquardt).
//!
//! The binary is a thin shell over [`cli`]; every stage lives here as a library.
//! The modules form layers, each importing only from those below it (a test,
//! `tests/architecture.rs`, holds them to it):
//!
//! 1. foundations: [`error`], then [`units`], [`time`], [`rng`], [`progress`],
//!    [`atomic`], [`version`], [`stats`], [`text`], then [`table`]
//! 2. the model: [`machine`], [`kinematics`], [`identify`]
//! 3. the dataset contract and the simulator: [`dataset`], [`simulate`]
//! 4. the stages: [`ingest`], [`fit`], [`compensate`], then [`report`]
//! 5. sequences of stages: [`pipeline`] and [`project`], then [`nightly`]
//! 6. the command line: [`cmd`], then [`cli`]

// `!(x > 0.0)` is how a value that must be positive refuses a NaN too: the form the
// lint asks for (`partial_cmp`) would hide that intent
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod atomic;
pub mod cli;
pub mod cmd;
pub mod compensate;
pub mod dataset;
pub mod error;
pub mod fit;
pub mod identify;
pub mod ingest;
pub mod kinematics;
pub mod machine;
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
pub mod units;
pub mod version;
