//! What ingest writes: `poses.parquet`, `points.parquet`, `rejects.parquet` and
//! `frame.json`. The column names are a contract users script against.

use super::session::{IngestOptions, Ingested};
use crate::machine::Machine;
use crate::simulate::sa_writer::axis_column_order;
use crate::table;
use polars::prelude::*;
use std::path::Path;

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

fn col_f64(name: &str, v: Vec<f64>) -> Column {
    Column::new(name.into(), v)
}

pub fn poses_frame(machine: &Machine, ing: &Ingested) -> PolarsResult<DataFrame> {
    let p = &ing.poses;
    let mut cols = vec![
        Column::new("pose".into(), p.iter().map(|r| r.pose.clone()).collect::<Vec<_>>()),
        Column::new("set".into(), p.iter().map(|r| r.set.as_str()).collect::<Vec<_>>()),
    ];
    for j in axis_column_order(machine) {
        cols.push(col_f64(&machine.joints[j].name, p.iter().map(|r| r.q[j]).collect()));
    }
    for (k, n) in ["x", "y", "z"].iter().enumerate() {
        cols.push(col_f64(n, p.iter().map(|r| r.xyz[k]).collect()));
    }
    for (k, n) in ["i", "j", "k"].iter().enumerate() {
        cols.push(col_f64(n, p.iter().map(|r| r.ijk[k]).collect()));
    }
    cols.push(col_f64("retract_measured", p.iter().map(|r| r.retract_measured).collect()));
    cols.push(Column::new("retract_commanded".into(), p.iter().map(|r| r.retract_commanded).collect::<Vec<_>>()));
    DataFrame::new(p.len(), cols)
}

pub fn points_frame(ing: &Ingested) -> PolarsResult<DataFrame> {
    let p = &ing.points;
    let mut cols = vec![
        Column::new("source".into(), p.iter().map(|r| r.source.as_ref()).collect::<Vec<&str>>()),
        Column::new("line".into(), p.iter().map(|r| r.line as u64).collect::<Vec<_>>()),
        Column::new("collection".into(), p.iter().map(|r| r.collection.as_deref()).collect::<Vec<_>>()),
        Column::new("group".into(), p.iter().map(|r| r.group.as_deref()).collect::<Vec<_>>()),
        Column::new("name".into(), p.iter().map(|r| r.name.as_str()).collect::<Vec<_>>()),
        Column::new("role".into(), p.iter().map(|r| r.role.map(|x| x.as_str())).collect::<Vec<_>>()),
    ];
    for (k, n) in ["tracker_x", "tracker_y", "tracker_z"].iter().enumerate() {
        cols.push(col_f64(n, p.iter().map(|r| r.tracker[k]).collect()));
    }
    for (k, n) in ["base_x", "base_y", "base_z"].iter().enumerate() {
        cols.push(col_f64(n, p.iter().map(|r| r.base[k]).collect()));
    }
    DataFrame::new(p.len(), cols)
}

pub fn rejects_frame(ing: &Ingested) -> PolarsResult<DataFrame> {
    let r = &ing.rejects;
    DataFrame::new(
        r.len(),
        vec![
            Column::new("source".into(), r.iter().map(|x| x.source.clone()).collect::<Vec<_>>()),
            Column::new("line".into(), r.iter().map(|x| x.line.map(|l| l as u64)).collect::<Vec<_>>()),
            Column::new("name".into(), r.iter().map(|x| x.name.clone()).collect::<Vec<_>>()),
            Column::new("reason".into(), r.iter().map(|x| x.reason.clone()).collect::<Vec<_>>()),
        ],
    )
}

#[derive(serde::Serialize)]
struct FrameJson<'a> {
    meta_version: &'static str,
    machine: &'a str,
    construction: &'static str,
    construction_note: &'static str,
    origin_tracker_mm: [f64; 3],
    axes_in_tracker: Axes,
    squareness_deg: f64,
    lines: Vec<LineJson<'a>>,
    length_unit: &'a str,
    poses: usize,
    rejects: usize,
    options: &'a IngestOptions,
    inputs: &'a [InputHash],
    warnings: &'a [String],
}

#[derive(serde::Serialize)]
struct Axes {
    x: [f64; 3],
    y: [f64; 3],
    z: [f64; 3],
}

#[derive(serde::Serialize)]
struct LineJson<'a> {
    axis: &'a str,
    points: usize,
    direction_tracker: [f64; 3],
    straightness_rms_mm: f64,
    straightness_max_mm: f64,
    deviations: &'a [(f64, f64)],
}

pub fn frame_json(
    machine: &Machine,
    ing: &Ingested,
    opts: &IngestOptions,
    inputs: &[InputHash],
) -> serde_json::Result<String> {
    let f = &ing.frame;
    let r = f.rotation;
    let out = FrameJson {
        meta_version: env!("CARGO_PKG_VERSION"),
        machine: &machine.name,
        construction: f.construction.as_str(),
        construction_note: match f.construction {
            super::frame::Construction::FirstJoint => {
                "primary axis along the line of the chain's first joint; the second line fixes the plane"
            }
            super::frame::Construction::Paper => {
                "the paper's: x along the second line (lx), z = lx x ly; leaves a systematic error when X and Y are not square"
            }
        },
        origin_tracker_mm: f.origin,
        axes_in_tracker: Axes { x: r[0], y: r[1], z: r[2] },
        squareness_deg: f.squareness_deg,
        lines: f
            .lines
            .iter()
            .map(|l| LineJson {
                axis: &l.joint,
                points: l.points,
                direction_tracker: l.direction,
                straightness_rms_mm: l.rms_mm,
                straightness_max_mm: l.max_mm,
                deviations: &l.deviations,
            })
            .collect(),
        length_unit: &ing.unit,
        poses: ing.poses.len(),
        rejects: ing.rejects.len(),
        options: opts,
        inputs,
        warnings: &ing.warnings,
    };
    serde_json::to_string_pretty(&out)
}

/// Write the four outputs into `dir` (a staging folder: the caller swaps it in whole).
pub fn write_all(
    dir: &Path,
    machine: &Machine,
    ing: &Ingested,
    opts: &IngestOptions,
    inputs: &[InputHash],
) -> anyhow::Result<()> {
    table::write_parquet(&dir.join("poses.parquet"), &mut poses_frame(machine, ing)?)?;
    table::write_parquet(&dir.join("points.parquet"), &mut points_frame(ing)?)?;
    table::write_parquet(&dir.join("rejects.parquet"), &mut rejects_frame(ing)?)?;
    crate::atomic::write(&dir.join("frame.json"), frame_json(machine, ing, opts, inputs)?.as_bytes())?;
    Ok(())
}
