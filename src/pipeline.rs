//! Pipelines: a TOML file in `pipelines/` that says what `meta run` does (the machine,
//! the raw input, the output folders, role names, sigmas, folds, bootstrap, seed, frame
//! construction). Command-line flags override it; the resolved configuration is
//! written next to the results.
//!
//! [`run_session`] is the one sequence of a session, ingest -> fit -> report, that
//! `meta run` and nightly runs both use.

use crate::dataset;
use crate::error::{DataError, io_reason};
use crate::fit::{self, stage::Fitted};
use crate::ingest::{self, frame::Construction, options::IngestLayer, session::Roles};
use crate::machine::Machine;
use crate::progress::Progress;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Free text for people.
    #[serde(default)]
    pub description: String,
    /// `single`: one session folder; `sessions`: a root with one folder per session,
    /// each processed once; `nightly`: the same, with drift control; `plan`: plan a
    /// session's poses (`[plan]`).
    #[serde(default)]
    pub mode: Mode,
    /// A built-in machine by name (`compound5`) or a machine file.
    pub machine: String,
    /// The session folder (single) or the root of session folders (not for `plan`).
    #[serde(default)]
    pub raw: PathBuf,
    /// Default: `../data/processed/<name of raw>` beside the pipeline's folder.
    #[serde(default)]
    pub processed: Option<PathBuf>,
    /// Default: `../reports/<name of raw>` beside the pipeline's folder.
    #[serde(default)]
    pub reports: Option<PathBuf>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_folds")]
    pub folds: usize,
    #[serde(default = "default_bootstrap")]
    pub bootstrap: usize,
    /// x,y,z (mm), i,j,k (rad); default: the machine file's.
    #[serde(default)]
    pub sigma: Option<[f64; 6]>,
    #[serde(default)]
    pub frame: Option<Construction>,
    #[serde(default)]
    pub fix: Vec<String>,
    #[serde(default)]
    pub free: Vec<String>,
    #[serde(default)]
    pub roles: Option<Roles>,
    #[serde(default)]
    pub retract_tolerance_mm: Option<f64>,
    #[serde(default)]
    pub drift: Drift,
    /// What `mode = "plan"` plans (`meta plan`'s flags).
    #[serde(default)]
    pub plan: PlanStage,
    /// What `mode = "verify"` judges.
    #[serde(default)]
    pub verify: VerifyStage,
    /// Rejection of gross errors in the identification.
    #[serde(default)]
    pub reject: crate::identify::robust::RejectOptions,
    /// A robust loss instead of the rejection: "none", "huber", "cauchy".
    #[serde(default)]
    pub loss: crate::identify::robust::Loss,
    /// The solver's lambda update: "nielsen" (default) or "gavin" (the paper's).
    #[serde(default)]
    pub lambda_rule: crate::identify::LambdaRule,
    /// The tracker: dwell windows of tracker logs, and its MPE, position and SMR
    /// centring for the weights and the uncertainty budget (a session's
    /// `dataset.toml` `[tracker]` replaces it).
    #[serde(default)]
    pub tracker: Option<crate::ingest::tracker_log::TrackerOptions>,
    /// The tracker described in a file of its own (relative to the pipeline), read
    /// into `tracker` when the pipeline is read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracker_file: Option<PathBuf>,
    /// The uncertainty budget's Type B settings.
    #[serde(default)]
    pub uncertainty: Option<crate::uncertainty::BudgetSettings>,
    /// Tolerances the machine is judged against (ISO 14253-1): `meta run` exits 6
    /// when it does not conform, 7 when conformity is not proven.
    #[serde(default)]
    pub tolerance: Option<crate::accuracy::Tolerance>,
    /// The folder relative paths in the file are relative to: the pipeline file's.
    #[serde(skip)]
    pub base: PathBuf,
    /// The ingest settings of the command's flags, over each session's own
    /// `dataset.toml` (which is over the pipeline's).
    #[serde(skip)]
    pub flags: IngestLayer,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    #[default]
    Single,
    Sessions,
    Nightly,
    Plan,
    /// Each session under `raw` judged against the calibration of one of them
    /// (`[verify] model`): the chain kept, the frames identified again.
    Verify,
}

/// What `mode = "verify"` judges: every session of the raw root against the
/// calibration of the session `model`, the parameters `register` identified again.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VerifyStage {
    /// The session folder (under `raw`) whose calibration is frozen and judged.
    pub model: String,
    /// `base`, `tool` or parameter names (`meta verify --register`).
    pub register: Vec<String>,
}

impl Default for VerifyStage {
    fn default() -> Self {
        VerifyStage { model: String::new(), register: vec!["base".into(), "tool".into()] }
    }
}

/// A plan stage: `meta plan` as a pipeline. Paths are relative to the pipeline file;
/// `out` defaults to `../data/plans/<machine>`, and the plan's report goes to `reports`
/// (default `../reports/plan-<machine>`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanStage {
    /// Identification poses; leave out with `target_std` for the fewest that meet it.
    pub poses: Option<usize>,
    /// A target file (see `meta plan --target-std`).
    pub target_std: Option<PathBuf>,
    pub verify: usize,
    pub candidates: usize,
    /// "minimax" (default), "d", "a", "e" (O3) or "o4".
    pub criterion: crate::plan::Criterion,
    pub retract: f64,
    pub positions_only: bool,
    /// Also write plan.nc.
    pub nc: bool,
    /// plan.nc's dialect: "linuxcnc" (default), "fanuc", "sinumerik", "heidenhain".
    pub nc_dialect: crate::nc::Dialect,
    pub dwell: f64,
    /// Candidate strokes per joint, NAME = [LO, HI] (default: the machine's `measure`).
    pub stroke: std::collections::BTreeMap<String, [f64; 2]>,
    /// Axis speeds per joint, NAME = SPEED (mm/s or deg/s).
    pub speed: std::collections::BTreeMap<String, f64>,
    pub out: Option<PathBuf>,
}

impl Default for PlanStage {
    fn default() -> Self {
        PlanStage {
            poses: None,
            target_std: None,
            verify: crate::plan::build::DEFAULT_VERIFY,
            candidates: crate::plan::build::DEFAULT_CANDIDATES,
            criterion: crate::plan::Criterion::Minimax,
            retract: crate::plan::build::DEFAULT_RETRACT_MM,
            positions_only: false,
            nc: false,
            nc_dialect: crate::nc::Dialect::Linuxcnc,
            dwell: crate::plan::build::DEFAULT_DWELL_S,
            stroke: Default::default(),
            speed: Default::default(),
            out: None,
        }
    }
}

/// Drift control of a nightly pipeline.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Drift {
    /// The first this many sessions (after screening) are the in-control reference.
    pub baseline: usize,
    /// In-control average run length: at most one false alarm in this many nights,
    /// shared by the shift and trend charts.
    pub arl0: f64,
    /// "frozen" (default): the reference, once estimated, is kept in the processed
    /// root's reference.json and judges every later session; "recompute": estimated
    /// again from the history on every run.
    pub reference: ReferenceMode,
    /// A session with more poses rejected as gross errors than this is flagged.
    pub max_rejected: usize,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceMode {
    #[default]
    Frozen,
    Recompute,
}

impl Default for Drift {
    fn default() -> Self {
        Drift { baseline: 10, arl0: 365.0, reference: ReferenceMode::Frozen, max_rejected: 3 }
    }
}

/// What a file that is not a pipeline is, where it is another of meta's inputs: the
/// file a user gave to `meta run` by mistake, and where it goes instead.
fn other_kind(text: &str, path: &Path) -> &'static str {
    if crate::plan::build::Target::parse(text, path).is_ok() {
        " (it is a plan's target file, the std a plan must reach: give it to `meta plan --target-std FILE`, or name it in a pipeline's [plan] target_std)"
    } else if crate::simulate::TruthFile::parse(text, path).is_ok_and(|t| !t.parameters.is_empty()) {
        " (it is a truth file, the parameter values of a simulated machine: give it to `meta simulate --truth FILE`)"
    } else if Machine::from_toml(text, path).is_ok() {
        " (it is a machine file: name it in a pipeline's `machine = \"...\"`, or give it to a command's --machine)"
    } else {
        ""
    }
}

fn default_folds() -> usize {
    5
}

fn default_bootstrap() -> usize {
    1000
}

/// Flags that override a pipeline's values.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub raw: Option<PathBuf>,
    pub processed: Option<PathBuf>,
    pub reports: Option<PathBuf>,
    pub seed: Option<u64>,
    pub folds: Option<usize>,
    pub bootstrap: Option<usize>,
    pub tolerance: Option<crate::accuracy::Tolerance>,
}

impl Pipeline {
    /// Parse a pipeline; `path` names it in messages, and its folder is the base of
    /// the relative paths in it.
    pub fn from_toml(text: &str, path: &Path) -> anyhow::Result<Pipeline> {
        let mut p: Pipeline = toml::from_str(text).map_err(|e| {
            DataError(format!("{}: not a valid pipeline{}: {e}", path.display(), other_kind(text, path)))
        })?;
        p.base = absolute(path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")));
        let file = p.tracker_file.take().map(|f| p.base.join(f));
        p.tracker = crate::ingest::tracker_log::tracker_of(p.tracker, file.as_deref(), path)?;
        if let Some(t) = &p.tolerance {
            t.check().map_err(|e| DataError(format!("{}: [tolerance] {e}", path.display())))?;
        }
        if p.folds == 1 {
            return Err(DataError(format!(
                "{}: folds = 1 leaves nothing to train on: use 0 or 2 or more",
                path.display()
            ))
            .into());
        }
        if p.mode != Mode::Plan && p.raw.as_os_str().is_empty() {
            return Err(DataError(format!(
                "{}: no `raw`: name the session folder (or the root of session folders) the pipeline processes",
                path.display()
            ))
            .into());
        }
        if p.mode == Mode::Verify && p.verify.model.is_empty() {
            return Err(DataError(format!(
                "{}: mode = \"verify\" needs [verify] model = \"SESSION\": the session folder under `raw` whose calibration the others are judged against",
                path.display()
            ))
            .into());
        }
        if p.mode == Mode::Plan && p.plan.poses.is_none() && p.plan.target_std.is_none() {
            return Err(DataError(format!(
                "{}: [plan] needs `poses`, or `target_std` for the fewest poses that meet it",
                path.display()
            ))
            .into());
        }
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if p.mode == Mode::Plan && !(positive(p.plan.retract) && positive(p.plan.dwell) && p.plan.candidates > 0) {
            return Err(DataError(format!(
                "{}: [plan] retract {}, dwell {} and candidates {} must be positive",
                path.display(),
                p.plan.retract,
                p.plan.dwell,
                p.plan.candidates
            ))
            .into());
        }
        if p.drift.baseline < 3 || p.drift.baseline > 10_000 || !(p.drift.arl0 >= 10.0 && p.drift.arl0 <= 1e6) {
            return Err(DataError(format!(
                "{}: [drift] needs baseline from 3 to 10000 sessions (default 10) and arl0 from 10 to 1e6 nights (default 365)",
                path.display()
            ))
            .into());
        }
        if p.bootstrap > crate::fit::MAX_BOOTSTRAP || p.folds > crate::fit::MAX_FOLDS {
            return Err(DataError(format!(
                "{}: bootstrap = {} and folds = {}: at most {} replicates and {} folds",
                path.display(),
                p.bootstrap,
                p.folds,
                crate::fit::MAX_BOOTSTRAP,
                crate::fit::MAX_FOLDS
            ))
            .into());
        }
        Ok(p)
    }

    pub fn load(path: &Path) -> anyhow::Result<Pipeline> {
        let bytes = std::fs::read(path)
            .map_err(|e| DataError(format!("cannot read pipeline {}: {}", path.display(), io_reason(&e))))?;
        let text = crate::text::decode(bytes, &path.display().to_string()).map_err(DataError)?;
        Self::from_toml(&text, path)
    }

    /// Apply command-line overrides (paths relative to the current folder) and fill
    /// the default folders; the paths of the file are relative to the file's folder.
    /// Every path comes out absolute, so that the resolved configuration means the
    /// same from anywhere (`meta run /abs/pipelines/nightly.toml` from cron).
    pub fn resolve(mut self, o: &Overrides) -> Pipeline {
        let base = self.base.clone();
        let in_file = |p: &Path| normalize(&base.join(p));
        self.raw = in_file(&self.raw);
        self.plan.target_std = self.plan.target_std.as_deref().map(in_file);
        self.plan.out = Some(match &self.plan.out {
            Some(o) => in_file(o),
            None => normalize(&base.join("../data/plans").join(machine_stem(&self.machine))),
        });
        self.processed = self.processed.as_deref().map(in_file);
        self.reports = self.reports.as_deref().map(in_file);
        let machine_file = base.join(&self.machine);
        if machine_file.is_file() {
            self.machine = normalize(&machine_file).to_string_lossy().into_owned();
        }
        if let Some(r) = &o.raw {
            self.raw = absolute(r);
        }
        if let Some(p) = &o.processed {
            self.processed = Some(absolute(p));
        }
        if let Some(r) = &o.reports {
            self.reports = Some(absolute(r));
        }
        if let Some(s) = o.seed {
            self.seed = s;
            self.flags.seed = Some(s);
        }
        if let Some(f) = o.folds {
            self.folds = f;
        }
        if let Some(t) = o.tolerance {
            self.tolerance = Some(t);
        }
        if let Some(b) = o.bootstrap {
            self.bootstrap = b;
        }
        let name = if self.mode == Mode::Plan {
            format!("plan-{}", machine_stem(&self.machine)).into()
        } else {
            self.raw.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "session".into())
        };
        let project = normalize(&base.join(".."));
        if self.processed.is_none() {
            self.processed = Some(project.join("data/processed").join(&name));
        }
        if self.reports.is_none() {
            self.reports = Some(project.join("reports").join(&name));
        }
        self
    }

    /// The pipeline's machine: a file (resolved), or a built-in by name.
    pub fn load_machine(&self) -> anyhow::Result<Machine> {
        crate::machine::builtin::resolve(&self.machine, &self.base)
    }

    pub fn processed_dir(&self) -> PathBuf {
        self.processed.clone().unwrap_or_else(|| PathBuf::from("data/processed"))
    }

    /// Where a plan stage writes its plan (`[plan] out`, filled by `resolve`).
    pub fn plan_dir(&self) -> PathBuf {
        self.plan.out.clone().unwrap_or_else(|| PathBuf::from("data/plans"))
    }

    pub fn reports_dir(&self) -> PathBuf {
        self.reports.clone().unwrap_or_else(|| PathBuf::from("reports"))
    }

    /// The resolved configuration as written next to the results.
    pub fn to_toml(&self) -> String {
        format!(
            "# Resolved configuration of this meta {} run (the pipeline with the flags applied).\n{}",
            crate::version::long(),
            toml::to_string(self).unwrap_or_default()
        )
    }

    /// What the fit is asked to do.
    pub fn fit_request(&self) -> fit::Request {
        fit::Request {
            folds: self.folds,
            bootstrap: self.bootstrap,
            seed: self.seed,
            sigma: self.sigma,
            fix: self.fix.clone(),
            free: self.free.clone(),
            reject: self.reject,
            loss: self.loss,
            rule: self.lambda_rule,
            tolerance: self.tolerance,
            monte_carlo: 0,
            monte_carlo_seed: None,
        }
    }

    /// The pipeline's layer of the ingest settings (a session's `dataset.toml` goes
    /// over it, the flags over both).
    pub fn ingest_layer(&self) -> IngestLayer {
        IngestLayer {
            frame: self.frame,
            roles: self.roles.clone(),
            retract_tolerance_mm: self.retract_tolerance_mm,
            seed: Some(self.seed),
            tracker: self.tracker,
            uncertainty: self.uncertainty,
            ..IngestLayer::default()
        }
    }

    /// The ingest options of session `raw`.
    pub fn ingest_options(&self, raw: &Path) -> anyhow::Result<crate::ingest::session::IngestOptions> {
        ingest::resolve_options(raw, &self.ingest_layer(), &self.flags)
    }

    /// Everything a session's results depend on besides its files and the machine:
    /// each stage's settings, serialized. A nightly run hashes it into the session's
    /// key, so that a setting added to a stage enters the key with it.
    pub fn stage_settings(&self) -> StageSettings<'_> {
        StageSettings {
            meta_version: env!("CARGO_PKG_VERSION"),
            ingest: [self.ingest_layer(), self.flags.clone()],
            fit: self.fit_request(),
            drift: &self.drift,
        }
    }
}

/// The settings of every stage of a session, as [`Pipeline::stage_settings`] gives them.
#[derive(Debug, serde::Serialize)]
pub struct StageSettings<'a> {
    pub meta_version: &'static str,
    /// The pipeline's and the flags' ingest layers (the session's dataset.toml is one
    /// of its files).
    pub ingest: [IngestLayer; 2],
    pub fit: fit::Request,
    pub drift: &'a Drift,
}

/// `path` made absolute against the current folder, without `.` and `..`.
/// A machine's name for folders: a built-in's name, or a machine file's stem.
fn machine_stem(machine: &str) -> String {
    Path::new(machine).file_stem().map_or("machine".into(), |s| s.to_string_lossy().into_owned())
}

pub fn absolute(path: &Path) -> PathBuf {
    normalize(&std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()))
}

/// `a/b/../c/./d` -> `a/c/d`, lexically (symbolic links are not followed).
pub fn normalize(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// One session through the pipeline.
pub struct SessionRun {
    pub ingest: ingest::Summary,
    pub fitted: Fitted,
    /// The report's warnings (the fit's and the ingest's).
    pub warnings: Vec<String>,
}

/// What a command tells of one processed session: the same for `single` and for
/// every session of a `sessions` or `nightly` run.
#[derive(Debug, Clone)]
pub struct SessionSummary {
    pub raw: PathBuf,
    pub processed: PathBuf,
    pub reports: PathBuf,
    pub ingest: ingest::Summary,
    pub termination: &'static str,
    pub reduced_chi2: f64,
    pub n_verify: usize,
    pub verification: Option<fit::verify::Table4>,
    pub axis_fitted: bool,
    /// The report's warnings (the fit's and the ingest's).
    pub warnings: Vec<String>,
    /// The tolerance's decision, where the pipeline sets one.
    pub conformity: Option<crate::dataset::uncertainty_json::Conformity>,
}

impl SessionRun {
    pub fn summary(&self, raw: &Path, processed: &Path, reports: &Path) -> SessionSummary {
        let rep = &self.fitted.report;
        SessionSummary {
            raw: raw.to_path_buf(),
            processed: processed.to_path_buf(),
            reports: reports.to_path_buf(),
            ingest: self.ingest.clone(),
            termination: rep.fit.termination.describe(),
            reduced_chi2: rep.fit.reduced_chi2,
            n_verify: rep.n_verify,
            verification: rep.verification.clone(),
            axis_fitted: rep.axis_fitted,
            warnings: self.warnings.clone(),
            conformity: rep.uncertainty.as_ref().and_then(|u| u.conformity.clone()),
        }
    }
}

/// Ingest `raw`, fit it and write its report, each output folder swapped in whole
/// once all of them are ready (with `run.toml` and the `extra` files in the processed
/// one).
pub fn run_session(
    raw: &Path,
    processed: &Path,
    reports: &Path,
    p: &Pipeline,
    machine: &Machine,
    extra: &[(&str, &[u8])],
    progress: &dyn Progress,
) -> anyhow::Result<SessionRun> {
    stage_session(raw, processed, reports, p, machine, extra, progress)?.commit()
}

/// A session processed into staging folders, not yet in place: dropped, it leaves
/// every earlier output as it was.
pub struct StagedSession {
    pub run: SessionRun,
    processed: crate::atomic::Staged,
    reports: crate::atomic::Staged,
}

impl StagedSession {
    /// Put the processed folder, then the report, in place.
    pub fn commit(self) -> anyhow::Result<SessionRun> {
        self.processed.commit()?;
        self.reports.commit()?;
        Ok(self.run)
    }
}

/// [`run_session`] up to the swap: everything written into staging folders.
pub fn stage_session(
    raw: &Path,
    processed: &Path,
    reports: &Path,
    p: &Pipeline,
    machine: &Machine,
    extra: &[(&str, &[u8])],
    progress: &dyn Progress,
) -> anyhow::Result<StagedSession> {
    crate::atomic::check_apart(&[("processed folder", processed), ("report folder", reports), ("session", raw)])?;
    let opts = p.ingest_options(raw)?;
    let request = p.fit_request();
    let staged = crate::atomic::Staged::begin(processed, dataset::KIND)?;
    let staging = staged.path();
    // read once, then the values go on: each table is written once, none read back
    let read = ingest::stage::read(raw, machine, &opts, progress)?;
    let fit_inputs = ingest::stage::write_all(staging, &read.machine, &read.ingested, &opts, &read.inputs)?;
    let summary = ingest::Summary::of(&read.ingested);
    let name = processed.file_name().map_or_else(|| "session".into(), |n| n.to_string_lossy().into_owned());
    let frame = ingest::stage::frame_json(&read.machine, &read.ingested, &opts, &read.inputs);
    let session =
        crate::calibration::Session { name, machine: read.machine, ingested: read.ingested, frame: frame.clone() };
    progress.stage(&format!("fit {}", processed.display()));
    let calibrated = session.calibrate(&request, progress).map_err(|e| e.context(processed.display().to_string()))?;
    let mut inputs = frame.inputs.clone();
    inputs.extend(fit_inputs);
    let c = &calibrated.calibration;
    fit::output::write_all(staging, &session.machine, &calibrated.poses, &c.report, &c.settings, &inputs, &c.warnings)
        .map_err(|e| e.context(format!("writing the fit to {}", processed.display())))?;
    let write = |name: &str, bytes: &[u8]| {
        let path = staging.join(name);
        crate::atomic::write(&path, bytes).map_err(anyhow::Error::from)
    };
    write(dataset::RUN, p.to_toml().as_bytes())?;
    for (name, bytes) in extra {
        write(name, bytes)?;
    }
    let report = crate::atomic::Staged::begin(reports, crate::report::KIND)?;
    progress.stage(&format!("report {}", reports.display()));
    let mut data = calibrated.report_data();
    data.dir = processed.to_path_buf();
    crate::report::fill(report.path(), &data)
        .map_err(|e| e.context(format!("writing the report to {}", reports.display())))?;
    let warnings = crate::report::warnings(&data);
    let fitted = Fitted {
        machine: session.machine.clone(),
        poses: calibrated.poses.clone(),
        report: c.report.clone(),
        settings: c.settings.clone(),
        warnings: c.warnings.clone(),
    };
    Ok(StagedSession { run: SessionRun { ingest: summary, fitted, warnings }, processed: staged, reports: report })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key a pipeline has either changes the settings a nightly key hashes, or is
    /// named here as one that changes no session's results. A key added to the
    /// pipeline without either fails this test, so that no result-changing setting
    /// can be left out of the key.
    #[test]
    fn a_tracker_file_is_read_beside_the_pipeline_and_not_given_twice() {
        let dir = tempfile::tempdir().unwrap();
        let mpe = "mpe = { distance_um = 15, distance_um_per_m = 6, transverse_um = 20, transverse_um_per_m = 5 }\nsmr_centring_um = 2.0\n";
        std::fs::create_dir_all(dir.path().join("pipelines/instruments")).unwrap();
        std::fs::write(dir.path().join("pipelines/instruments/at960.toml"), mpe).unwrap();
        let path = dir.path().join("pipelines/p.toml");
        let base = "machine = \"compound5\"\nraw = \"r\"\n";
        let named = Pipeline::from_toml(&format!("{base}tracker_file = \"instruments/at960.toml\"\n"), &path).unwrap();
        let inline = Pipeline::from_toml(&format!("{base}[tracker]\n{mpe}"), &path).unwrap();
        assert!(named.tracker.is_some() && named.tracker == inline.tracker);
        // the resolved configuration carries the file's values, not its name
        assert!(named.to_toml().contains("transverse_um = 20") && !named.to_toml().contains("tracker_file"));
        let both =
            Pipeline::from_toml(&format!("{base}tracker_file = \"instruments/at960.toml\"\n[tracker]\n{mpe}"), &path);
        assert!(format!("{:#}", both.unwrap_err()).contains("both [tracker] and tracker_file"));
        let missing = Pipeline::from_toml(&format!("{base}tracker_file = \"instruments/at901.toml\"\n"), &path);
        assert!(format!("{:#}", missing.unwrap_err()).contains("at901.toml"));
    }

    #[test]
    fn every_pipeline_key_that_changes_results_changes_the_nightly_key() {
        // keys that change no session's results: where things go, what is done with
        // the sessions (`mode`, `plan`, `verify`: which calibration judges the others
        // changes no session's own fit), words for people
        const NOT_RESULTS: &[&str] =
            &["description", "mode", "machine", "raw", "processed", "reports", "plan", "verify"];
        // another value of each key that changes results
        const OTHER: &[(&str, &str)] = &[
            ("seed", "seed = 7"),
            ("folds", "folds = 3"),
            ("bootstrap", "bootstrap = 11"),
            ("sigma", "sigma = [0.1, 0.1, 0.1, 0.001, 0.001, 0.001]"),
            ("frame", "frame = \"paper\""),
            ("fix", "fix = [\"L1\"]"),
            ("free", "free = [\"L1\"]"),
            ("roles", "roles = { origin = \"O2\" }"),
            ("retract_tolerance_mm", "retract_tolerance_mm = 0.5"),
            ("drift", "drift = { baseline = 7 }"),
            ("reject", "reject = { enabled = false }"),
            ("loss", "loss = \"huber\""),
            ("lambda_rule", "lambda_rule = \"gavin\""),
            (
                "tracker",
                "tracker = { smr_centring_um = 3.0, mpe = { distance_um = 15, distance_um_per_m = 6, transverse_um = 15, transverse_um_per_m = 6 } }",
            ),
            ("uncertainty", "uncertainty = { temperature_c = 23.0 }"),
            ("tolerance", "tolerance = { volumetric_mm = 0.1 }"),
        ];
        let base = "machine = \"compound5\"\nraw = \"r\"\n";
        let key = |text: &str| {
            let p = Pipeline::from_toml(text, Path::new("/p/pipelines/n.toml")).unwrap().resolve(&Overrides::default());
            serde_json::to_string(&p.stage_settings()).unwrap()
        };
        let p = Pipeline::from_toml(base, Path::new("/p/pipelines/n.toml")).unwrap();
        let table: toml::Table = toml::from_str(&toml::to_string(&p).unwrap()).unwrap();
        let mut keys: Vec<String> = table.keys().cloned().collect();
        // keys serialized only when set
        keys.extend(
            ["sigma", "frame", "roles", "retract_tolerance_mm", "tracker", "uncertainty", "tolerance"]
                .map(String::from),
        );
        keys.sort();
        keys.dedup();
        let plain = key(base);
        for k in keys.iter().filter(|k| !NOT_RESULTS.contains(&k.as_str())) {
            let Some((_, line)) = OTHER.iter().find(|(name, _)| name == k) else {
                panic!(
                    "pipeline key `{k}`: say whether it changes results (OTHER, with another value) or not (NOT_RESULTS)"
                )
            };
            assert_ne!(key(&format!("{base}{line}\n")), plain, "`{line}` does not change the nightly key");
        }
        // and a flag's seed (over each session's dataset.toml) enters it too
        let p = Pipeline::from_toml(base, Path::new("/p/pipelines/n.toml"))
            .unwrap()
            .resolve(&Overrides { seed: Some(0), ..Default::default() });
        assert_ne!(serde_json::to_string(&p.stage_settings()).unwrap(), plain);
    }

    #[test]
    fn flags_go_over_a_sessions_dataset_toml_which_goes_over_the_pipeline() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("dataset.toml"), "seed = 5\nretract_tolerance_mm = 2.0\n").unwrap();
        let text = "machine = \"compound5\"\nraw = \"r\"\nseed = 3\nretract_tolerance_mm = 0.5\nframe = \"paper\"\n";
        let p = Pipeline::from_toml(text, Path::new("/p/pipelines/n.toml")).unwrap().resolve(&Overrides::default());
        let o = p.ingest_options(dir.path()).unwrap();
        assert_eq!((o.seed, o.retract_tolerance_mm, o.construction), (5, 2.0, Construction::Paper));
        let p = p.resolve(&Overrides { seed: Some(9), ..Default::default() });
        assert_eq!(p.ingest_options(dir.path()).unwrap().seed, 9, "the flag over dataset.toml");
    }

    #[test]
    fn flags_override_and_folders_default_from_the_raw_name() {
        let text = "machine = \"compound5\"\nraw = \"../data/raw/cell1\"\nseed = 3\n";
        let p = Pipeline::from_toml(text, Path::new("/home/u/cell/pipelines/p.toml")).unwrap().resolve(&Overrides {
            seed: Some(9),
            reports: Some("/out/r".into()),
            ..Default::default()
        });
        assert_eq!(p.seed, 9);
        assert_eq!(p.raw, Path::new("/home/u/cell/data/raw/cell1"), "relative to the pipeline file");
        assert_eq!(p.processed_dir(), Path::new("/home/u/cell/data/processed/cell1"));
        assert_eq!(p.reports_dir(), Path::new("/out/r"));
        assert_eq!((p.folds, p.bootstrap, p.mode), (5, 1000, Mode::Single));
        let mut back = Pipeline::from_toml(&p.to_toml(), Path::new("/elsewhere/r.toml")).unwrap();
        back.base = p.base.clone();
        // the flags' seed is the file's seed now; the flags themselves are not a file's
        assert_eq!(p.flags.seed, Some(9));
        back.flags = p.flags.clone();
        assert_eq!(back, p, "the resolved configuration reads back as itself, from anywhere");
        assert_eq!(normalize(Path::new("a/b/../c/./d")), Path::new("a/c/d"));
    }

    #[test]
    fn bad_pipelines_name_the_file_and_the_problem() {
        let neg = Pipeline::from_toml(
            "machine = \"compound5\"\nraw = \"r\"\n[tolerance]\nvolumetric_mm = -0.4\n",
            Path::new("/p/t.toml"),
        );
        let e = format!("{:#}", neg.unwrap_err());
        assert!(e.contains("/p/t.toml") && e.contains("[tolerance]") && e.contains("positive"), "{e}");
        let e = Pipeline::from_toml("machine = \"m\"\nraw = \"r\"\nfolds = 1\n", Path::new("p.toml")).unwrap_err();
        assert!(e.to_string().contains("p.toml: folds = 1"), "{e}");
        let e = Pipeline::from_toml("machine = \"m\"\nraw = \"r\"\nfoldz = 3\n", Path::new("p.toml")).unwrap_err();
        assert!(e.to_string().contains("unknown field `foldz`"), "{e}");
        let e = Pipeline::from_toml("raw = \"r\"\n", Path::new("p.toml")).unwrap_err();
        assert!(e.to_string().contains("missing field `machine`"), "{e}");
    }
}
