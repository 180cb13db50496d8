//! A simulated session as files (the SA export(s) or the tracker logs, the axis log,
//! `truth.toml`), written whole; and the identification of a simulated session with
//! the tracker frame known, which `meta simulate --fit` shows.

use super::tracker_writer::{self, TrackerLogSpec};
use super::{Dialect, Placement, Session, SimSpec, sa_writer};
use crate::dataset::Set;
use crate::identify::{self, FitOptions, FitOutcome, IdentifyError, Problem};
use crate::machine::Machine;
use std::path::Path;

/// `truth.toml`: the true machine and tracker placement of a simulated session.
pub fn truth_toml(machine: &Machine, spec: &SimSpec, d: &Dialect) -> anyhow::Result<String> {
    #[derive(serde::Serialize)]
    struct Out<'a> {
        machine: &'a str,
        seed: u64,
        noise_mm: [f64; 3],
        retract_mm: f64,
        parameters: std::collections::BTreeMap<String, f64>,
        tracker: Placement,
        dialect: &'a Dialect,
    }
    let parameters = machine.params.iter().zip(&spec.truth).map(|(p, v)| (p.name.clone(), *v)).collect();
    let out = Out {
        machine: &machine.name,
        seed: spec.seed,
        noise_mm: spec.noise_mm,
        retract_mm: spec.retract_mm,
        parameters,
        tracker: spec.placement,
        dialect: d,
    };
    Ok(format!(
        "# Truth of a session written by meta simulate {}: the true machine and tracker placement.\n{}",
        crate::version::long(),
        toml::to_string(&out)?
    ))
}

/// The files of a session: SA exports in `dialect`, or with `tracker` a tracker log
/// and a timed axis log (and a `dataset.toml` with their clock offset); `truth.toml`.
pub fn files(
    machine: &Machine,
    session: &Session,
    spec: &SimSpec,
    dialect: &Dialect,
    tracker: Option<&TrackerLogSpec>,
) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    // a point the machine's fields cannot place (a field `1/Z` at Z = 0) is no session
    if let Some(p) = session.points.iter().find(|p| !p.tracker.iter().all(|v| v.is_finite())) {
        let q = session
            .poses
            .iter()
            .find(|t| t.id == p.id)
            .map(|t| format!(" at the joints {:?}", t.q))
            .unwrap_or_default();
        return Err(crate::error::DataError(format!(
            "machine {}: the simulated point `{}`{q} is not finite: a field of the machine is not defined there (a division by a joint that is zero?); fix the machine file or narrow the strokes (--stroke)",
            machine.name, p.id
        ))
        .into());
    }
    // a machine with fewer than two prismatic joints (a robot) has no axis lines to
    // build a base frame from: its sessions are ingested with the frame fitted
    let lineless = machine.line_joints().len() < 2;
    let frame = if lineless {
        "# No axis lines (fewer than two prismatic joints): the base frame is identified with the model.\nframe = \"fit\"\n"
    } else {
        ""
    };
    let mut files = match tracker {
        Some(t) => {
            let (mut files, _) = tracker_writer::render(machine, session, t, spec.seed);
            files.push((
                "dataset.toml".into(),
                format!(
                    "# Written by meta simulate: the clock offset of this session's logs.\n{frame}[tracker]\nclock_offset_s = {}\n",
                    t.clock_offset_s
                )
                .into_bytes(),
            ));
            files
        }
        None => {
            let mut files = sa_writer::render(machine, session, dialect);
            if lineless {
                files.push(("dataset.toml".into(), format!("# Written by meta simulate.\n{frame}").into_bytes()));
            }
            files
        }
    };
    files.push(("truth.toml".into(), truth_toml(machine, spec, dialect)?.into_bytes()));
    Ok(files)
}

/// A simulated raw session: every file `meta simulate` may write is its own.
pub const KIND: crate::atomic::Kind = crate::atomic::Kind {
    what: "simulated session",
    owned: &[
        "points.txt",
        "frame.txt",
        "poses.txt",
        "axes.csv",
        "truth.toml",
        "tracker.log.csv",
        "axes.log.csv",
        "dataset.toml",
    ],
    proof: &["truth.toml"],
};

/// Write the files into the session folder `out` (replaced whole).
pub fn write(out: &Path, files: &[(String, Vec<u8>)]) -> anyhow::Result<()> {
    crate::atomic::replace_dir(out, KIND, |dir| -> anyhow::Result<()> {
        for (name, bytes) in files {
            crate::atomic::write(&dir.join(name), bytes)?;
        }
        Ok(())
    })
    .map_err(|e| e.context(format!("writing the session to {}", out.display())))
}

/// The identification of a simulated session with the tracker frame known.
/// Mean (position, orientation) error of a set of poses.
pub type Errors = (f64, f64);

pub struct KnownFrameFit {
    pub fit: FitOutcome,
    pub identify_poses: usize,
    /// Verify poses, and the mean (position, orientation) error before and after.
    pub verification: Option<(usize, Errors, Errors)>,
}

pub fn fit_known_frame(
    machine: &Machine,
    session: &Session,
    spec: &SimSpec,
    free: Vec<usize>,
) -> Result<KnownFrameFit, IdentifyError> {
    let ident = super::observations_known_frame(session, &spec.placement, Set::Identify);
    let verify = super::observations_known_frame(session, &spec.placement, Set::Verify);
    let problem = Problem::new(machine, &ident, free, machine.sigma)?;
    let fit = identify::identify(&problem, &machine.nominal(), &FitOptions::default())?;
    let mean = |params: &[f64]| {
        let r = identify::residuals(machine, params, &verify);
        let n = r.len() as f64;
        let (p, o) = r.iter().map(identify::error_norms).fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        (p / n, o / n)
    };
    let verification = (!verify.is_empty()).then(|| (verify.len(), mean(&machine.nominal()), mean(&fit.params)));
    Ok(KnownFrameFit { fit, identify_poses: ident.len(), verification })
}
