//! What a report is drawn from: the outputs of `meta ingest` and `meta fit` in one
//! processed dataset folder, read back typed through the dataset module.

use crate::dataset::fit_tables::{self, FoldResult, ParamRow, ResidualRow};
use crate::dataset::{self, Dataset as Folder, FitJson, FrameJson, PoseRow, Reject};
use crate::machine::Machine;
use std::path::{Path, PathBuf};

pub struct Dataset {
    pub dir: PathBuf,
    pub name: String,
    pub machine: Machine,
    pub poses: Vec<PoseRow>,
    pub residuals: Vec<ResidualRow>,
    pub params: Vec<ParamRow>,
    /// Rows and columns in the order of `params`.
    pub correlation: Vec<Vec<f64>>,
    pub folds: Vec<FoldResult>,
    /// Usable replicates' values, per parameter.
    pub bootstrap: Vec<Vec<f64>>,
    pub rejects: Vec<Reject>,
    pub fit: FitJson,
    pub frame: FrameJson,
    /// `uncertainty.json` and `tcp_map.parquet`, where the fit wrote them.
    pub uncertainty: Option<crate::dataset::UncertaintyJson>,
    pub tcp_map: Vec<crate::dataset::uncertainty_json::TcpRow>,
}

/// Read a fitted dataset; `explicit` is a machine given on the command line, which
/// must be the dataset's own.
pub fn load(dir: &Path, explicit: Option<&Machine>) -> anyhow::Result<Dataset> {
    let ds = Folder::new(dir);
    let fit = ds.fit()?;
    let frame = ds.frame()?;
    let machine = ds.machine(explicit)?;
    // the tables are this fit's (fit.json records their hashes)
    for name in [dataset::PARAMS, dataset::CORRELATION, dataset::RESIDUALS, dataset::CV, dataset::BOOTSTRAP] {
        fit.check_table(&ds.path(name), name)?;
    }
    let poses = dataset::records::read_poses(&ds.path(dataset::POSES), &machine)?;
    let residuals = fit_tables::read_residuals(&ds.path(dataset::RESIDUALS))?;
    let params = fit_tables::read_params(&ds.path(dataset::PARAMS))?;
    let names: Vec<String> = params.iter().map(|p| p.name.clone()).collect();
    let correlation = fit_tables::read_correlation(&ds.path(dataset::CORRELATION), &names)?;
    let folds = fit_tables::read_cv(&ds.path(dataset::CV))?;
    let replicates = fit_tables::read_bootstrap(&ds.path(dataset::BOOTSTRAP), &names)?;
    let usable: Vec<&fit_tables::Replicate> = replicates.iter().filter(|r| r.usable()).collect();
    let bootstrap = (0..names.len()).map(|c| usable.iter().map(|r| r.values[c]).collect()).collect();
    let rejects = dataset::records::read_rejects(&ds.path(dataset::REJECTS))?;
    // a dataset fitted before meta wrote them has neither
    let (uncertainty, tcp_map) = if ds.path(dataset::UNCERTAINTY).exists() {
        fit.check_table(&ds.path(dataset::TCP_MAP), dataset::TCP_MAP)?;
        fit.check_table(&ds.path(dataset::UNCERTAINTY), dataset::UNCERTAINTY)?;
        let joints: Vec<String> = machine.joints.iter().map(|j| j.name.clone()).collect();
        (
            Some(dataset::uncertainty_json::read(&ds.path(dataset::UNCERTAINTY))?),
            dataset::uncertainty_json::read_tcp_map(&ds.path(dataset::TCP_MAP), &joints)?,
        )
    } else {
        (None, Vec::new())
    };
    Ok(Dataset {
        dir: dir.to_path_buf(),
        name: ds.name(),
        machine,
        poses,
        residuals,
        params,
        correlation,
        folds,
        bootstrap,
        rejects,
        fit,
        frame,
        uncertainty,
        tcp_map,
    })
}
