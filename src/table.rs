//! Tables in and out through polars: parquet files written whole (atomic rename) and
//! read back with a message naming the file and the column when they do not hold
//! what meta wrote.

use crate::atomic;
use crate::error::{DataError, io_reason};
use polars::prelude::*;
use std::path::Path;

/// Write `df` as parquet to `path` atomically, and return the bytes written. Snappy: a
/// fifth of zstd's time for tables of floats, which compress little either way.
pub fn write_parquet(path: &Path, df: &mut DataFrame) -> anyhow::Result<Vec<u8>> {
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf)
        .with_compression(ParquetCompression::Snappy)
        .finish(df)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    atomic::write(path, &buf).map_err(anyhow::Error::from)?;
    Ok(buf)
}

/// Read a parquet file; a missing or unreadable file is a data error (exit 3).
pub fn read_parquet(path: &Path) -> anyhow::Result<DataFrame> {
    let file = std::fs::File::open(path).map_err(|e| {
        DataError(format!("cannot open {}: {} (run the stage that writes it first)", path.display(), io_reason(&e)))
    })?;
    ParquetReader::new(file).finish().map_err(|e| {
        DataError(format!("{}: not a readable parquet file: {e} (run the stage that writes it again)", path.display()))
            .into()
    })
}

/// A float column as a vector (nulls as NaN).
pub fn f64_column(df: &DataFrame, name: &str, path: &Path) -> anyhow::Result<Vec<f64>> {
    let c = df
        .column(name)
        .map_err(|_| DataError(format!("{}: no column `{name}`", path.display())))?
        .cast(&DataType::Float64)
        .map_err(|e| DataError(format!("{}: column `{name}` is not numeric: {e}", path.display())))?;
    let ca = c.f64().map_err(|e| DataError(format!("{}: column `{name}`: {e}", path.display())))?;
    Ok(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// A string column as a vector (nulls as empty strings).
pub fn str_column(df: &DataFrame, name: &str, path: &Path) -> anyhow::Result<Vec<String>> {
    let c = df.column(name).map_err(|_| DataError(format!("{}: no column `{name}`", path.display())))?;
    let ca = c.str().map_err(|e| DataError(format!("{}: column `{name}` is not text: {e}", path.display())))?;
    Ok(ca.iter().map(|v| v.unwrap_or("").to_string()).collect())
}
