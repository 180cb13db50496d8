//! What an ingest is told: the names that give points their roles, and the options
//! of the pairing, the frame, the split and the dwell windows; and where each comes
//! from. An [`IngestLayer`] is what one source sets; [`IngestOptions::resolve`] lays
//! them over the defaults in one order, the same for every command:
//! the defaults < the pipeline < the session's `dataset.toml` < the command's flags.

use super::frame::Construction;
use std::collections::BTreeMap;

/// Point names that give each point its role (docs/formats.md defaults; a pipeline or a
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
    /// The uncertainty budget's Type B settings (`[uncertainty]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<crate::uncertainty::BudgetSettings>,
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
            uncertainty: None,
        }
    }
}

/// The ingest settings one source gives: a pipeline, a session's `dataset.toml` (this
/// is its schema), or a command's flags. What a layer leaves out (`None`) stays as
/// the layers below it set it.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IngestLayer {
    pub roles: Option<Roles>,
    /// File name of the axis log inside the session folder.
    pub axes_file: Option<String>,
    pub retract_tolerance_mm: Option<f64>,
    pub frame: Option<Construction>,
    /// Seed of the identify/verify split when the axis log has no set column.
    pub seed: Option<u64>,
    /// Dwell windows of a tracker-log session.
    pub tracker: Option<super::tracker_log::TrackerOptions>,
    /// A file describing the tracker (the keys of `[tracker]`), relative to the
    /// session folder; read into `tracker` when the layer is read.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracker_file: Option<String>,
    /// A session given as one table of poses.
    pub table: Option<super::table_session::TableSpec>,
    /// The uncertainty budget's Type B settings.
    pub uncertainty: Option<crate::uncertainty::BudgetSettings>,
    /// Tracker clock minus machine clock (s): `meta ingest --clock-offset`, over the
    /// `[tracker]` table's (a flag only: not read from a file).
    #[serde(skip_deserializing)]
    pub clock_offset_s: Option<f64>,
}

impl IngestOptions {
    /// The options of `layers` over the defaults, lowest first; each layer is named
    /// (the file, `flags`) in what it is refused for.
    pub fn resolve(layers: &[(&str, &IngestLayer)]) -> Result<IngestOptions, String> {
        let mut o = IngestOptions::default();
        for (from, layer) in layers {
            o.apply(from, layer)?;
        }
        Ok(o)
    }

    fn apply(&mut self, from: &str, l: &IngestLayer) -> Result<(), String> {
        if let Some(r) = &l.roles {
            self.roles = r.clone();
        }
        if let Some(a) = &l.axes_file {
            self.axes_file = a.clone();
        }
        if let Some(t) = l.retract_tolerance_mm {
            if !(t > 0.0 && t.is_finite()) {
                return Err(format!("{from}: retract_tolerance_mm must be a positive number of mm"));
            }
            self.retract_tolerance_mm = t;
        }
        if let Some(s) = l.seed {
            self.seed = s;
        }
        if let Some(t) = &l.tracker {
            t.check().map_err(|e| format!("{from}: [tracker] {e}"))?;
            self.tracker = *t;
        }
        if let Some(u) = &l.uncertainty {
            u.check().map_err(|e| format!("{from}: [uncertainty] {e}"))?;
            self.uncertainty = Some(*u);
        }
        if let Some(c) = l.clock_offset_s {
            self.tracker.clock_offset_s = c;
        }
        if let Some(t) = &l.table {
            self.table = Some(t.clone());
            // a table has no lines to build a frame from
            self.construction = Construction::Fit;
        }
        if let Some(f) = l.frame {
            // a frame asked below the table's layer yields to it (the pipeline's, for
            // every session); one asked in it or above it is refused
            if self.table.is_some() && f != Construction::Fit {
                return Err(format!(
                    "{from}: a [table] session has no O / LX / LY points: its frame can only be \"fit\" (identified with the model)"
                ));
            }
            self.construction = f;
        }
        Ok(())
    }
}
