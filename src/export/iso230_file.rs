//! `meta export --format iso230`: the ISO 230-1 errors as one long table (CSV or
//! parquet, through polars): one row per location error, and per axis one row per
//! component error and position.
//!
//! | column | content |
//! |---|---|
//! | `name` | ISO 230-1 name: `EC0Y`, `EXX`, ...; ISG's `P0X..` and `N0X..` for the tool at home |
//! | `kind` | `location`, `component` or `tool` |
//! | `axis` | the machine's joint name (empty for the tool) |
//! | `position` | the axis position (mm or deg) of a component error; null otherwise |
//! | `value` | the error: mm, rad, or (N0X..) the change of the tool axis' unit vector |
//! | `unit` | `mm`, `rad` or `1` |

use super::iso230::Iso230;
use crate::machine::Machine;
use polars::prelude::*;

/// The table.
pub fn frame(iso: &Iso230, machine: &Machine) -> PolarsResult<DataFrame> {
    let (mut name, mut kind, mut axis, mut position, mut value, mut unit) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::<Option<f64>>::new(), Vec::new(), Vec::new());
    for l in &iso.location {
        name.push(l.name.clone());
        kind.push(if l.axis.is_some() { "location" } else { "tool" });
        axis.push(l.axis.map_or(String::new(), |j| machine.joints[j].name.clone()));
        position.push(None);
        value.push(l.value);
        unit.push(l.unit);
    }
    for t in &iso.components {
        for k in 0..6 {
            for (i, p) in t.positions.iter().enumerate() {
                name.push(t.name(k));
                kind.push("component");
                axis.push(t.axis.name.clone());
                position.push(Some(*p));
                value.push(t.values[k][i]);
                unit.push(if k < 3 { "mm" } else { "rad" });
            }
        }
    }
    let rows = name.len();
    DataFrame::new(
        rows,
        vec![
            Column::new("name".into(), name),
            Column::new("kind".into(), kind),
            Column::new("axis".into(), axis),
            Column::new("position".into(), position),
            Column::new("value".into(), value),
            Column::new("unit".into(), unit),
        ],
    )
}

/// The table's bytes, parquet or CSV.
pub fn bytes(iso: &Iso230, machine: &Machine, parquet: bool) -> PolarsResult<Vec<u8>> {
    let mut df = frame(iso, machine)?;
    let mut buf = Vec::new();
    if parquet {
        ParquetWriter::new(&mut buf).with_compression(ParquetCompression::Snappy).finish(&mut df)?;
    } else {
        CsvWriter::new(&mut buf).include_header(true).finish(&mut df)?;
    }
    Ok(buf)
}
