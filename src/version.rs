//! Which meta wrote an output: the crate version and the git commit it was built
//! from (recorded by `build.rs`).

pub const VERSION: &str = env!("CARGO_PKG_VERSION");
pub const COMMIT: &str = env!("META_GIT_COMMIT");

/// `0.1.0 (commit 1a2b3c4d5e6f)`, as `meta --version` prints it and outputs record it.
pub fn long() -> String {
    format!("{VERSION} (commit {COMMIT})")
}
