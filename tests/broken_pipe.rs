//! A reader that goes away (`meta machines show compound5 | head -1`, a closed
//! terminal) costs the words, not the run: meta does not panic on a broken pipe, and
//! the exit code is the command's own.

use std::process::{Command, Stdio};

#[test]
fn a_closed_stdout_is_not_a_panic() {
    let bin = assert_cmd::cargo::cargo_bin("meta");
    for args in [&["machines", "show", "compound5"][..], &["--help"][..], &["machines"][..]] {
        let mut child = Command::new(&bin).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        // the reader is gone before meta writes
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_ne!(out.status.code(), Some(101), "{args:?}: {err}");
    }
}
