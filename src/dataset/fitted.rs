//! A fitted dataset's model: the identified parameter vector from params.parquet,
//! checked against fit.json, and the nominal model that stands in the same frame.

use super::{Dataset, fit_tables};
use crate::error::DataError;
use crate::machine::Machine;

/// The identified model: nominal values with the identified ones from params.parquet,
/// which must be the table of this dataset's fit (fit.json records its hash) and hold
/// every parameter the fit identified: a parameter missing would be compensated at
/// nominal, silently.
pub fn identified_params(ds: &Dataset, machine: &Machine) -> anyhow::Result<Vec<f64>> {
    let path = ds.path(super::PARAMS);
    let fit = ds.fit()?;
    fit.check_table(&path, super::PARAMS)?;
    let rows = fit_tables::read_params(&path)?;
    let names: Vec<&str> = rows.iter().map(|r| r.name.as_str()).collect();
    if let Some(missing) = fit.parameters.iter().find(|n| !names.contains(&n.as_str())) {
        return Err(DataError(format!(
            "{}: the fit identified `{missing}`, which the table does not hold: run `meta fit` again",
            path.display()
        ))
        .into());
    }
    let mut p = machine.nominal();
    for r in rows {
        let i = machine.param_index(&r.name).ok_or_else(|| {
            DataError(format!(
                "{}: parameter `{}` is not in machine {}: run `meta fit` again",
                path.display(),
                r.name,
                machine.name
            ))
        })?;
        if !r.identified.is_finite() {
            return Err(DataError(format!(
                "{}: `{}` is not a finite number: run `meta fit` again",
                path.display(),
                r.name
            ))
            .into());
        }
        p[i] = r.identified;
    }
    Ok(p)
}

/// The nominal model compensation starts from: the machine's nominal, and where the
/// base frame was identified with the model, that frame as identified (it is where the
/// session measured from, not an error of the machine: the nominal model stands there
/// too, and the targets are in that frame).
pub fn nominal_for(machine: &Machine, identified: &[f64], frame_identified: bool) -> Vec<f64> {
    let mut nominal = machine.nominal();
    if frame_identified && let Some(base) = machine.links.first() {
        for (_, f) in base.fields() {
            for &(p, _) in &f.params {
                nominal[p] = identified[p];
            }
        }
    }
    nominal
}
