//! meta: calibration of multi-axis machine tools from laser-tracker measurements,
//! after Wu & Shen 2021 (D-H + Hayati-Mirmirani model, weighted Levenberg-Marquardt).
//!
//! The binary is a thin shell over [`cli`]; every stage lives here as a library.

pub mod atomic;
pub mod cli;
pub mod cmd;
pub mod compensate;
pub mod fit;
pub mod identify;
pub mod ingest;
pub mod kinematics;
pub mod machine;
pub mod nightly;
pub mod pipeline;
pub mod report;
pub mod rng;
pub mod simulate;
pub mod table;
