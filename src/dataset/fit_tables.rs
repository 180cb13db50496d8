//! The tables `meta fit` writes: `params.parquet` (Table 3 with the bootstrap and
//! the frame's share), `correlation.parquet`, `residuals.parquet` (per pose, before
//! and after), `cv.parquet` (a row per fold) and `bootstrap.parquet` (a row per
//! replicate). Each is a typed row written and read back here.

use crate::table;
use polars::prelude::*;
use std::path::Path;

pub const COMPONENTS: [&str; 6] = ["x", "y", "z", "i", "j", "k"];

/// One identified parameter: Table 3 with the bootstrap and the frame's share.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamRow {
    pub name: String,
    pub unit: String,
    pub nominal: f64,
    pub identified: f64,
    pub deviation: f64,
    /// The fit's covariance std, `(J'WJ)^-1` (the paper's; a robust loss's sandwich).
    pub std: f64,
    /// The std the report stands behind: `std` scaled by sqrt(reduced chi2) where that
    /// is far from 1 (`FitReport::reported_std`), else `std`.
    pub std_reported: f64,
    /// `std_reported` in % of the identified value.
    pub std_pct: f64,
    /// What the base frame's uncertainty adds (NaN when not known).
    pub std_frame: f64,
    pub std_total: f64,
    /// The sandwich std with the poses as clusters and the frame's share (NaN when not
    /// known): what the poses' own residuals say, whatever the sigmas say.
    pub std_cluster: f64,
    pub boot_mean: f64,
    pub boot_std: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    pub boot_std_ratio: f64,
    /// None without a bootstrap.
    pub boot_flagged: Option<bool>,
}

/// One fold of the cross-validation: fitted on the other K-1 folds from nominal,
/// evaluated on itself.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FoldResult {
    pub fold: usize,
    pub n_train: usize,
    pub n_test: usize,
    /// The solver's termination, or `error: ...` when the fold could not be fitted.
    pub termination: String,
    pub converged: bool,
    pub iterations: usize,
    /// Reduced chi2 of the fit on the training poses.
    pub reduced_chi2: f64,
    /// chi2 per residual on the held-out poses (about 1 when the sigmas are right and
    /// the model does not overfit).
    pub test_chi2_per_residual: f64,
    pub test_position_mean: f64,
    pub test_position_max: f64,
    pub test_orientation_mean: f64,
    pub test_orientation_max: f64,
}

/// One bootstrap replicate: the identify poses resampled with replacement, refitted
/// from the full fit's solution.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Replicate {
    pub replicate: usize,
    pub termination: String,
    pub converged: bool,
    pub iterations: usize,
    pub reduced_chi2: f64,
    /// Values of the free parameters (NaN when the replicate could not be fitted).
    pub values: Vec<f64>,
}

impl Replicate {
    pub fn usable(&self) -> bool {
        self.converged && self.values.iter().all(|v| v.is_finite())
    }
}

/// One pose's residual `measured - model`, before (nominal) and after (identified),
/// and how the pose sits in the identification.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualRow {
    pub pose: String,
    pub verify: bool,
    pub before: [f64; 6],
    pub after: [f64; 6],
    /// In the final fit (an identify pose not rejected).
    pub in_fit: bool,
    /// Rejected as a gross error.
    pub rejected: bool,
    /// A verify pose whose statistic exceeds its threshold.
    pub flagged: bool,
    pub leverage: f64,
    /// sqrt of the internally / externally studentized pose statistic.
    pub studentized_internal: f64,
    pub studentized: f64,
    pub cook: f64,
    /// Internally / externally studentized residual of each component.
    pub t: [f64; 6],
    pub t_external: [f64; 6],
}

/// Position and orientation error norms of a residual.
pub fn norms(r: &[f64; 6]) -> (f64, f64) {
    ((r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt(), (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]).sqrt())
}

fn f64s(name: &str, v: Vec<f64>) -> Column {
    Column::new(name.into(), v)
}

pub fn params_frame(rows: &[ParamRow]) -> PolarsResult<DataFrame> {
    let f = |pick: fn(&ParamRow) -> f64| rows.iter().map(pick).collect::<Vec<_>>();
    DataFrame::new(
        rows.len(),
        vec![
            Column::new("name".into(), rows.iter().map(|r| r.name.as_str()).collect::<Vec<_>>()),
            Column::new("unit".into(), rows.iter().map(|r| r.unit.as_str()).collect::<Vec<_>>()),
            f64s("nominal", f(|r| r.nominal)),
            f64s("identified", f(|r| r.identified)),
            f64s("deviation", f(|r| r.deviation)),
            f64s("std", f(|r| r.std)),
            f64s("std_reported", f(|r| r.std_reported)),
            f64s("std_pct", f(|r| r.std_pct)),
            f64s("std_frame", f(|r| r.std_frame)),
            f64s("std_total", f(|r| r.std_total)),
            f64s("std_cluster", f(|r| r.std_cluster)),
            f64s("boot_mean", f(|r| r.boot_mean)),
            f64s("boot_std", f(|r| r.boot_std)),
            f64s("ci_low", f(|r| r.ci_low)),
            f64s("ci_high", f(|r| r.ci_high)),
            f64s("boot_std_ratio", f(|r| r.boot_std_ratio)),
            Column::new("boot_flagged".into(), rows.iter().map(|r| r.boot_flagged).collect::<Vec<_>>()),
        ],
    )
}

pub fn read_params(path: &Path) -> anyhow::Result<Vec<ParamRow>> {
    let df = table::read_parquet(path)?;
    let col = |n: &str| table::f64_column(&df, n, path);
    let (names, units) = (table::str_column(&df, "name", path)?, table::str_column(&df, "unit", path)?);
    let (nom, idf, dev, std, pct) =
        (col("nominal")?, col("identified")?, col("deviation")?, col("std")?, col("std_pct")?);
    let (sf, st) = (col("std_frame")?, col("std_total")?);
    let (bm, bs, lo, hi, ratio) =
        (col("boot_mean")?, col("boot_std")?, col("ci_low")?, col("ci_high")?, col("boot_std_ratio")?);
    let flagged = col("boot_flagged")?;
    // a dataset fitted before the column existed
    let cluster = col("std_cluster").unwrap_or_else(|_| vec![f64::NAN; names.len()]);
    let reported = col("std_reported").unwrap_or_else(|_| std.clone());
    Ok((0..names.len())
        .map(|i| ParamRow {
            name: names[i].clone(),
            unit: units[i].clone(),
            nominal: nom[i],
            identified: idf[i],
            deviation: dev[i],
            std: std[i],
            std_reported: reported[i],
            std_pct: pct[i],
            std_frame: sf[i],
            std_total: st[i],
            std_cluster: cluster[i],
            boot_mean: bm[i],
            boot_std: bs[i],
            ci_low: lo[i],
            ci_high: hi[i],
            boot_std_ratio: ratio[i],
            boot_flagged: flagged[i].is_finite().then_some(flagged[i] > 0.5),
        })
        .collect())
}

/// The correlation matrix, a column per parameter.
pub fn correlation_frame(names: &[String], rho: &[Vec<f64>]) -> PolarsResult<DataFrame> {
    let mut cols = vec![Column::new("name".into(), names.to_vec())];
    for (c, n) in names.iter().enumerate() {
        cols.push(f64s(n, rho.iter().map(|row| row[c]).collect()));
    }
    DataFrame::new(names.len(), cols)
}

/// Rows in the order of `names`.
pub fn read_correlation(path: &Path, names: &[String]) -> anyhow::Result<Vec<Vec<f64>>> {
    let df = table::read_parquet(path)?;
    let cols: Vec<Vec<f64>> = names.iter().map(|n| table::f64_column(&df, n, path)).collect::<anyhow::Result<_>>()?;
    Ok((0..names.len()).map(|r| cols.iter().map(|c| c.get(r).copied().unwrap_or(f64::NAN)).collect()).collect())
}

pub fn residuals_frame(rows: &[ResidualRow]) -> PolarsResult<DataFrame> {
    let mut cols = vec![
        Column::new("pose".into(), rows.iter().map(|r| r.pose.as_str()).collect::<Vec<_>>()),
        Column::new(
            "set".into(),
            rows.iter().map(|r| if r.verify { "verify" } else { "identify" }).collect::<Vec<_>>(),
        ),
    ];
    for (tag, pick) in
        [("before", (|r: &ResidualRow| r.before) as fn(&ResidualRow) -> [f64; 6]), ("after", |r| r.after)]
    {
        for (k, c) in COMPONENTS.iter().enumerate() {
            cols.push(f64s(&format!("d{c}_{tag}"), rows.iter().map(|r| pick(r)[k]).collect()));
        }
        let n: Vec<(f64, f64)> = rows.iter().map(|r| norms(&pick(r))).collect();
        cols.push(f64s(&format!("position_{tag}"), n.iter().map(|e| e.0).collect()));
        cols.push(f64s(&format!("orientation_{tag}"), n.iter().map(|e| e.1).collect()));
    }
    cols.push(Column::new("in_fit".into(), rows.iter().map(|r| r.in_fit).collect::<Vec<_>>()));
    cols.push(Column::new("rejected".into(), rows.iter().map(|r| r.rejected).collect::<Vec<_>>()));
    cols.push(Column::new("flagged".into(), rows.iter().map(|r| r.flagged).collect::<Vec<_>>()));
    cols.push(f64s("leverage", rows.iter().map(|r| r.leverage).collect()));
    cols.push(f64s("studentized_internal", rows.iter().map(|r| r.studentized_internal).collect()));
    cols.push(f64s("studentized", rows.iter().map(|r| r.studentized).collect()));
    cols.push(f64s("cook", rows.iter().map(|r| r.cook).collect()));
    for (k, c) in COMPONENTS.iter().enumerate() {
        cols.push(f64s(&format!("t{c}"), rows.iter().map(|r| r.t[k]).collect()));
    }
    for (k, c) in COMPONENTS.iter().enumerate() {
        cols.push(f64s(&format!("t{c}_external"), rows.iter().map(|r| r.t_external[k]).collect()));
    }
    DataFrame::new(rows.len(), cols)
}

pub fn read_residuals(path: &Path) -> anyhow::Result<Vec<ResidualRow>> {
    let df = table::read_parquet(path)?;
    let six = |tag: &str| -> anyhow::Result<Vec<Vec<f64>>> {
        COMPONENTS.iter().map(|c| table::f64_column(&df, &format!("d{c}_{tag}"), path)).collect()
    };
    let (before, after) = (six("before")?, six("after")?);
    let pose = table::str_column(&df, "pose", path)?;
    let set = table::str_column(&df, "set", path)?;
    let c = |n: &str| table::f64_column(&df, n, path);
    let (in_fit, rejected, flagged) = (c("in_fit")?, c("rejected")?, c("flagged")?);
    let (lev, si, se, cook) = (c("leverage")?, c("studentized_internal")?, c("studentized")?, c("cook")?);
    let t: Vec<Vec<f64>> = COMPONENTS.iter().map(|k| c(&format!("t{k}"))).collect::<anyhow::Result<_>>()?;
    let te: Vec<Vec<f64>> = COMPONENTS.iter().map(|k| c(&format!("t{k}_external"))).collect::<anyhow::Result<_>>()?;
    Ok((0..df.height())
        .map(|r| ResidualRow {
            pose: pose[r].clone(),
            verify: set[r] == "verify",
            before: std::array::from_fn(|k| before[k][r]),
            after: std::array::from_fn(|k| after[k][r]),
            in_fit: in_fit[r] > 0.5,
            rejected: rejected[r] > 0.5,
            flagged: flagged[r] > 0.5,
            leverage: lev[r],
            studentized_internal: si[r],
            studentized: se[r],
            cook: cook[r],
            t: std::array::from_fn(|k| t[k][r]),
            t_external: std::array::from_fn(|k| te[k][r]),
        })
        .collect())
}

pub fn cv_frame(f: &[FoldResult]) -> PolarsResult<DataFrame> {
    let col = |name: &str, pick: fn(&FoldResult) -> f64| f64s(name, f.iter().map(pick).collect());
    DataFrame::new(
        f.len(),
        vec![
            Column::new("fold".into(), f.iter().map(|x| x.fold as u32).collect::<Vec<_>>()),
            Column::new("n_train".into(), f.iter().map(|x| x.n_train as u32).collect::<Vec<_>>()),
            Column::new("n_test".into(), f.iter().map(|x| x.n_test as u32).collect::<Vec<_>>()),
            Column::new("termination".into(), f.iter().map(|x| x.termination.as_str()).collect::<Vec<_>>()),
            Column::new("converged".into(), f.iter().map(|x| x.converged).collect::<Vec<_>>()),
            Column::new("iterations".into(), f.iter().map(|x| x.iterations as u32).collect::<Vec<_>>()),
            col("reduced_chi2", |x| x.reduced_chi2),
            col("test_chi2_per_residual", |x| x.test_chi2_per_residual),
            col("position_mean", |x| x.test_position_mean),
            col("position_max", |x| x.test_position_max),
            col("orientation_mean", |x| x.test_orientation_mean),
            col("orientation_max", |x| x.test_orientation_max),
        ],
    )
}

pub fn read_cv(path: &Path) -> anyhow::Result<Vec<FoldResult>> {
    let df = table::read_parquet(path)?;
    if df.height() == 0 {
        return Ok(Vec::new());
    }
    let c = |n: &str| table::f64_column(&df, n, path);
    let (fold, n_train, n_test, conv, iters) =
        (c("fold")?, c("n_train")?, c("n_test")?, c("converged")?, c("iterations")?);
    let (red, chi, pm, px, om, ox) = (
        c("reduced_chi2")?,
        c("test_chi2_per_residual")?,
        c("position_mean")?,
        c("position_max")?,
        c("orientation_mean")?,
        c("orientation_max")?,
    );
    let term = table::str_column(&df, "termination", path)?;
    Ok((0..df.height())
        .map(|r| FoldResult {
            fold: fold[r] as usize,
            n_train: n_train[r] as usize,
            n_test: n_test[r] as usize,
            termination: term[r].clone(),
            converged: conv[r] > 0.5,
            iterations: iters[r] as usize,
            reduced_chi2: red[r],
            test_chi2_per_residual: chi[r],
            test_position_mean: pm[r],
            test_position_max: px[r],
            test_orientation_mean: om[r],
            test_orientation_max: ox[r],
        })
        .collect())
}

pub fn bootstrap_frame(names: &[String], r: &[Replicate]) -> PolarsResult<DataFrame> {
    let mut cols = vec![
        Column::new("replicate".into(), r.iter().map(|x| x.replicate as u32).collect::<Vec<_>>()),
        Column::new("termination".into(), r.iter().map(|x| x.termination.as_str()).collect::<Vec<_>>()),
        Column::new("converged".into(), r.iter().map(|x| x.converged).collect::<Vec<_>>()),
        Column::new("iterations".into(), r.iter().map(|x| x.iterations as u32).collect::<Vec<_>>()),
        f64s("reduced_chi2", r.iter().map(|x| x.reduced_chi2).collect()),
    ];
    for (c, n) in names.iter().enumerate() {
        cols.push(f64s(n, r.iter().map(|x| x.values[c]).collect()));
    }
    DataFrame::new(r.len(), cols)
}

pub fn read_bootstrap(path: &Path, names: &[String]) -> anyhow::Result<Vec<Replicate>> {
    let df = table::read_parquet(path)?;
    if df.height() == 0 {
        return Ok(Vec::new());
    }
    let c = |n: &str| table::f64_column(&df, n, path);
    let (rep, conv, iters, red) = (c("replicate")?, c("converged")?, c("iterations")?, c("reduced_chi2")?);
    let term = table::str_column(&df, "termination", path)?;
    let values: Vec<Vec<f64>> = names.iter().map(|n| c(n)).collect::<anyhow::Result<_>>()?;
    Ok((0..df.height())
        .map(|r| Replicate {
            replicate: rep[r] as usize,
            termination: term[r].clone(),
            converged: conv[r] > 0.5,
            iterations: iters[r] as usize,
            reduced_chi2: red[r],
            values: values.iter().map(|v| v[r]).collect(),
        })
        .collect())
}
