//! Records the git commit meta is built from (`meta --version`, and every output), or
//! `unknown` outside a git checkout (a crate from a registry, a source tarball).

use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=META_GIT_COMMIT={commit}");
    // rebuild when HEAD moves: HEAD itself (a checkout), the branch it names (a
    // commit), packed refs (a gc)
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/packed-refs");
    if let Some(r) = std::fs::read_to_string(".git/HEAD").ok().as_deref().and_then(|h| h.strip_prefix("ref: ")) {
        println!("cargo:rerun-if-changed=.git/{}", r.trim());
    }
}
