//! The fit stage: a processed dataset's poses identified, verified, cross-validated
//! and bootstrapped, the results written beside them. The machine comes from the
//! dataset; nothing is printed.

use super::{FitReport, PoseIn, Request, Settings};
use crate::dataset::{self, Dataset, InputHash};
use crate::error::DataError;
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
    let mut settings = Settings::new(&machine, request)?;
    settings.frame_uncertainty = super::frame_uncertainty::from_frame(&frame, &machine);
    if frame.construction == crate::dataset::frame_json::Construction::Fit {
        // the base frame is identified with the model: positions in tracker
        // coordinates, with the orientation where every pose measures one (a 6-DoF
        // probe; else positions only: a tool axis is not measured by a table), and a
        // start registered onto the poses
        // (an SA session keeps its lines and measures the tool axis with P and P')
        if frame.lines.is_empty() && !poses.iter().all(|p| p.obs.rot.is_some()) {
            settings.sigma = crate::identify::position_only(settings.sigma);
        }
        let ident: Vec<crate::identify::Observation> =
            poses.iter().filter(|p| !p.verify).map(|p| p.obs.clone()).collect();
        let reg = crate::identify::registration::start(&machine, &machine.nominal(), &ident)
            .map_err(|e| DataError(format!("{}: {e}", shown.display())))?;
        // sigmas that differ per axis are along the machine's axes, and the poses are
        // in the tracker's: the residuals are weighed along the registered base axes
        // (equal sigmas are the same in any axes, and a point's own std is exact in
        // the tracker's)
        let s = settings.sigma;
        let axis_differs = crate::identify::axis_measured(&s) && !(s[3] == s[4] && s[4] == s[5]);
        if !(s[0] == s[1] && s[1] == s[2]) || axis_differs {
            let axes = crate::identify::registration::base_axes(&machine, &reg.start);
            for p in &mut poses {
                p.obs.axes = axes;
            }
        }
        settings.start = Some(reg.start);
    }
    let mut inputs: Vec<InputHash> = frame.inputs.clone();
    for name in [dataset::POSES, dataset::MACHINE] {
        inputs.push(dataset::hash(name, &dataset::read_bytes(&ds.path(name), "ingest")?));
    }
    let mut auto = Vec::new();
    if machine.auto_identify {
        let (free, fixed) = super::auto_free(&machine, &poses, &settings)
            .map_err(|e| DataError(format!("{}: {e}", shown.display())))?;
        settings.free = free;
        if !fixed.is_empty() {
            auto.push(format!(
                "identify = \"auto\": {} held at {}, which these poses cannot separate from the other parameters (the identifiability analysis' proposal)",
                fixed.join(", "),
                if settings.start.is_some() { "the start (nominal, the base frame registered)" } else { "nominal" }
            ));
        }
    }
    let mut report = super::run(&machine, &poses, &settings, progress)
        .map_err(|e| DataError(format!("{}: {e}", shown.display())))?;
    if frame.construction == crate::dataset::frame_json::Construction::Fit {
        // the frame is identified with the model: its uncertainty is in the covariance
        report.std_frame = Some(vec![0.0; report.fit.free.len()]);
    }
    let mut warnings = auto;
    warnings.extend(super::warnings::warnings(&machine, &poses, &report));
    super::output::write_all(dir, &machine, &poses, &report, &settings, &inputs, &warnings)
        .map_err(|e| e.context(format!("writing the fit to {}", shown.display())))?;
    Ok(Fitted { machine, poses, report, settings, warnings })
}
