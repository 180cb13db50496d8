//! `meta export`: the identified machine in a file another program loads. Each file
//! says where it came from (the dataset, the hash of its fit.json, the meta version,
//! the units and the sign convention), in the file where the format has comments and
//! in `<file>.export.json` beside it.

pub mod iso230;

use crate::dataset::{self, Dataset, fitted};
use crate::error::UsageError;
use std::path::{Path, PathBuf};

/// The formats `meta export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// The robot as URDF (ROS): the chain's joint origins and axes as identified,
    /// the joint offsets folded into the origins; kinematics only.
    Urdf,
}

impl Format {
    /// The format's name, as `--format` takes it, and the extension of its file.
    pub fn name(self) -> &'static str {
        match self {
            Format::Urdf => "urdf",
        }
    }
}

/// The words every file of `meta export` starts its comment with: a file that has
/// them is meta's to replace.
pub const MARK: &str = "Written by meta export";

/// What an export wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Exported {
    pub format: Format,
    pub file: PathBuf,
    pub dataset: String,
    /// blake3 of the dataset's fit.json.
    pub fit_blake3: String,
    pub written_by: String,
    pub units: String,
    pub sign_convention: String,
}

/// Where `<file>`'s record goes.
pub fn record_path(file: &Path) -> PathBuf {
    let mut name = file.file_name().unwrap_or_default().to_os_string();
    name.push(".export.json");
    file.with_file_name(name)
}

/// Export the fitted dataset `dir` as `format` into `out` (default: beside the
/// dataset's tables, `<machine>.<ext>`). A file at `out` that meta did not write is
/// kept unless `force`.
pub fn export(dir: &Path, format: Format, out: Option<&Path>, force: bool) -> anyhow::Result<Exported> {
    let ds = Dataset::new(dir);
    let machine = ds.machine(None)?;
    let params = fitted::identified_params(&ds, &machine)?;
    let fit_bytes = dataset::read_bytes(&ds.path(dataset::FIT), "fit")?;
    let fit_blake3 = dataset::hash(dataset::FIT, &fit_bytes).blake3;
    let file = out.map_or_else(|| dir.join(format!("{}.{}", machine.name, format.name())), Path::to_path_buf);
    refuse_foreign(&file, force)?;
    let record = Exported {
        format,
        file: file.clone(),
        dataset: dir.display().to_string(),
        fit_blake3,
        written_by: dataset::writer(),
        units: "m and rad (URDF's)".into(),
        sign_convention: "the identified model itself: the joint origins as they are, not corrections to add".into(),
    };
    let header = format!(
        "{MARK} from {} (fit.json blake3 {}), {}.\nThe identified kinematics of {}: every joint origin and axis as calibrated, the joint\noffsets folded into the origins (a joint reads what it read in the measurement). Units:\n{}. Kinematics only: the links carry no visuals or inertias, and the limits are the\nmachine file's strokes with effort and velocity 0 (meta does not know the drives): copy\nthe origins into the maker's URDF, or chain this one under a robot description.\nThe link `measurement` is the frame the poses were measured in; the last link is the\nmeasured point.",
        record.dataset, record.fit_blake3, record.written_by, machine.name, record.units
    );
    let text = match format {
        Format::Urdf => crate::machine::urdf_out::text(&machine, &params, &header).map_err(|e| {
            UsageError(format!("{}: the machine {} cannot be written as URDF: {e}", dir.display(), machine.name))
        })?,
    };
    crate::atomic::write(&file, text.as_bytes()).map_err(|e| anyhow::anyhow!("writing {}: {e}", file.display()))?;
    let json = serde_json::to_string_pretty(&record)?;
    crate::atomic::write(&record_path(&file), json.as_bytes())
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", record_path(&file).display()))?;
    Ok(record)
}

/// An existing `file` that meta's export did not write is the user's: kept unless
/// `force`.
fn refuse_foreign(file: &Path, force: bool) -> anyhow::Result<()> {
    if file.is_dir() {
        return Err(UsageError(format!(
            "--out {}: is a folder: give a file name, e.g. {}/robot.urdf",
            file.display(),
            file.display()
        ))
        .into());
    }
    if force || !file.exists() {
        return Ok(());
    }
    let head = std::fs::read(file).map(|b| String::from_utf8_lossy(&b[..b.len().min(4096)]).into_owned());
    if head.is_ok_and(|h| h.contains(MARK)) {
        return Ok(());
    }
    Err(UsageError(format!(
        "{} exists and was not written by meta export: choose another --out, or add --force to replace it",
        file.display()
    ))
    .into())
}
