//! The processed dataset: one folder per session, written by `meta ingest` and
//! `meta fit`, read by `meta fit`, `meta report`, `meta compensate` and nightly runs.
//! This module is its one owner: the file names, the schemas of the tables
//! (`poses`, `points`, `rejects`, `params`, `correlation`, `residuals`, `cv`,
//! `bootstrap`) and the typed JSON files (`frame.json`, `fit.json`). Users script
//! against these names, so they change only with [`SCHEMA`].
//!
//! The dataset knows its machine: ingest copies the machine definition into it
//! (`machine.toml`) and records its name and content hash, and every later stage
//! takes the machine from there. A `--machine` that differs is refused.

pub mod fit_json;
pub mod fit_tables;
pub mod fitted;
pub mod frame_json;
pub mod iso_json;
pub mod json;
pub mod records;
pub mod uncertainty_json;

use crate::error::{DataError, io_reason};
use crate::machine::Machine;
use std::path::{Path, PathBuf};

pub use fit_json::FitJson;
pub use frame_json::FrameJson;
pub use records::{PointRole, PointRow, PoseRow, Reject, Set};
pub use uncertainty_json::{TCP_MAP, UNCERTAINTY, UncertaintyJson};

/// Version of the dataset's files. A reader refuses another version with a message
/// to run the stage that writes them again.
pub const SCHEMA: u32 = 3;

pub const POSES: &str = "poses.parquet";
pub const POINTS: &str = "points.parquet";
pub const REJECTS: &str = "rejects.parquet";
pub const FRAME: &str = "frame.json";
pub const MACHINE: &str = "machine.toml";
pub const PARAMS: &str = "params.parquet";
pub const CORRELATION: &str = "correlation.parquet";
/// The free parameters' covariance with the base frame's share (the fit's own in
/// `fit.json` terms, plus the frame's), a column per parameter.
pub const COVARIANCE: &str = "covariance.parquet";
pub const RESIDUALS: &str = "residuals.parquet";
pub const CV: &str = "cv.parquet";
pub const BOOTSTRAP: &str = "bootstrap.parquet";
pub const FIT: &str = "fit.json";
/// The resolved pipeline a `meta run` used, beside its results.
pub const RUN: &str = "run.toml";
/// The content key of a nightly session (inputs and settings).
pub const RUN_KEY: &str = "run.key";
/// Default outputs of `meta compensate`.
pub const COMPENSATED: &str = "compensated.csv";
pub const COMPENSATION_GRID: &str = "compensation_grid.csv";

/// A processed dataset as an output folder: every file ingest, fit and `meta run`
/// write is meta's, and is replaced with the folder; anything else in it (a
/// `compensated.csv`, the user's notes) is kept when the session is processed again.
pub const KIND: crate::atomic::Kind = crate::atomic::Kind {
    what: "processed dataset",
    owned: &[
        POSES,
        POINTS,
        REJECTS,
        MACHINE,
        FRAME,
        PARAMS,
        CORRELATION,
        COVARIANCE,
        RESIDUALS,
        CV,
        BOOTSTRAP,
        FIT,
        RUN,
        RUN_KEY,
        UNCERTAINTY,
        TCP_MAP,
    ],
    proof: &[FRAME, FIT],
};

/// The files ingest writes, in the order it writes them (`frame.json` last).
pub const INGEST_FILES: [&str; 5] = [POSES, POINTS, REJECTS, MACHINE, FRAME];
/// The files fit writes beside them (`fit.json` last: it is the fit's commit point).
pub const FIT_FILES: [&str; 9] = [PARAMS, CORRELATION, COVARIANCE, RESIDUALS, CV, BOOTSTRAP, TCP_MAP, UNCERTAINTY, FIT];

/// Which machine a dataset was ingested with.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MachineId {
    pub name: String,
    /// blake3 of the machine file's text.
    pub blake3: String,
}

impl MachineId {
    pub fn of(machine: &Machine) -> MachineId {
        MachineId { name: machine.name.clone(), blake3: machine.hash() }
    }

    fn short(&self) -> &str {
        self.blake3.get(..12).unwrap_or(&self.blake3)
    }
}

/// An input file with its content hash, recorded so that a rerun can tell whether
/// anything changed.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct InputHash {
    pub file: String,
    pub blake3: String,
}

pub fn hash(file: &str, bytes: &[u8]) -> InputHash {
    InputHash { file: file.to_string(), blake3: blake3::hash(bytes).to_hex().to_string() }
}

/// A reader that hashes what passes through it: an input read in chunks (a tracker
/// log) is hashed as `hash` would hash it whole, without holding it.
pub struct HashingReader<R> {
    inner: R,
    hasher: blake3::Hasher,
}

impl<R: std::io::Read> HashingReader<R> {
    pub fn new(inner: R) -> Self {
        HashingReader { inner, hasher: blake3::Hasher::new() }
    }

    /// The hash of what was read so far, as the file `file`'s.
    pub fn hash(&self, file: &str) -> InputHash {
        InputHash { file: file.to_string(), blake3: self.hasher.finalize().to_hex().to_string() }
    }
}

impl<R: std::io::Read> std::io::Read for HashingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.hasher.update(&buf[..n]);
        Ok(n)
    }
}

/// The meta version and git commit that wrote a file.
pub fn writer() -> String {
    crate::version::long()
}

/// Read a file of the dataset, with a data error that says which stage writes it.
pub fn read_bytes(path: &Path, stage: &str) -> Result<Vec<u8>, DataError> {
    std::fs::read(path)
        .map_err(|e| DataError(format!("cannot read {}: {} (run `meta {stage}` first)", path.display(), io_reason(&e))))
}

/// A dataset folder.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub dir: PathBuf,
}

impl Dataset {
    pub fn new(dir: impl Into<PathBuf>) -> Dataset {
        Dataset { dir: dir.into() }
    }

    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// The dataset's name: its folder's.
    pub fn name(&self) -> String {
        self.dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "dataset".into())
    }

    pub fn frame(&self) -> anyhow::Result<FrameJson> {
        frame_json::read(&self.path(FRAME))
    }

    pub fn fit(&self) -> anyhow::Result<FitJson> {
        fit_json::read(&self.path(FIT))
    }

    /// The machine this dataset was ingested with (its copy in the dataset). An
    /// `explicit` machine must be the same one (same content), else the fit would
    /// silently use another machine's parameters: that is a data error.
    pub fn machine(&self, explicit: Option<&Machine>) -> anyhow::Result<Machine> {
        let frame = self.frame()?;
        let path = self.path(MACHINE);
        let text = String::from_utf8(read_bytes(&path, "ingest")?)
            .map_err(|_| DataError(format!("{}: not UTF-8 text: run `meta ingest` again", path.display())))?;
        let copy = Machine::from_toml(&text, &path)?;
        if copy.hash() != frame.machine.blake3 {
            return Err(DataError(format!(
                "{} was changed after ingest (its content is not the machine `{}` recorded in {FRAME}): run `meta ingest` again",
                path.display(),
                frame.machine.name
            ))
            .into());
        }
        match explicit {
            None => Ok(copy),
            Some(m) if m.hash() == frame.machine.blake3 => Ok(m.clone()),
            // a frame identified with the model added a base frame link to it at ingest
            Some(m)
                if frame.construction == frame_json::Construction::Fit
                    && crate::machine::tracker_frame::with_base_frame(m)
                        .is_ok_and(|w| w.hash() == frame.machine.blake3) =>
            {
                Ok(copy)
            }
            Some(m) => Err(DataError(format!(
                "{} was ingested with machine `{}` ({}), but --machine is `{}` ({}, from {}): leave out --machine to use the recorded one, or ingest the session again with the new machine",
                self.dir.display(),
                frame.machine.name,
                frame.machine.short(),
                m.name,
                MachineId::of(m).short(),
                m.source.display()
            ))
            .into()),
        }
    }
}
