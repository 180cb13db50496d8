//! The machine definitions shipped with meta, embedded in the binary so that an
//! installed `meta` works in any folder: `--machine compound5` names one, a path
//! still names a file. `meta machines show NAME` prints one to copy and edit.

use super::{Machine, MachineError};
use crate::error::{DataError, io_reason};
use std::path::{Path, PathBuf};

/// (name, TOML text) of every built-in machine.
pub const BUILTIN: &[(&str, &str)] = &[
    ("compound5", include_str!("../../pipelines/machines/compound5.toml")),
    ("ur10", include_str!("../../pipelines/machines/ur10.toml")),
];

/// The names of the built-in machines, for messages: `compound5, ur10`.
pub fn names() -> String {
    BUILTIN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

/// The TOML text of a built-in machine, by its name in any case (`UR10` is `ur10`).
pub fn text(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, t)| *t)
}

/// A built-in's own name for `name` in any case.
pub fn canonical(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(n, _)| *n)
}

/// The built-in name closest to a mistyped one, if it is close (a typo, not another
/// machine).
pub fn closest(name: &str) -> Option<&'static str> {
    let lower = name.to_ascii_lowercase();
    BUILTIN
        .iter()
        .map(|(n, _)| (*n, strsim::damerau_levenshtein(&lower, n)))
        .filter(|(n, d)| *d <= 2.max(n.len() / 3))
        .min_by_key(|(_, d)| *d)
        .map(|(n, _)| n)
}

/// The refusal of an unknown built-in name: a usage error (exit 2) with the closest
/// name, and the list.
pub fn unknown(name: &str) -> crate::error::UsageError {
    let hint = closest(name).map(|n| format!(" (did you mean `{n}`?)")).unwrap_or_default();
    crate::error::UsageError(format!(
        "no built-in machine `{name}`{hint}: built-in machines: {} (meta machines lists them); or give a machine file's path",
        names()
    ))
}

/// A built-in machine by name (in any case).
pub fn builtin(name: &str) -> Option<Result<Machine, MachineError>> {
    let (name, t) = BUILTIN.iter().find(|(n, _)| n.eq_ignore_ascii_case(name))?;
    Some(Machine::from_toml(t, &PathBuf::from(format!("builtin:{name}"))))
}

/// Whether `spec` is written as a name rather than a path (no separator, no `.toml`).
fn is_name(spec: &str) -> bool {
    !spec.contains('/') && !spec.contains('\\') && !spec.ends_with(".toml")
}

/// A machine from `--machine NAME|PATH` or a pipeline's `machine`: a file at that
/// path (relative to `base`) if there is one, else the built-in of that name. Neither
/// is a data error that says where it looked and lists the built-ins.
pub fn resolve(spec: &str, base: &Path) -> anyhow::Result<Machine> {
    let path = base.join(spec);
    if path.is_file() {
        return Ok(Machine::load(&path)?);
    }
    if let Some(m) = builtin(spec) {
        return Ok(m?);
    }
    if is_name(spec) && !path.exists() {
        return Err(unknown(spec).into());
    }
    let why = match std::fs::metadata(&path) {
        Err(e) => io_reason(&e),
        Ok(_) => "not a file".into(),
    };
    let shown = if Path::new(spec).is_absolute() {
        spec.to_string()
    } else {
        let b = std::fs::canonicalize(base).unwrap_or_else(|_| base.to_path_buf());
        format!("{spec} (relative to {})", b.display())
    };
    Err(DataError(format!(
        "no machine {}{shown}: {why}; give --machine NAME|PATH; built-in machines: {}",
        if is_name(spec) { "named " } else { "file " },
        names()
    ))
    .into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_machines_load_and_are_found_by_name() {
        for (name, _) in BUILTIN {
            let m = builtin(name).unwrap().unwrap();
            assert_eq!(&m.name, name);
            assert_eq!(resolve(name, Path::new("/nonexistent")).unwrap().hash(), m.hash());
        }
    }

    #[test]
    fn an_unknown_machine_lists_the_built_ins() {
        let e = resolve("pipelines/nope.toml", Path::new("/tmp")).unwrap_err().to_string();
        assert!(e.contains("no machine file pipelines/nope.toml (relative to /tmp)"), "{e}");
        assert!(e.contains("built-in machines: compound5"), "{e}");
        let e = resolve("ur11", Path::new("/tmp")).unwrap_err();
        assert!(e.downcast_ref::<crate::error::UsageError>().is_some(), "a mistyped name is a usage error");
        assert!(e.to_string().contains("no built-in machine `ur11` (did you mean `ur10`?)"), "{e}");
        assert_eq!(resolve("UR10", Path::new("/tmp")).unwrap().name, "ur10", "any case");
        assert_eq!(closest("compund5"), Some("compound5"));
        assert_eq!(closest("kuka"), None, "another machine is not a typo");
    }
}
