//! What the build compiles (issue 29): polars' features are chosen so that no HTTP or
//! cloud crate goes into meta, which reads and writes local files only. `cargo tree`
//! says what is built for meta's own features and platform (the lock file lists more:
//! it keeps every optional dependency of the packages it resolves).

use std::process::Command;

/// Crates of an HTTP or cloud stack: none of them does anything for meta.
const UNWANTED: &[&str] =
    &["hyper", "hyper-util", "hyper-rustls", "reqwest", "rustls", "object_store", "h2", "quick-xml"];

/// The names of the crates built for meta and its binary (not its tests).
fn built() -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["tree", "--locked", "--offline", "-e", "normal", "--prefix", "none", "--format", "{p}"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(out.status.success(), "cargo tree: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let mut names: Vec<String> = text.lines().filter_map(|l| l.split_whitespace().next()).map(str::to_string).collect();
    names.sort();
    names.dedup();
    names
}

#[test]
fn no_http_or_cloud_crate_is_built_and_polars_runs_without_its_engines() {
    let names = built();
    assert!(names.iter().any(|p| p == "polars-io"), "cargo tree lists polars-io: {names:?}");
    let found: Vec<&String> = names.iter().filter(|p| UNWANTED.contains(&p.as_str())).collect();
    assert!(found.is_empty(), "HTTP or cloud crates built: {found:?}; check polars' features in Cargo.toml");
    for engine in ["polars-lazy", "polars-stream", "polars-plan", "polars-mem-engine"] {
        assert!(!names.iter().any(|p| p == engine), "{engine} is built: a polars feature turned it on");
    }
}
