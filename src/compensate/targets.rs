//! Compensation targets: a CSV of desired TCP poses (`x,y,z,i,j,k`, base frame) or of
//! a program's nominal commands (one column per axis), units in brackets as every
//! other input of meta takes them (the units module).

use super::Targets;
use crate::error::DataError;
use crate::machine::{JointKind, Machine};
use crate::table;
use crate::units;
use polars::prelude::*;
use std::path::Path;

/// Read targets from the bytes of a CSV; `path` names it in messages.
pub fn parse(bytes: Vec<u8>, path: &Path, machine: &Machine) -> anyhow::Result<Targets> {
    let df = CsvReadOptions::default()
        .with_has_header(true)
        .into_reader_with_file_handle(std::io::Cursor::new(bytes))
        .finish()
        .map_err(|e| DataError(format!("{}: not a readable CSV of targets: {e}", path.display())))?;
    let cols: Vec<(String, String, String)> = df
        .get_column_names()
        .iter()
        .map(|c| {
            let (n, u) = units::split_header(c.as_str());
            (c.to_string(), n, u)
        })
        .collect();
    // pose columns: x y z lengths, i j k unit-vector components (no unit, or `1`)
    let col = |name: &str, length: Option<bool>| -> anyhow::Result<Option<Vec<f64>>> {
        let Some((raw, _, unit)) = cols.iter().find(|(_, n, _)| n.eq_ignore_ascii_case(name)) else { return Ok(None) };
        let f = match length {
            Some(prismatic) => units::joint_factor(prismatic, unit).ok_or_else(|| {
                DataError(format!(
                    "{}: unknown unit `{unit}` of column {raw}: {}",
                    path.display(),
                    units::joint_unit_hint(prismatic)
                ))
            })?,
            None if unit.is_empty() || unit == "1" => 1.0,
            None => {
                return Err(DataError(format!(
                    "{}: column {raw}: a tool-axis component has no unit (leave the brackets out)",
                    path.display()
                ))
                .into());
            }
        };
        Ok(Some(table::f64_column(&df, raw, path)?.into_iter().map(|v| v * f).collect()))
    };
    let pose: Vec<Option<Vec<f64>>> = ["x", "y", "z"]
        .iter()
        .map(|c| col(c, Some(true)))
        .chain(["i", "j", "k"].iter().map(|c| col(c, None)))
        .collect::<anyhow::Result<_>>()?;
    // x, y, z may also be axis names (compound5's X, Y, Z): the i, j, k columns decide
    if pose.iter().all(|c| c.is_some()) {
        let p: Vec<Vec<f64>> = pose.into_iter().flatten().collect();
        return Ok(Targets::Poses((0..df.height()).map(|r| std::array::from_fn(|k| p[k][r])).collect()));
    }
    let joints: Vec<Option<Vec<f64>>> = machine
        .joints
        .iter()
        .map(|j| col(&j.name, Some(j.kind == JointKind::Prismatic)))
        .collect::<anyhow::Result<_>>()?;
    if joints.iter().all(|c| c.is_some()) {
        let q: Vec<Vec<f64>> = joints.into_iter().flatten().collect();
        return Ok(Targets::Commands((0..df.height()).map(|r| q.iter().map(|c| c[r]).collect()).collect()));
    }
    Err(DataError(format!(
        "{}: the header must have either x,y,z,i,j,k (poses) or {} (nominal commands); it has {}",
        path.display(),
        machine.joints.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(","),
        cols.iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(",")
    ))
    .into())
}

/// Read targets from a file.
pub fn read(path: &Path, machine: &Machine) -> anyhow::Result<Targets> {
    let bytes = std::fs::read(path)
        .map_err(|e| DataError(format!("cannot read targets {}: {}", path.display(), crate::error::io_reason(&e))))?;
    parse(bytes, path, machine)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn compound5() -> Machine {
        Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml"))
            .unwrap()
    }

    #[test]
    fn targets_take_every_unit_the_axis_log_takes() {
        // Before the units module, X[cm] worked in axes.csv and was refused here.
        let m = compound5();
        let p = Path::new("t.csv");
        let mm = parse(b"X[mm],Y,Z[mm],A[deg],B\n-12.5,-300,-20,3,-2\n".to_vec(), p, &m).unwrap();
        let other =
            parse(b"X[cm],Y[m],Z[um],A[rad],B[deg]\n-1.25,-0.3,-20000,0.05235987755982988,-2\n".to_vec(), p, &m)
                .unwrap();
        let (Targets::Commands(a), Targets::Commands(b)) = (mm, other) else { panic!("commands expected") };
        for (x, y) in a[0].iter().zip(&b[0]) {
            assert!((x - y).abs() < 1e-9, "{:?} vs {:?}", a[0], b[0]);
        }
        let e = parse(b"X[furlong],Y,Z,A,B\n1,2,3,4,5\n".to_vec(), p, &m).unwrap_err();
        assert!(e.to_string().contains("unknown unit `furlong`"), "{e}");
        let e = parse(b"X[deg],Y,Z,A,B\n1,2,3,4,5\n".to_vec(), p, &m).unwrap_err();
        assert!(e.to_string().contains("use a length"), "{e}");
    }
}
