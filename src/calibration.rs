//! meta as a library, on data in memory: a session's files in, a fit, its report and
//! compensated commands out, with nothing read from or written to disk. The commands
//! and pipelines run the same steps between their reads and writes.
//!
//! The example of the crate's documentation (lib.rs) calibrates a simulated session
//! this way.

use crate::dataset::{self, FrameJson, PoseRow, Reject};
use crate::fit::calibrate::Calibration;
use crate::fit::{self, PoseIn};
use crate::ingest::session::{IngestOptions, Ingested};
use crate::machine::Machine;
use crate::progress::Progress;
use std::path::Path;

/// A session ingested in memory: its poses in the base frame, what was rejected, the
/// machine it was read with (with a base frame link where the frame is identified with
/// the model).
#[derive(Debug, Clone)]
pub struct Session {
    pub name: String,
    pub machine: Machine,
    pub ingested: Ingested,
    pub frame: FrameJson,
}

impl Session {
    /// A session from its SA exports (`(file name, bytes)`) and axis log.
    pub fn from_exports(
        name: &str,
        exports: &[(String, Vec<u8>)],
        axes: (&str, &[u8]),
        machine: &Machine,
        options: &IngestOptions,
    ) -> anyhow::Result<Session> {
        let (machine, added) = crate::ingest::stage::machine_for(machine, options).map_err(crate::error::DataError)?;
        let mut ingested = crate::ingest::session::ingest(exports, axes, &machine, options)
            .map_err(|e| crate::error::DataError(format!("{name}: {e}")))?;
        crate::ingest::stage::settle(Path::new(name), &machine, added, &mut ingested)?;
        let mut inputs: Vec<dataset::InputHash> = exports.iter().map(|(n, b)| dataset::hash(n, b)).collect();
        inputs.push(dataset::hash(axes.0, axes.1));
        let frame = crate::ingest::stage::frame_json(&machine, &ingested, options, &inputs);
        Ok(Session { name: name.to_string(), machine, ingested, frame })
    }

    /// The poses as the fit takes them.
    pub fn poses(&self) -> Vec<PoseIn> {
        self.ingested.poses.iter().cloned().map(PoseIn::from).collect()
    }

    /// Identify, verify, cross-validate and bootstrap the session.
    pub fn calibrate(&self, request: &fit::Request, progress: &dyn Progress) -> anyhow::Result<Calibrated> {
        let mut poses = self.poses();
        let calibration = fit::calibrate::calibrate(&self.machine, &self.frame, &mut poses, request, progress)?;
        Ok(Calibrated { session: self.clone(), poses, calibration })
    }
}

/// A calibrated session.
#[derive(Debug, Clone)]
pub struct Calibrated {
    pub session: Session,
    /// The poses as fitted.
    pub poses: Vec<PoseIn>,
    pub calibration: Calibration,
}

impl Calibrated {
    /// (name, identified value, the std meta stands behind) of each identified
    /// parameter, in the machine's units.
    pub fn parameters(&self) -> Vec<(String, f64, f64)> {
        let rep = &self.calibration.report;
        rep.fit.names.iter().enumerate().map(|(c, n)| (n.clone(), rep.fit.identified[c], rep.reported_std(c))).collect()
    }

    /// The paper's Table 4 on the verify poses (None without verify poses).
    pub fn verification(&self) -> Option<&fit::verify::Table4> {
        self.calibration.report.verification.as_ref()
    }

    /// The full parameter vector of the identified machine: nominal, with the
    /// identified values (as `meta compensate` builds it from `params.parquet`).
    pub fn identified(&self) -> Vec<f64> {
        let rep = &self.calibration.report;
        let mut p = self.session.machine.nominal();
        for (c, &i) in rep.fit.free.iter().enumerate() {
            p[i] = rep.fit.identified[c];
        }
        p
    }

    /// The report, drawn in memory.
    pub fn report(&self) -> anyhow::Result<crate::report::Rendered> {
        crate::report::render(&self.report_data())
    }

    /// What the report is drawn from, as `meta report` reads it from a dataset.
    pub fn report_data(&self) -> crate::report::data::Dataset {
        let (s, c) = (&self.session, &self.calibration);
        let rep = &c.report;
        let mut rejects: Vec<Reject> = s.ingested.rejects.clone();
        rejects.extend(fit::output::fit_rejects(&self.poses, rep));
        let usable: Vec<&fit::resample::Replicate> = rep.replicates.iter().filter(|r| r.usable()).collect();
        crate::report::data::Dataset {
            dir: s.name.clone().into(),
            name: s.name.clone(),
            machine: s.machine.clone(),
            poses: s.ingested.poses.clone(),
            residuals: fit::output::residual_rows(&self.poses, rep),
            params: fit::output::param_rows(&s.machine, rep),
            correlation: fit::output::correlation_rows(rep),
            folds: rep.folds.clone(),
            bootstrap: (0..rep.fit.names.len()).map(|k| usable.iter().map(|r| r.values[k]).collect()).collect(),
            rejects,
            fit: fit::output::fit_json(&s.machine, &self.poses, rep, &c.settings, &s.frame.inputs, &c.warnings),
            frame: s.frame.clone(),
            uncertainty: rep
                .uncertainty
                .as_ref()
                .map(|a| fit::uncertainty_output::json(&s.machine, &rep.fit.free, &rep.fit.identified, a)),
            tcp_map: rep.uncertainty.as_ref().map_or_else(Vec::new, fit::uncertainty_output::rows),
        }
    }

    /// Axis commands that put the identified machine on `targets`.
    pub fn compensate(&self, targets: &crate::compensate::Targets) -> Vec<crate::compensate::Compensated> {
        let machine = &self.session.machine;
        let identified = self.identified();
        let nominal = crate::compensate::stage::nominal_for(
            machine,
            &identified,
            self.session.frame.construction == dataset::frame_json::Construction::Fit,
        );
        crate::compensate::compensate(machine, &nominal, &identified, targets, &Default::default())
    }

    /// The poses as `poses.parquet` has them.
    pub fn pose_rows(&self) -> &[PoseRow] {
        &self.session.ingested.poses
    }
}
