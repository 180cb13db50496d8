//! What a report is drawn from: the outputs of `meta ingest` and `meta fit` in one
//! processed dataset folder, read back through polars.

use crate::table;
use std::path::{Path, PathBuf};

pub struct Residuals {
    pub verify: Vec<bool>,
    pub before: Vec<[f64; 6]>,
    pub after: Vec<[f64; 6]>,
}

#[derive(Debug, Clone)]
pub struct Param {
    pub name: String,
    pub unit: String,
    pub nominal: f64,
    pub identified: f64,
    pub std: f64,
    /// Std due to the base frame's uncertainty (NaN when not known).
    pub std_frame: f64,
    pub std_pct: f64,
    pub boot_mean: f64,
    pub boot_std: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    pub ratio: f64,
}

pub struct Fold {
    pub fold: usize,
    pub converged: bool,
    pub termination: String,
    pub position_mean: f64,
    pub orientation_mean: f64,
}

pub struct Reject {
    pub source: String,
    pub line: Option<u64>,
    pub name: String,
    pub reason: String,
}

pub struct Dataset {
    pub dir: PathBuf,
    pub name: String,
    pub poses: Vec<crate::fit::PoseIn>,
    pub residuals: Residuals,
    pub params: Vec<Param>,
    pub correlation: Vec<Vec<f64>>,
    pub folds: Vec<Fold>,
    /// Converged replicates' values, per parameter.
    pub bootstrap: Vec<Vec<f64>>,
    pub rejects: Vec<Reject>,
    pub fit: serde_json::Value,
    pub frame: serde_json::Value,
}

fn json(path: &Path) -> anyhow::Result<serde_json::Value> {
    let bytes = std::fs::read(path).map_err(|e| {
        crate::cli::DataError(format!("cannot read {}: {e} (run `meta ingest` and `meta fit` first)", path.display()))
    })?;
    Ok(serde_json::from_slice(&bytes)
        .map_err(|e| crate::cli::DataError(format!("{}: not valid JSON ({e}): run the stage again", path.display())))?)
}

fn six(df: &polars::prelude::DataFrame, names: [String; 6], path: &Path) -> anyhow::Result<Vec<[f64; 6]>> {
    let cols: Vec<Vec<f64>> = names.iter().map(|n| table::f64_column(df, n, path)).collect::<anyhow::Result<_>>()?;
    Ok((0..df.height()).map(|r| std::array::from_fn(|k| cols[k][r])).collect())
}

pub fn load(dir: &Path, machine: &crate::machine::Machine) -> anyhow::Result<Dataset> {
    let fit = json(&dir.join("fit.json"))?;
    let frame = json(&dir.join("frame.json"))?;
    let comps = ["x", "y", "z", "i", "j", "k"];

    let poses = crate::fit::output::load_poses(&dir.join("poses.parquet"), machine)?;

    let p = dir.join("residuals.parquet");
    let df = table::read_parquet(&p)?;
    let residuals = Residuals {
        verify: table::str_column(&df, "set", &p)?.iter().map(|s| s == "verify").collect(),
        before: six(&df, comps.map(|c| format!("d{c}_before")), &p)?,
        after: six(&df, comps.map(|c| format!("d{c}_after")), &p)?,
    };

    let p = dir.join("params.parquet");
    let df = table::read_parquet(&p)?;
    let col = |n: &str| table::f64_column(&df, n, &p);
    let (names, units) = (table::str_column(&df, "name", &p)?, table::str_column(&df, "unit", &p)?);
    let (nom, idf, std, pct) = (col("nominal")?, col("identified")?, col("std")?, col("std_pct")?);
    let std_frame = col("std_frame")?;
    let (bm, bs, lo, hi, ratio) =
        (col("boot_mean")?, col("boot_std")?, col("ci_low")?, col("ci_high")?, col("boot_std_ratio")?);
    let params: Vec<Param> = (0..names.len())
        .map(|i| Param {
            name: names[i].clone(),
            unit: units[i].clone(),
            nominal: nom[i],
            identified: idf[i],
            std: std[i],
            std_frame: std_frame[i],
            std_pct: pct[i],
            boot_mean: bm[i],
            boot_std: bs[i],
            ci_low: lo[i],
            ci_high: hi[i],
            ratio: ratio[i],
        })
        .collect();

    let p = dir.join("correlation.parquet");
    let df = table::read_parquet(&p)?;
    let correlation: Vec<Vec<f64>> =
        params.iter().map(|q| table::f64_column(&df, &q.name, &p)).collect::<anyhow::Result<_>>()?;

    let p = dir.join("cv.parquet");
    let df = table::read_parquet(&p)?;
    let folds = if df.height() == 0 {
        Vec::new()
    } else {
        let (f, c, t) = (
            table::f64_column(&df, "fold", &p)?,
            table::f64_column(&df, "converged", &p)?,
            table::str_column(&df, "termination", &p)?,
        );
        let (pm, om) = (table::f64_column(&df, "position_mean", &p)?, table::f64_column(&df, "orientation_mean", &p)?);
        (0..df.height())
            .map(|r| Fold {
                fold: f[r] as usize,
                converged: c[r] > 0.5,
                termination: t[r].clone(),
                position_mean: pm[r],
                orientation_mean: om[r],
            })
            .collect()
    };

    let p = dir.join("bootstrap.parquet");
    let df = table::read_parquet(&p)?;
    let bootstrap = if df.height() == 0 {
        vec![Vec::new(); params.len()]
    } else {
        let conv = table::f64_column(&df, "converged", &p)?;
        params
            .iter()
            .map(|q| {
                let v = table::f64_column(&df, &q.name, &p)?;
                Ok(v.into_iter().zip(&conv).filter(|(x, c)| **c > 0.5 && x.is_finite()).map(|(x, _)| x).collect())
            })
            .collect::<anyhow::Result<_>>()?
    };

    let p = dir.join("rejects.parquet");
    let df = table::read_parquet(&p)?;
    let lines = table::f64_column(&df, "line", &p)?;
    let (src, nm, why) = (
        table::str_column(&df, "source", &p)?,
        table::str_column(&df, "name", &p)?,
        table::str_column(&df, "reason", &p)?,
    );
    let rejects = (0..df.height())
        .map(|r| Reject {
            source: src[r].clone(),
            line: lines[r].is_finite().then_some(lines[r] as u64),
            name: nm[r].clone(),
            reason: why[r].clone(),
        })
        .collect();

    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "dataset".into());
    Ok(Dataset {
        dir: dir.to_path_buf(),
        name,
        poses,
        residuals,
        params,
        correlation,
        folds,
        bootstrap,
        rejects,
        fit,
        frame,
    })
}
