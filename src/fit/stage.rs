//! The fit stage: a processed dataset's poses identified, verified, cross-validated
//! and bootstrapped, the results written beside them. The machine comes from the
//! dataset; nothing is printed.

use super::{FitReport, PoseIn, Request, Settings};
use crate::dataset::{self, Dataset, InputHash};
use crate::machine::Machine;
use crate::progress::Progress;
use std::path::Path;

/// The poses of a dataset as the fit takes them.
pub fn load_poses(ds: &Dataset, machine: &Machine) -> anyhow::Result<Vec<PoseIn>> {
    let rows = dataset::records::read_poses(&ds.path(dataset::POSES), machine)?;
    Ok(rows.into_iter().map(PoseIn::from).collect())
}

/// A fit as it came out, with what it was run on.
pub struct Fitted {
    pub machine: Machine,
    pub poses: Vec<PoseIn>,
    pub report: FitReport,
    pub settings: Settings,
    pub warnings: Vec<String>,
}

/// Fit the dataset in `dir` and write the outputs beside it. `explicit` is a machine
/// given on the command line: it must be the one the dataset was ingested with.
pub fn fit_dataset(
    dir: &Path,
    explicit: Option<&Machine>,
    request: &Request,
    progress: &dyn Progress,
) -> anyhow::Result<Fitted> {
    fit_staged(dir, dir, explicit, request, progress)
}

/// [`fit_dataset`] of a dataset being assembled in `dir` that will be `shown` (the
/// name messages use).
pub fn fit_staged(
    dir: &Path,
    shown: &Path,
    explicit: Option<&Machine>,
    request: &Request,
    progress: &dyn Progress,
) -> anyhow::Result<Fitted> {
    let ds = Dataset::new(dir);
    progress.stage(&format!("fit {}", shown.display()));
    // the poses first: a folder without them has not been ingested, and says so
    let poses_path = ds.path(dataset::POSES);
    if !poses_path.exists() {
        crate::table::read_parquet(&poses_path)?;
    }
    let machine = ds.machine(explicit)?;
    let mut poses = load_poses(&ds, &machine)?;
    let frame = ds.frame()?;
    let mut inputs: Vec<InputHash> = frame.inputs.clone();
    for name in [dataset::POSES, dataset::MACHINE] {
        inputs.push(dataset::hash(name, &dataset::read_bytes(&ds.path(name), "ingest")?));
    }
    let super::calibrate::Calibration { report, settings, warnings } =
        super::calibrate::calibrate(&machine, &frame, &mut poses, request, progress)
            .map_err(|e| e.context(shown.display().to_string()))?;
    super::output::write_all(dir, &machine, &poses, &report, &settings, &inputs, &warnings)
        .map_err(|e| e.context(format!("writing the fit to {}", shown.display())))?;
    Ok(Fitted { machine, poses, report, settings, warnings })
}
