//! A nightly run killed with kill -9 at seeded moments, and one that meets a full disk
//! (a file-size limit, `ulimit -f`): every earlier output stays whole, nothing is left
//! half-written, the run that meets the full disk exits 1 (the system's failure, not
//! the data's), and a rerun gives the history of a run never interrupted.

use assert_cmd::Command;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn binary() -> PathBuf {
    assert_cmd::cargo::cargo_bin("meta")
}

/// A nightly root with `n` simulated sessions and its pipeline.
fn root(dir: &Path, n: usize) -> PathBuf {
    for k in 1..=n {
        Command::cargo_bin("meta")
            .unwrap()
            .current_dir(repo())
            .args(["simulate", "--truth", "pipelines/table3-truth.toml", "--identify", "60", "--verify", "12"])
            .args(["--seed", &(900 + k).to_string(), "--out"])
            .arg(dir.join(format!("raw/2026-12-{k:02}")))
            .assert()
            .success();
    }
    let p = dir.join("nightly.toml");
    std::fs::write(
        &p,
        "mode = \"nightly\"\nmachine = \"compound5\"\nraw = \"raw\"\nprocessed = \"processed\"\nreports = \"reports\"\nfolds = 0\nbootstrap = 20\n[drift]\nbaseline = 3\n",
    )
    .unwrap();
    p
}

/// The history's rows as (session, parameter, key, identified, std, alarm), in order.
fn history(dir: &Path) -> Vec<(String, String, String, f64, f64, String)> {
    let rows = meta::nightly::history::read(&dir.join("processed/history.parquet")).unwrap();
    let mut v: Vec<_> = rows
        .into_iter()
        .map(|r| (r.session, r.parameter, r.key, r.identified, r.std, r.alarm.as_str().to_string()))
        .collect();
    v.sort_by(|a, b| (&a.0, &a.1).cmp(&(&b.0, &b.1)));
    v
}

fn same(a: &[(String, String, String, f64, f64, String)], b: &[(String, String, String, f64, f64, String)]) {
    assert_eq!(a.len(), b.len(), "history lengths");
    for (x, y) in a.iter().zip(b) {
        assert_eq!((&x.0, &x.1, &x.2, &x.5), (&y.0, &y.1, &y.2, &y.5));
        assert!(
            (x.3 - y.3).abs() <= 1e-12 * x.3.abs().max(1.0) && (x.4 - y.4).abs() <= 1e-12 * x.4.abs().max(1.0),
            "{x:?} {y:?}"
        );
    }
}

/// Nothing a killed run leaves behind beside the outputs once a run completed.
fn no_leftovers(dir: &Path) {
    let mut stack = vec![dir.join("processed"), dir.join("reports")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            assert!(
                !n.contains(".partial.") && !n.contains(".old.") && !n.contains(".tmp."),
                "left over: {}",
                e.path().display()
            );
            if e.file_type().unwrap().is_dir() {
                stack.push(e.path());
            }
        }
    }
}

fn run(dir: &Path, pipeline: &Path) -> std::process::Output {
    std::process::Command::new(binary()).arg("run").arg(pipeline).current_dir(dir).output().unwrap()
}

#[test]
fn kill_9_at_seeded_moments_then_a_rerun_gives_the_uninterrupted_history() {
    let clean = tempfile::tempdir().unwrap();
    let p = root(clean.path(), 5);
    assert!(run(clean.path(), &p).status.success());
    let expected = history(clean.path());

    let dir = tempfile::tempdir().unwrap();
    let p = root(dir.path(), 5);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..8 {
        let mut child = std::process::Command::new(binary())
            .arg("run")
            .arg(&p)
            .current_dir(dir.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(rng.random_range(50..1500)));
        child.kill().unwrap(); // SIGKILL: no destructor, no flush
        child.wait().unwrap();
        // whatever the moment, the history reads whole
        if dir.path().join("processed/history.parquet").exists() {
            history(dir.path());
        }
    }
    let out = run(dir.path(), &p);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    same(&history(dir.path()), &expected);
    no_leftovers(dir.path());
}

#[test]
fn a_full_disk_exits_1_and_leaves_every_earlier_output_whole() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = root(d, 3);
    assert!(run(d, &p).status.success());
    let before = history(d);
    let dataset = std::fs::read(d.join("processed/2026-12-01/params.parquet")).unwrap();
    // a fourth session arrives, and the disk is full: no file may grow past 64 KiB
    Command::cargo_bin("meta")
        .unwrap()
        .current_dir(repo())
        .args([
            "simulate",
            "--truth",
            "pipelines/table3-truth.toml",
            "--identify",
            "60",
            "--verify",
            "12",
            "--seed",
            "904",
            "--out",
        ])
        .arg(d.join("raw/2026-12-04"))
        .assert()
        .success();
    // the re-run of a changed first session meets the full disk too
    std::fs::write(d.join("raw/2026-12-01/note.txt"), "a note changes the session's key").unwrap();
    let limited = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("trap '' XFSZ; ulimit -f 128; exec '{}' run '{}'", binary().display(), p.display()))
        .current_dir(d)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&limited.stderr);
    assert_eq!(limited.status.code(), Some(1), "a full disk is the system's failure: {stderr}");
    assert!(stderr.contains("File too large") || stderr.contains("too large"), "{stderr}");
    same(&history(d), &before);
    assert_eq!(
        std::fs::read(d.join("processed/2026-12-01/params.parquet")).unwrap(),
        dataset,
        "the earlier dataset is whole"
    );
    // room again: the rerun completes as if nothing had happened
    let out = run(d, &p);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(history(d).iter().filter(|r| r.1 == "L4").count(), 4);
    no_leftovers(d);
}
