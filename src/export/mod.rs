//! `meta export`: the identified machine in files a controller or another program
//! loads. Each export says where it came from (the dataset, the hash of its fit.json,
//! the meta version, the units and the sign convention), in its files where the format
//! has comments and in an `export.json` record beside them, and what of the machine's
//! errors the format cannot carry. Every file is rendered and checked before the
//! first is written; a file meta did not write is kept unless `--force`.

pub mod grid;
pub mod heidenhain;
pub mod isg;
pub mod iso230;
pub mod iso230_file;
pub mod linuxcnc;
pub mod render;
pub mod sinumerik;
pub mod tables;
pub mod ur_calibration;

use crate::dataset::{self, Dataset, fitted};
use crate::error::UsageError;
use crate::machine::Machine;
use std::path::{Path, PathBuf};

pub use grid::GridRequest;

/// The formats `meta export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// The robot as URDF (ROS): the chain's joint origins and axes as identified,
    /// the joint offsets folded into the origins; kinematics only.
    Urdf,
    /// ROS ur_calibration's kinematics YAML of a Universal Robots arm (six joint
    /// origins, x y z roll pitch yaw).
    UrCalibration,
    /// The machine tool's ISO 230-1 errors: location errors and each axis' component
    /// errors on its grid (.csv or .parquet).
    Iso230,
    /// LinuxCNC COMP_FILEs (type 0), one per joint, and the [JOINT_n] ini lines
    /// (a folder): per-axis positioning only.
    Linuxcnc,
    /// SINUMERIK leadscrew compensation %_N_AX_EEC_INI ($AA_ENC_COMP): per-axis
    /// positioning.
    SinumerikLec,
    /// SINUMERIK cross compensation %_N_NC_CEC_INI ($AN_CEC): straightness and
    /// squareness of the linear axes.
    SinumerikCec,
    /// SINUMERIK swivel data $TC_CARR of the two rotary axes (CYCLE800).
    SinumerikCarr,
    /// ISG / TwinCAT VOLCOMP: the .lis configuration and an ISG_CSV error file (a
    /// folder).
    Isg,
    /// Heidenhain .COM tables per axis and the .CMA assignment (a folder).
    Heidenhain,
}

impl Format {
    /// The format's name, as `--format` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Urdf => "urdf",
            Format::UrCalibration => "ur-calibration",
            Format::Iso230 => "iso230",
            Format::Linuxcnc => "linuxcnc",
            Format::SinumerikLec => "sinumerik-lec",
            Format::SinumerikCec => "sinumerik-cec",
            Format::SinumerikCarr => "sinumerik-carr",
            Format::Isg => "isg",
            Format::Heidenhain => "heidenhain",
        }
    }

    /// The default output's name in the dataset: a file, or a folder for the formats
    /// of several files.
    fn default_out(self, machine: &str) -> String {
        match self {
            Format::Urdf => format!("{machine}.urdf"),
            Format::UrCalibration => format!("{machine}_calibration.yaml"),
            Format::Iso230 => format!("{machine}.iso230.csv"),
            Format::Linuxcnc => "linuxcnc".into(),
            Format::SinumerikLec => "AX_EEC.INI".into(),
            Format::SinumerikCec => "NC_CEC.INI".into(),
            Format::SinumerikCarr => "TC_CARR.SPF".into(),
            Format::Isg => "isg".into(),
            Format::Heidenhain => "heidenhain".into(),
        }
    }

    /// Whether the format writes tables (and takes --axis, --step, --range,
    /// --points-max).
    pub fn has_tables(self) -> bool {
        !matches!(self, Format::Urdf | Format::UrCalibration | Format::SinumerikCarr)
    }

    /// Whether `--out` is a folder of several files.
    pub fn is_folder(self) -> bool {
        matches!(self, Format::Linuxcnc | Format::Isg | Format::Heidenhain)
    }
}

/// The words every file of `meta export` starts its comment with: a file that has
/// them is meta's to replace.
pub const MARK: &str = "Written by meta export";

/// What an export wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Exported {
    pub format: Format,
    /// The main file (or the folder).
    pub file: PathBuf,
    /// Every file written, the record last.
    pub files: Vec<PathBuf>,
    pub dataset: String,
    /// blake3 of the dataset's fit.json.
    pub fit_blake3: String,
    pub written_by: String,
    pub units: String,
    pub sign_convention: String,
    /// The machine's errors this format does not carry, each with its size.
    pub left_out: Vec<String>,
    /// The request: axis, step, range, points.
    pub grid: GridRequestRecord,
}

/// The grid request as recorded.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct GridRequestRecord {
    pub axis: Option<String>,
    pub step: Option<f64>,
    pub range: Option<(f64, f64)>,
    pub points_max: Option<usize>,
}

/// Where a single file's record goes: `<file>.export.json`; a folder's is inside it.
pub fn record_path(file: &Path, folder: bool) -> PathBuf {
    if folder {
        return file.join("export.json");
    }
    let mut name = file.file_name().unwrap_or_default().to_os_string();
    name.push(".export.json");
    file.with_file_name(name)
}

/// The identified machine of a fitted dataset, and the nominal it is compared with.
pub struct Fitted {
    pub machine: Machine,
    pub identified: Vec<f64>,
    pub nominal: Vec<f64>,
    pub fit_blake3: String,
}

/// Read the fitted dataset `dir`.
pub fn fitted(dir: &Path) -> anyhow::Result<Fitted> {
    let ds = Dataset::new(dir);
    let machine = ds.machine(None)?;
    let identified = fitted::identified_params(&ds, &machine)?;
    let frame_fit = ds.frame()?.construction == dataset::frame_json::Construction::Fit;
    let nominal = fitted::nominal_for(&machine, &identified, frame_fit);
    let fit_bytes = dataset::read_bytes(&ds.path(dataset::FIT), "fit")?;
    let fit_blake3 = dataset::hash(dataset::FIT, &fit_bytes).blake3;
    Ok(Fitted { machine, identified, nominal, fit_blake3 })
}

/// Export the fitted dataset `dir` as `format` into `out` (default: in the dataset).
pub fn export(
    dir: &Path,
    format: Format,
    out: Option<&Path>,
    force: bool,
    req: &GridRequest,
) -> anyhow::Result<Exported> {
    if !format.has_tables() && *req != GridRequest::default() {
        return Err(UsageError(format!(
            "--axis, --step, --range and --points-max shape tables; {} writes none: leave them out",
            format.name()
        ))
        .into());
    }
    let f = fitted(dir)?;
    let out = out.map_or_else(|| dir.join(format.default_out(&f.machine.name)), Path::to_path_buf);
    let provenance =
        format!("{MARK} from {} (fit.json blake3 {}), {}.", dir.display(), f.fit_blake3, dataset::writer());
    let parquet = out.extension().is_some_and(|e| e == "parquet");
    let rendered = render::render(&f, format, req, &provenance, parquet).map_err(|e| {
        UsageError(format!("{}: {} cannot be written as {}: {e}", dir.display(), f.machine.name, format.name()))
    })?;
    let folder = format.is_folder();
    let paths: Vec<PathBuf> = rendered
        .files
        .iter()
        .map(|(name, _)| {
            if folder {
                out.join(name)
            } else if name.is_empty() {
                out.clone()
            } else {
                sibling(&out, name)
            }
        })
        .collect();
    if folder && out.is_file() {
        return Err(UsageError(format!(
            "--out {}: is a file; {} writes a folder of files",
            out.display(),
            format.name()
        ))
        .into());
    }
    for p in &paths {
        refuse_inputs(p, dir)?;
        refuse_foreign(p, force, &format.default_out(&f.machine.name))?;
    }
    let record_file = record_path(&out, folder);
    let mut files = paths.clone();
    files.push(record_file.clone());
    let record = Exported {
        format,
        file: out.clone(),
        files,
        dataset: dir.display().to_string(),
        fit_blake3: f.fit_blake3.clone(),
        written_by: dataset::writer(),
        units: rendered.units,
        sign_convention: rendered.sign_convention,
        left_out: rendered.left_out,
        grid: GridRequestRecord {
            axis: req.axis.clone(),
            step: req.step,
            range: req.range,
            points_max: req.points_max,
        },
    };
    let json = serde_json::to_string_pretty(&record)?;
    for (p, (_, bytes)) in paths.iter().zip(&rendered.files) {
        crate::atomic::write(p, bytes).map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))?;
    }
    // the record last: a reader that finds it finds the files it names
    crate::atomic::write(&record_file, json.as_bytes())
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", record_file.display()))?;
    Ok(record)
}

/// `<file>.<suffix>` beside `file`.
fn sibling(file: &Path, suffix: &str) -> PathBuf {
    let mut name = file.file_name().unwrap_or_default().to_os_string();
    name.push(".");
    name.push(suffix);
    file.with_file_name(name)
}

/// The dataset's own files are never an export's output, `--force` or not.
fn refuse_inputs(file: &Path, dir: &Path) -> anyhow::Result<()> {
    let (Some(parent), Some(name)) = (file.parent(), file.file_name().and_then(|n| n.to_str())) else { return Ok(()) };
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    let own = dataset::INGEST_FILES.iter().chain(dataset::FIT_FILES.iter()).any(|f| *f == name)
        || [dataset::RUN, dataset::RUN_KEY, dataset::COMPENSATED, dataset::COMPENSATION_GRID].contains(&name);
    let parent = if parent.as_os_str().is_empty() { Path::new(".") } else { parent };
    if own && same(parent, dir) {
        return Err(UsageError(format!(
            "--out {}: is one of the dataset's own files: choose another name",
            file.display()
        ))
        .into());
    }
    Ok(())
}

/// An existing `file` that meta's export did not write is the user's: kept unless
/// `force`. Files without comments (LinuxCNC's, Heidenhain's) are meta's when the
/// folder's export.json names them.
fn refuse_foreign(file: &Path, force: bool, example: &str) -> anyhow::Result<()> {
    if file.is_dir() {
        return Err(UsageError(format!(
            "--out {}: is a folder: give a file name, e.g. {}",
            file.display(),
            file.join(example).display()
        ))
        .into());
    }
    if force || !file.exists() {
        return Ok(());
    }
    let head = std::fs::read(file).map(|b| String::from_utf8_lossy(&b[..b.len().min(4096)]).into_owned());
    if head.is_ok_and(|h| h.contains(MARK)) || named_by_record(file) {
        return Ok(());
    }
    Err(UsageError(format!(
        "{} exists and was not written by meta export: choose another --out, or add --force to replace it",
        file.display()
    ))
    .into())
}

/// Whether a record of meta's lists `file`: its own `<file>.export.json`, or the
/// export.json of its folder (files without comments: CSV, parquet, LinuxCNC's).
fn named_by_record(file: &Path) -> bool {
    let folder = file.parent().map(|d| d.join("export.json"));
    [Some(record_path(file, false)), folder].into_iter().flatten().any(|record| {
        let Ok(text) = std::fs::read_to_string(record) else { return false };
        let Ok(json) = serde_json::from_str::<serde_json::Value>(&text) else { return false };
        json["files"].as_array().is_some_and(|f| f.iter().any(|p| p.as_str().map(Path::new) == Some(file)))
    })
}
