//! What an ingest is told: the names that give points their roles, and the options
//! of the pairing, the frame, the split and the dwell windows.

use super::frame::Construction;
use std::collections::BTreeMap;

/// Point names that give each point its role (formats.md defaults; a pipeline or a
/// `dataset.toml` may override them).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Roles {
    pub origin: String,
    pub tip: String,
    pub retracted: String,
    /// Joint name -> group (or name prefix) of its line.
    pub lines: BTreeMap<String, String>,
}

impl Default for Roles {
    fn default() -> Self {
        Roles { origin: "O".into(), tip: "P".into(), retracted: "P'".into(), lines: BTreeMap::new() }
    }
}

impl Roles {
    /// The group of joint `name`'s line: as configured, else `L<name>`.
    pub fn line_group(&self, joint: &str) -> String {
        self.lines.get(joint).cloned().unwrap_or_else(|| format!("L{joint}"))
    }
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IngestOptions {
    pub construction: Construction,
    pub roles: Roles,
    /// Largest allowed |measured - commanded| retraction (mm).
    pub retract_tolerance_mm: f64,
    /// Seed of the identify/verify split when the axis log has no set.
    pub seed: u64,
    /// Share of verification poses in that split.
    pub verify_fraction: f64,
    /// File name of the axis log inside the session folder.
    pub axes_file: String,
    /// Dwell windows of unattended sessions (tracker log + timed axis log).
    pub tracker: super::tracker_log::TrackerOptions,
    /// A session given as one table of poses (`[table]` of `dataset.toml`).
    pub table: Option<super::table_session::TableSpec>,
}

impl Default for IngestOptions {
    fn default() -> Self {
        IngestOptions {
            construction: Construction::FirstJoint,
            roles: Roles::default(),
            retract_tolerance_mm: 1.0,
            seed: 0,
            verify_fraction: 1.0 / 6.0,
            axes_file: "axes.csv".into(),
            tracker: Default::default(),
            table: None,
        }
    }
}
