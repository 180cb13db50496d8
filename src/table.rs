//! Tables in and out through polars: parquet files written whole (atomic rename) and
//! read back with a message naming the file and the column when they do not hold
//! what meta wrote.

use crate::atomic;
use crate::error::{DataError, io_reason};
use polars::prelude::*;
use std::path::Path;

/// Write `df` as parquet to `path` atomically, streamed to the file as it is encoded,
/// and return the file's blake3 hash (hex). Snappy: a fifth of zstd's time for tables
/// of floats, which compress little either way.
pub fn write_parquet(path: &Path, df: &mut DataFrame) -> anyhow::Result<String> {
    let mut hasher = blake3::Hasher::new();
    atomic::write_with(path, |w| {
        let mut hashed = Hashed { inner: w, hasher: &mut hasher, failed: None };
        let written = ParquetWriter::new(&mut hashed).with_compression(ParquetCompression::Snappy).finish(df);
        match (written, hashed.failed) {
            (Ok(_), _) => Ok(()),
            // polars reports a failed write as a parquet error ("out of specification");
            // the disk's own error is kept so that a full disk is known as the system's
            (Err(_), Some(io)) => Err(io),
            (Err(e), None) => Err(std::io::Error::other(e.to_string())),
        }
    })
    .map_err(|e| anyhow::Error::new(e).context(format!("writing {}", path.display())))?;
    Ok(hasher.finalize().to_hex().to_string())
}

/// A writer that hashes what passes through it and keeps the first error of the
/// writer beneath it.
struct Hashed<'a, W: ?Sized> {
    inner: &'a mut W,
    hasher: &'a mut blake3::Hasher,
    failed: Option<std::io::Error>,
}

impl<W: std::io::Write + ?Sized> std::io::Write for Hashed<'_, W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self.inner.write(buf) {
            Ok(n) => {
                self.hasher.update(&buf[..n]);
                Ok(n)
            }
            Err(e) => Err(self.keep(e)),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush().map_err(|e| self.keep(e))
    }
}

impl<W: ?Sized> Hashed<'_, W> {
    /// Keep the error (its kind and reason) and hand a copy on to polars.
    fn keep(&mut self, e: std::io::Error) -> std::io::Error {
        let copy = match e.raw_os_error() {
            Some(code) => std::io::Error::from_raw_os_error(code),
            None => std::io::Error::new(e.kind(), e.to_string()),
        };
        self.failed.get_or_insert(e);
        copy
    }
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
