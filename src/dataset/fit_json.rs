//! `fit.json`: what the identification found, its verification (the paper's
//! Table 4), cross-validation and bootstrap summaries, the settings, the warnings,
//! and which machine and inputs. Written last by `meta fit` (a reader that finds it
//! finds the tables of the same fit) and read back typed.

use super::json::{f64_or_nan, f64s_or_nan, six_or_nan};
use super::{InputHash, MachineId};
use std::path::Path;

/// Error statistics of one model on one set of poses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrorStats {
    pub poses: usize,
    /// Mean of each component's error (mm; unit-vector components, rad for small errors).
    #[serde(deserialize_with = "six_or_nan")]
    pub average: [f64; 6],
    /// max - min of each component's error.
    #[serde(deserialize_with = "six_or_nan")]
    pub range: [f64; 6],
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_mean: f64,
    /// Sample standard deviation (n - 1).
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_std: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_max: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub orientation_mean: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub orientation_std: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub orientation_max: f64,
}

/// One row of Table 4 as printed: label, unit, before, after, reduction %.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Table4Row {
    pub error: String,
    pub unit: String,
    #[serde(deserialize_with = "f64_or_nan")]
    pub before: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub after: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub reduction_pct: f64,
}

/// Table 4 on the verify poses.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Verification {
    pub before: ErrorStats,
    pub after: ErrorStats,
    pub table4: Vec<Table4Row>,
}

/// Cross-validation over all folds, set against the in-sample residual.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CvAggregate {
    pub folds: usize,
    pub converged: usize,
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_mean: f64,
    /// Standard deviation over the folds of each fold's mean.
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_spread: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub orientation_mean: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub orientation_spread: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub in_sample_position_mean: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub in_sample_orientation_mean: f64,
    /// CV position error / in-sample position error.
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_ratio: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub orientation_ratio: f64,
    /// Either ratio above the overfitting limit.
    pub overfitting: bool,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BootstrapJson {
    pub replicates: usize,
    pub converged: usize,
    /// Replicates left out of the statistics, with their reason.
    pub failed: Vec<(usize, String)>,
    /// Parameters whose bootstrap and covariance std disagree.
    pub flagged: Vec<String>,
}

/// The base frame's uncertainty, from the ingest's line fits.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameUncertainty {
    /// Covariance of the frame's rotation about the base x, y, z axes (rad^2).
    pub rotation_cov: [[f64; 3]; 3],
    /// Standard deviation of the origin in each base axis (mm).
    pub origin_std_mm: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitSettingsJson {
    /// `least squares`, `huber` or `cauchy` (IRLS, sandwich covariance).
    #[serde(with = "loss_text")]
    pub loss: crate::identify::robust::Loss,
    /// The solver's lambda update: nielsen or gavin.
    pub lambda_rule: crate::identify::LambdaRule,
    pub folds: usize,
    pub bootstrap: usize,
    pub seed: u64,
    /// x y z (mm), i j k (rad); null: not measured (positions only).
    #[serde(deserialize_with = "super::json::sigmas")]
    pub sigma: [f64; 6],
    pub frame_uncertainty: Option<FrameUncertainty>,
}

/// The loss as fit.json names it (`least squares`, `huber`, `cauchy`): the words of
/// the report, not the pipeline's keys.
mod loss_text {
    use crate::identify::robust::Loss;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(loss: &Loss, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(loss.as_str())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Loss, D::Error> {
        let text = String::deserialize(d)?;
        Loss::ALL.into_iter().find(|l| l.as_str() == text).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "loss `{text}` is none of {}",
                Loss::ALL.map(|l| format!("`{}`", l.as_str())).join(", ")
            ))
        })
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IdentifiabilityJson {
    #[serde(deserialize_with = "f64s_or_nan")]
    pub singular_values: Vec<f64>,
    #[serde(deserialize_with = "f64_or_nan")]
    pub condition_number: f64,
    pub undetermined: usize,
}

/// One pose rejected as a gross error.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RejectedPose {
    pub pose: String,
    /// sqrt of its externally studentized statistic when it was rejected.
    pub studentized: f64,
    pub threshold: f64,
}

/// The gross-error test of the identification and what it found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RejectionJson {
    pub enabled: bool,
    /// Family-wise error over the poses (Bonferroni).
    pub alpha: f64,
    pub max_fraction: f64,
    /// sqrt of the threshold of the identify poses' studentized statistic.
    #[serde(deserialize_with = "f64_or_nan")]
    pub threshold: f64,
    pub rejected: Vec<RejectedPose>,
    /// sqrt of the threshold the verify poses are flagged at.
    #[serde(deserialize_with = "f64_or_nan")]
    pub verify_threshold: f64,
    pub flagged_verify: Vec<String>,
    /// Identify poses above the threshold that did not stand out from the others' own
    /// misfit (Tukey's far fence): kept, as the model's misfit, not gross errors.
    #[serde(default)]
    pub within_spread: usize,
}

/// One candidate model: the first `size` parameters of the order.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Candidate {
    pub size: usize,
    /// The parameter this candidate adds to the one before (None for the first).
    pub added: Option<String>,
    /// Mean over the folds of the held-out weighted squared residual per residual.
    #[serde(deserialize_with = "f64_or_nan")]
    pub score: f64,
    /// Its standard error over the folds.
    #[serde(deserialize_with = "f64_or_nan")]
    pub se: f64,
    /// The standard error of its difference to the best candidate's score, fold by
    /// fold (the folds are shared, so their own spread cancels).
    #[serde(deserialize_with = "f64_or_nan")]
    pub se_to_best: f64,
    /// Mean over the folds of the held-out position error RMS (mm).
    #[serde(deserialize_with = "f64_or_nan")]
    pub position_rms: f64,
}

/// What `identify = "auto"` found: the candidate models along the pivoted-QR order,
/// their cross-validated scores, the one taken and what was held and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelSelection {
    pub folds: usize,
    /// The parameters in the order the candidates add them.
    pub order: Vec<String>,
    pub candidates: Vec<Candidate>,
    /// The size taken (smallest within one standard error of the best).
    pub chosen: usize,
    /// The size with the best score.
    pub best: usize,
    /// Held because the model cannot separate them from the others.
    pub held_structural: Vec<String>,
    /// Held because adding them does not predict better.
    pub held_by_prediction: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitJson {
    /// The tolerance's decision (ISO 14253-1), where one is set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conformity: Option<super::uncertainty_json::Conformity>,
    /// ISO 9283's figures, where the session has its test poses (P1-c01 ..).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iso9283: Option<super::iso_json::Iso9283Json>,
    /// ISO 230-2's figures of each axis the session has runs of (X-t01-up-r1 ..).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub iso230_2: Vec<super::iso_json::Iso230Axis>,
    pub schema: u32,
    /// meta version and git commit.
    pub written_by: String,
    pub machine: MachineId,
    pub poses_identify: usize,
    pub poses_verify: usize,
    /// The identified parameters, in column order.
    pub parameters: Vec<String>,
    #[serde(deserialize_with = "f64_or_nan")]
    pub chi2: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub reduced_chi2: f64,
    pub n_residuals: usize,
    pub iterations: usize,
    pub evaluations: usize,
    pub termination: String,
    pub termination_note: String,
    pub converged: bool,
    pub identifiability: IdentifiabilityJson,
    pub verification: Option<Verification>,
    /// Table 4 without the flagged verify poses (when some are flagged).
    pub verification_unflagged: Option<Verification>,
    /// Table 4 of the fit of every identify pose, before the rejection (when something
    /// was rejected).
    pub verification_before_rejection: Option<Verification>,
    pub rejection: RejectionJson,
    pub in_sample: ErrorStats,
    pub cv: Option<CvAggregate>,
    pub bootstrap: Option<BootstrapJson>,
    pub settings: FitSettingsJson,
    /// What a metrologist must not miss in this fit.
    pub warnings: Vec<String>,
    pub inputs: Vec<InputHash>,
    /// The tables this fit wrote, with their content hashes: a table that is not the
    /// one of this fit (copied from another dataset, emptied) is refused by whoever
    /// reads it. Empty in a fit.json from before it existed.
    #[serde(default)]
    pub outputs: Vec<InputHash>,
    /// The model selection of `identify = "auto"` (absent otherwise).
    #[serde(default)]
    pub model_selection: Option<ModelSelection>,
    /// What the fit was asked (the fit stage's request, as it reads it), so that
    /// `meta uncertainty` runs the same fit again. Absent in a fit.json from before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub request: Option<serde_json::Value>,
}

impl FitJson {
    /// Check that the table `name` at `path` is the one this fit wrote: its hash, and
    /// (for `params.parquet`) that it names the fit's parameters.
    pub fn check_table(&self, path: &Path, name: &str) -> anyhow::Result<()> {
        let Some(rec) = self.outputs.iter().find(|o| o.file == name) else { return Ok(()) };
        let bytes = super::read_bytes(path, "fit")?;
        if super::hash(name, &bytes).blake3 != rec.blake3 {
            return Err(crate::error::DataError(format!(
                "{}: not the table this dataset's fit wrote (its content hash differs from fit.json's): run `meta fit` again",
                path.display()
            ))
            .into());
        }
        Ok(())
    }
}

pub fn read(path: &Path) -> anyhow::Result<FitJson> {
    super::json::read(path, "fit", |f: &FitJson| f.schema)
}
