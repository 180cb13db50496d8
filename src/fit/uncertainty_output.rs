//! The assessment as `uncertainty.json` and `tcp_map.parquet`.

use super::assess::Assessment;
use super::tcp_map;
use crate::dataset::uncertainty_json::{EntryJson, ParameterU, TcpRow, TcpSummary, UncertaintyJson, tcp_map_frame};
use crate::machine::Machine;
use std::collections::BTreeMap;

/// The coverage factor of every expanded uncertainty meta states (about 95 %).
pub const K: f64 = 2.0;

/// `uncertainty.json` of `a` for the fit of `machine` with free parameters `free`
/// at `values`.
pub fn json(machine: &Machine, free: &[usize], values: &[f64], a: &Assessment) -> UncertaintyJson {
    let b = &a.budget;
    let parameters = free
        .iter()
        .enumerate()
        .map(|(c, &i)| {
            let contributions: BTreeMap<String, f64> = b
                .entries
                .iter()
                .filter_map(|e| e.covariance.as_ref().map(|v| (e.name.to_string(), v[(c, c)].max(0.0).sqrt())))
                .collect();
            ParameterU {
                name: machine.params[i].name.clone(),
                unit: machine.params[i].unit.as_str().into(),
                value: values[c],
                u_c: b.u(c),
                expanded: K * b.u(c),
                contributions,
                correction_to_20c: b.correction_to_20c.as_ref().map(|g| g[c]),
            }
        })
        .collect();
    let entries = b
        .entries
        .iter()
        .map(|e| EntryJson {
            name: e.name.into(),
            kind: e.kind.into(),
            included: e.covariance.is_some(),
            basis: e.basis.clone(),
            input_u: e.input_u.map(|(u, unit)| (u, unit.to_string())),
        })
        .collect();
    UncertaintyJson {
        schema: crate::dataset::SCHEMA,
        written_by: crate::dataset::writer(),
        method: "GUM (JCGM 100) first order: each input carried to the parameters by the fit's response dθ = C J'W dy, the entries' covariances summed; TCP: V_p = J_p V_θ J_pᵀ".into(),
        coverage_factor: K,
        entries,
        parameters,
        temperature_c: b.temperature_c,
        tcp: summary(a),
        conformity: a.conformity.clone(),
        monte_carlo: a.monte_carlo.clone(),
    }
}

fn summary(a: &Assessment) -> TcpSummary {
    let worst = tcp_map::worst(&a.map);
    let mut us: Vec<f64> = a.map.iter().map(|p| p.expanded_worst).collect();
    us.sort_by(f64::total_cmp);
    TcpSummary {
        points: a.map.len(),
        sampling: a.sampling.clone(),
        max_u_mm: worst.map_or(f64::NAN, |w| w.expanded_worst),
        max_at_joints: worst.map_or_else(Vec::new, |w| w.q.clone()),
        max_at_mm: worst.map_or([f64::NAN; 3], |w| w.position),
        median_u_mm: us.get(us.len() / 2).copied().unwrap_or(f64::NAN),
        max_u_at_measured_mm: a.measured_max_u,
    }
}

/// The map's rows for `tcp_map.parquet`.
pub fn rows(a: &Assessment) -> Vec<TcpRow> {
    let mc = a.monte_carlo.as_ref().map(|m| &m.tcp_u).filter(|u| u.len() == a.map.len());
    a.map
        .iter()
        .enumerate()
        .map(|(k, p)| TcpRow {
            q: p.q.clone(),
            position: p.position,
            u: p.u,
            expanded: p.expanded_worst,
            expanded_mc: mc.map(|u| u[k]),
        })
        .collect()
}

/// The map as a table, a column per joint.
pub fn map_frame(machine: &Machine, a: &Assessment) -> polars::prelude::PolarsResult<polars::prelude::DataFrame> {
    let joints: Vec<String> = machine.joints.iter().map(|j| j.name.clone()).collect();
    tcp_map_frame(&joints, &rows(a))
}
