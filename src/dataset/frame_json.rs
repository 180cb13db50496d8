//! `frame.json`: the base frame ingest built (origin, axes, the fitted lines with
//! each point's deviation), which machine and which inputs, and the warnings. Read
//! back typed: a missing or renamed field is a data error naming the file.

use super::json::{f64_or_nan, pairs_or_nan};
use super::{InputHash, MachineId};
use std::path::Path;

/// How the base frame's axes are taken from the two measured lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Construction {
    /// Primary axis along the line of the chain's first joint (exact in the model).
    FirstJoint,
    /// The paper's: primary axis along the second line (lx for compound5).
    Paper,
    /// No lines: the poses stay in the tracker's frame and the base frame is
    /// identified with the model (a `frame` link of the machine carries it).
    Fit,
}

impl Construction {
    pub fn as_str(self) -> &'static str {
        match self {
            Construction::FirstJoint => "first-joint",
            Construction::Paper => "paper",
            Construction::Fit => "fit",
        }
    }

    pub fn note(self) -> &'static str {
        match self {
            Construction::FirstJoint => {
                "primary axis along the line of the chain's first joint; the second line fixes the plane"
            }
            Construction::Fit => {
                "identified with the model: the poses stay in tracker coordinates and the machine's base frame link carries the transform"
            }
            Construction::Paper => {
                "the paper's: x along the second line (lx), z = lx x ly; leaves a systematic error when X and Y are not square"
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Axes {
    pub x: [f64; 3],
    pub y: [f64; 3],
    pub z: [f64; 3],
}

/// One fitted axis line.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LineJson {
    pub axis: String,
    pub points: usize,
    pub direction_tracker: [f64; 3],
    #[serde(deserialize_with = "f64_or_nan")]
    pub straightness_rms_mm: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub straightness_max_mm: f64,
    /// (joint value, distance from the fitted line) per point, in stroke order.
    #[serde(deserialize_with = "pairs_or_nan")]
    pub deviations: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameJson {
    pub schema: u32,
    /// meta version and git commit.
    pub written_by: String,
    pub machine: MachineId,
    pub construction: Construction,
    pub construction_note: String,
    pub origin_tracker_mm: [f64; 3],
    pub axes_in_tracker: Axes,
    #[serde(deserialize_with = "f64_or_nan")]
    pub squareness_deg: f64,
    pub lines: Vec<LineJson>,
    pub length_unit: String,
    pub poses: usize,
    pub rejects: usize,
    /// The ingest options in effect (for people; not read back).
    pub options: serde_json::Value,
    pub inputs: Vec<InputHash>,
    pub warnings: Vec<String>,
    /// The tracker as the session's `[tracker]` describes it (its MPE weighs the fit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instrument: Option<crate::uncertainty::Instrument>,
    /// The uncertainty budget's settings where the session or the pipeline gave them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<crate::uncertainty::BudgetSettings>,
}

pub fn read(path: &Path) -> anyhow::Result<FrameJson> {
    super::json::read(path, "ingest", |f: &FrameJson| f.schema)
}
