//! JSON helpers of the dataset: a typed file written whole and read back as the same
//! struct, with its schema version checked, and floats that may be NaN (no verify
//! poses, a failed fold). JSON has no NaN: serde_json writes it as `null`, and these
//! read `null` back as NaN.

use crate::error::DataError;
use serde::{Deserialize, Deserializer};
use std::path::Path;

/// Read a typed JSON file of the dataset written by `stage`, checking its schema.
pub fn read<T: serde::de::DeserializeOwned>(
    path: &Path,
    stage: &str,
    schema_of: impl Fn(&T) -> u32,
) -> anyhow::Result<T> {
    let bytes = super::read_bytes(path, stage)?;
    // The version first, so that a file of another version says so rather than
    // naming the first field that changed.
    #[derive(Deserialize)]
    struct Version {
        schema: Option<u32>,
    }
    let version = match serde_json::from_slice::<Version>(&bytes) {
        Ok(v) => v.schema,
        // cut short or not JSON: damaged, whatever version wrote it
        Err(e) if e.is_syntax() || e.is_eof() => {
            return Err(DataError(format!(
                "{}: damaged (not valid JSON: {e}): run `meta {stage}` again",
                path.display()
            ))
            .into());
        }
        Err(_) => None,
    };
    if version != Some(super::SCHEMA) {
        return Err(DataError(format!(
            "{}: written by another version of meta (schema {}, this one reads {}): run `meta {stage}` again",
            path.display(),
            version.map(|v| v.to_string()).unwrap_or_else(|| "none".into()),
            super::SCHEMA
        ))
        .into());
    }
    let value: T = serde_json::from_slice(&bytes)
        .map_err(|e| DataError(format!("{}: {e}: run `meta {stage}` again", path.display())))?;
    debug_assert_eq!(schema_of(&value), super::SCHEMA);
    Ok(value)
}

/// Pretty JSON of a value; NaN and infinities become `null`.
pub fn to_string<T: serde::Serialize>(value: &T) -> anyhow::Result<String> {
    Ok(serde_json::to_string_pretty(value)?)
}

/// A float that may be written as `null`.
pub fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

pub fn f64s_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

pub fn six_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 6], D::Error> {
    let v = <[Option<f64>; 6]>::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f64::NAN)))
}

/// Sigmas, where `null` is a component not measured (an infinite sigma: weight zero).
pub fn sigmas<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 6], D::Error> {
    let v = <[Option<f64>; 6]>::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f64::INFINITY)))
}

pub fn pairs_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(f64, f64)>, D::Error> {
    Ok(Vec::<(Option<f64>, Option<f64>)>::deserialize(d)?
        .into_iter()
        .map(|(a, b)| (a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN)))
        .collect())
}
