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

// The frames are built column by column in one pass over the rows: a million rows
// read once, not once per column.

pub fn poses_frame(machine: &Machine, ing: &Ingested) -> PolarsResult<DataFrame> {
    let p = &ing.poses;
    let order = axis_column_order(machine);
    let n = p.len();
    let mut pose = Vec::with_capacity(n);
    let mut set = Vec::with_capacity(n);
    let mut q: Vec<Vec<f64>> = vec![Vec::with_capacity(n); order.len()];
    let mut v: [Vec<f64>; 7] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut commanded = Vec::with_capacity(n);
    for r in p {
        pose.push(r.pose.as_str());
        set.push(r.set.as_str());
        for (c, &j) in q.iter_mut().zip(&order) {
            c.push(r.q[j]);
        }
        for k in 0..3 {
            v[k].push(r.xyz[k]);
            v[3 + k].push(r.ijk[k]);
        }
        v[6].push(r.retract_measured);
        commanded.push(r.retract_commanded);
    }
    let mut cols = vec![Column::new("pose".into(), pose), Column::new("set".into(), set)];
    for (c, &j) in q.into_iter().zip(&order) {
        cols.push(col_f64(&machine.joints[j].name, c));
    }
    for (c, name) in v.into_iter().zip(["x", "y", "z", "i", "j", "k", "retract_measured"]) {
        cols.push(col_f64(name, c));
    }
    cols.push(Column::new("retract_commanded".into(), commanded));
    for (k, name) in ["temperature_c", "pressure_hpa", "humidity_pct"].iter().enumerate() {
        let v: Vec<Option<f64>> = p.iter().map(|r| r.env.map(|e| e[k]).filter(|x| x.is_finite())).collect();
        cols.push(Column::new((*name).into(), v));
    }
    DataFrame::new(n, cols)
}

pub fn points_frame(ing: &Ingested) -> PolarsResult<DataFrame> {
    let p = &ing.points;
    let n = p.len();
    let mut source = Vec::with_capacity(n);
    let mut line = Vec::with_capacity(n);
    let mut collection = Vec::with_capacity(n);
    let mut group = Vec::with_capacity(n);
    let mut name = Vec::with_capacity(n);
    let mut role = Vec::with_capacity(n);
    let mut v: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(n));
    for r in p {
        source.push(r.source.as_ref());
        line.push(r.line as u64);
        collection.push(r.collection.as_deref());
        group.push(r.group.as_deref());
        name.push(r.name.as_str());
        role.push(r.role.map(|x| x.as_str()));
        for k in 0..3 {
            v[k].push(r.tracker[k]);
            v[3 + k].push(r.base[k]);
        }
    }
    let mut cols = vec![
        Column::new("source".into(), source),
        Column::new("line".into(), line),
        Column::new("collection".into(), collection),
        Column::new("group".into(), group),
        Column::new("name".into(), name),
        Column::new("role".into(), role),
    ];
    for (c, n) in v.into_iter().zip(["tracker_x", "tracker_y", "tracker_z", "base_x", "base_y", "base_z"]) {
        cols.push(col_f64(n, c));
    }
    DataFrame::new(n, cols)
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
    let (poses, points) = rayon::join(
        || table::write_parquet(&dir.join("poses.parquet"), &mut poses_frame(machine, ing)?),
        || table::write_parquet(&dir.join("points.parquet"), &mut points_frame(ing)?),
    );
    poses?;
    points?;
    table::write_parquet(&dir.join("rejects.parquet"), &mut rejects_frame(ing)?)?;
    crate::atomic::write(&dir.join("frame.json"), frame_json(machine, ing, opts, inputs)?.as_bytes())?;
    Ok(())
}
