//! Seeded mutation fuzzing of what users hand meta: table sessions, machine files,
//! pipelines, plan targets and processed datasets. Each case mutates a valid input
//! (a cell, a line, a number made extreme, bytes flipped, the file cut short) and runs
//! the command on it, with four oracles:
//! - no panic (exit 101) and no exit 1 for a bad input: a usage error is 2, a data
//!   error 3, and the message names the cause;
//! - no hang: every command ends within its timeout;
//! - no non-finite number written to a dataset that was accepted;
//! - nothing outside the command's output folder changed (the inputs, the user's files).
//!
//! `FUZZ_CASES` cases per surface (default 12, what `.ci/run` runs); `FUZZ_SEED` the
//! seed (default 1). `FUZZ_CASES=320 cargo test --release --test fuzz -- --nocapture`
//! is the campaign docs/validation.md quotes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn cases() -> u64 {
    std::env::var("FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(12)
}

fn seed() -> u64 {
    std::env::var("FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1)
}

/// The values a number in an input is replaced with.
const EXTREMES: [&str; 14] =
    ["0", "-0", "1e308", "-1e308", "nan", "inf", "-inf", "1e-320", "99999999999", "", "x", "1,5", "--1", "1e29"];

/// One mutation of `text`, chosen by `rng`.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut lines: Vec<String> = text.split('\n').map(String::from).collect();
    let n = lines.len().max(1);
    match rng.random_range(0..8) {
        0 => {
            // a number made extreme
            let i = rng.random_range(0..n);
            let line = &lines[i];
            let spans: Vec<(usize, usize)> = number_spans(line);
            if let Some(&(a, b)) = spans.get(rng.random_range(0..spans.len().max(1))) {
                let v = EXTREMES[rng.random_range(0..EXTREMES.len())];
                lines[i] = format!("{}{v}{}", &line[..a], &line[b..]);
            }
        }
        1 => {
            lines.remove(rng.random_range(0..n));
        }
        2 => {
            let i = rng.random_range(0..n);
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        3 => {
            let i = rng.random_range(0..n);
            let cut = rng.random_range(0..=lines[i].len());
            let cut = (0..=cut).rev().find(|c| lines[i].is_char_boundary(*c)).unwrap_or(0);
            lines[i].truncate(cut);
        }
        4 => {
            let i = rng.random_range(0..n);
            let junk: String = (0..rng.random_range(1..12)).map(|_| rng.random_range(b' '..=b'~') as char).collect();
            lines[i].push_str(&junk);
        }
        5 => {
            // swap two lines
            let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
            lines.swap(a, b);
        }
        6 => {
            // the file cut short
            let keep = rng.random_range(0..n);
            lines.truncate(keep);
        }
        _ => {
            let mut bytes = lines.join("\n").into_bytes();
            for _ in 0..rng.random_range(1..4) {
                if !bytes.is_empty() {
                    let i = rng.random_range(0..bytes.len());
                    bytes[i] ^= 1 << rng.random_range(0..8);
                }
            }
            return bytes;
        }
    }
    lines.join("\n").into_bytes()
}

/// Byte spans of the numbers in `line`.
fn number_spans(line: &str) -> Vec<(usize, usize)> {
    let b = line.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let s = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.' || b[i] == b',' || b[i] == b'e' || b[i] == b'-')
            {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// Every file under `dir` but `except` with its content hash.
fn snapshot(dir: &Path, except: &[PathBuf]) -> BTreeMap<PathBuf, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if except.iter().any(|x| p.starts_with(x)) {
                continue;
            }
            match e.file_type() {
                Ok(t) if t.is_dir() => stack.push(p),
                Ok(t) if t.is_file() => {
                    out.insert(p.clone(), blake3::hash(&std::fs::read(&p).unwrap_or_default()).to_hex().to_string());
                }
                _ => {}
            }
        }
    }
    out
}

/// What the oracles found in one surface.
#[derive(Default)]
struct Findings {
    /// The input of the case running, shown with a finding (the start of its text).
    input: String,
    cases: u64,
    panics: Vec<String>,
    hangs: Vec<String>,
    unclassified: Vec<String>,
    non_finite: Vec<String>,
    data_lost: Vec<String>,
}

impl Findings {
    fn report(&self, surface: &str) {
        println!(
            "| {surface} | {} | {} | {} | {} | {} | {} |",
            self.cases,
            self.panics.len(),
            self.hangs.len(),
            self.unclassified.len(),
            self.non_finite.len(),
            self.data_lost.len()
        );
        let all: Vec<&String> = self
            .panics
            .iter()
            .chain(&self.hangs)
            .chain(&self.unclassified)
            .chain(&self.non_finite)
            .chain(&self.data_lost)
            .collect();
        assert!(
            all.is_empty(),
            "{surface}: {} findings:\n{}",
            all.len(),
            all.iter().take(8).map(|s| s.as_str()).collect::<Vec<_>>().join("\n")
        );
    }
}

/// Run meta in `dir` with `args`; record what the oracles see. Returns whether it
/// succeeded.
fn run(f: &mut Findings, case: &str, dir: &Path, args: &[&str], timeout: u64) -> bool {
    let out = assert_cmd::Command::cargo_bin("meta")
        .unwrap()
        .current_dir(dir)
        .args(args)
        .timeout(Duration::from_secs(timeout))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let case = format!("{case} (input: {:?})", f.input.chars().take(400).collect::<String>());
    match out.status.code() {
        None => f.hangs.push(format!("{case}: `meta {}` did not end within {timeout} s", args.join(" "))),
        Some(101) => f.panics.push(format!("{case}: `meta {}` panicked: {stderr}", args.join(" "))),
        Some(0) => return true,
        // a usage or data error says why: on stderr, or (a session of a sessions or
        // nightly run) as the run's `failed:` line
        Some(2..=3) if stderr.contains("error: ") || String::from_utf8_lossy(&out.stdout).contains("failed: ") => {}
        Some(c) => f.unclassified.push(format!("{case}: `meta {}` exit {c}: {stderr}", args.join(" "))),
    }
    false
}

/// Whether every float column of a parquet table is finite (or NaN where the schema
/// allows a missing value: the `optional` columns).
fn finite_table(path: &Path, optional: &[&str]) -> Result<(), String> {
    let df = meta::table::read_parquet(path).map_err(|e| e.to_string())?;
    for c in df.columns() {
        if optional.contains(&c.name().as_str()) {
            continue;
        }
        if let Ok(ca) = c.f64()
            && ca.iter().flatten().any(|v| !v.is_finite())
        {
            return Err(format!("{}: column {} holds a non-finite value", path.display(), c.name()));
        }
    }
    Ok(())
}

/// Optional (NaN when absent) columns of poses.parquet and params.parquet.
const OPTIONAL: [&str; 18] = [
    "retract_measured",
    "retract_commanded",
    "temperature_c",
    "pressure_hpa",
    "humidity_pct",
    "std_x",
    "std_y",
    "std_z",
    "rot_x",
    "rot_y",
    "rot_z",
    "std_frame",
    "std_cluster",
    "boot_mean",
    "boot_std",
    "boot_std_ratio",
    "ci_low",
    "ci_high",
];

/// Ingest `raw` with `machine` into `dir/p`, and fit it when that succeeded; the
/// oracles over both.
fn ingest_and_fit(f: &mut Findings, case: &str, dir: &Path, raw: &str, machine: &str) {
    let before = snapshot(dir, &[dir.join("p")]);
    if run(f, case, dir, &["ingest", raw, "--machine", machine, "--out", "p"], 60) {
        if let Err(e) = finite_table(&dir.join("p/poses.parquet"), &OPTIONAL) {
            f.non_finite.push(format!("{case}: {e}"));
        }
        if run(f, case, dir, &["fit", "p", "--folds", "0", "--bootstrap", "0"], 60)
            && let Err(e) = finite_table(&dir.join("p/params.parquet"), &OPTIONAL)
        {
            f.non_finite.push(format!("{case}: {e}"));
        }
    }
    if snapshot(dir, &[dir.join("p")]) != before {
        f.data_lost.push(format!("{case}: a file outside the output folder changed"));
    }
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn table_sessions() {
    let mut f = Findings::default();
    let src = repo().join("data/raw/ur10-ipa-b");
    let table = std::fs::read_to_string(src.join("measurements_joint_configurations.csv")).unwrap();
    let toml = std::fs::read_to_string(src.join("dataset.toml")).unwrap();
    // a third of the table keeps a case fast; the mutations act on it whole
    let short: String = table.split('\n').take(400).collect::<Vec<_>>().join("\n");
    let mut rng = ChaCha8Rng::seed_from_u64(seed());
    for case in 0..cases() {
        let dir = tempfile::tempdir().unwrap();
        let raw = dir.path().join("s");
        std::fs::create_dir_all(&raw).unwrap();
        let (t, d) = if case % 4 == 3 {
            (short.clone().into_bytes(), mutate(&toml, &mut rng))
        } else {
            let mut t = short.clone();
            for _ in 0..rng.random_range(1..4) {
                t = String::from_utf8_lossy(&mutate(&t, &mut rng)).into_owned();
            }
            (t.into_bytes(), toml.clone().into_bytes())
        };
        std::fs::write(raw.join("measurements_joint_configurations.csv"), t).unwrap();
        std::fs::write(raw.join("dataset.toml"), d).unwrap();
        ingest_and_fit(&mut f, &format!("table case {case}"), dir.path(), "s", "ur10");
        f.cases += 1;
    }
    f.report("table sessions");
}

#[test]
fn machine_files() {
    let mut f = Findings::default();
    let text = std::fs::read_to_string(repo().join("pipelines/machines/compound5.toml")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed() + 1);
    for case in 0..cases() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("m.toml"), mutate(&text, &mut rng)).unwrap();
        let c = format!("machine case {case}");
        let before = snapshot(d, &[d.join("s")]);
        if run(
            &mut f,
            &c,
            d,
            &["simulate", "--machine", "m.toml", "--identify", "40", "--verify", "8", "--out", "s"],
            60,
        ) {
            ingest_and_fit(&mut f, &c, d, "s", "m.toml");
        } else if snapshot(d, &[d.join("s"), d.join("p")]) != before {
            f.data_lost.push(format!("{c}: a file outside the output folder changed"));
        }
        f.cases += 1;
    }
    f.report("machine files");
}

#[test]
fn pipelines() {
    let mut f = Findings::default();
    let pipeline = "mode = \"single\"\nmachine = \"compound5\"\nraw = \"raw/s\"\nprocessed = \"out/p\"\nreports = \"out/r\"\nseed = 3\nfolds = 2\nbootstrap = 10\nframe = \"first-joint\"\nretract_tolerance_mm = 1.0\n[reject]\nenabled = true\nalpha = 0.001\nmax_fraction = 0.1\n[drift]\nbaseline = 3\narl0 = 365\n";
    let base = tempfile::tempdir().unwrap();
    assert_cmd::Command::cargo_bin("meta")
        .unwrap()
        .current_dir(base.path())
        .args(["simulate", "--identify", "40", "--verify", "8", "--out", "raw/s"])
        .assert()
        .success();
    let mut rng = ChaCha8Rng::seed_from_u64(seed() + 2);
    for case in 0..cases() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        copy_tree(&base.path().join("raw"), &d.join("raw"));
        let mut text = mutate(pipeline, &mut rng);
        // the mode too, now and then: a nightly or sessions run over the same root
        if case % 5 == 4 {
            text = String::from_utf8_lossy(&text)
                .replace("\"single\"", "\"sessions\"")
                .replace("raw/s", "raw")
                .into_bytes();
        }
        f.input = String::from_utf8_lossy(&text).into_owned();
        std::fs::write(d.join("p.toml"), text).unwrap();
        let before = snapshot(d, &[d.join("out")]);
        let c = format!("pipeline case {case}");
        if run(&mut f, &c, d, &["run", "p.toml"], 90) {
            for p in [d.join("out/p/poses.parquet"), d.join("out/p/s/poses.parquet")] {
                if p.exists()
                    && let Err(e) = finite_table(&p, &OPTIONAL)
                {
                    f.non_finite.push(format!("{c}: {e}"));
                }
            }
        }
        // the output folder may be named anything by the mutation: only the raw
        // session and the pipeline must stay as they were
        let after = snapshot(d, &[d.join("out")]);
        let kept = |m: &BTreeMap<PathBuf, String>| -> BTreeMap<PathBuf, String> {
            m.iter()
                .filter(|(p, _)| p.starts_with(d.join("raw")) || p.ends_with("p.toml"))
                .map(|(p, h)| (p.clone(), h.clone()))
                .collect()
        };
        if kept(&after) != kept(&before) {
            f.data_lost.push(format!("{c}: the raw session or the pipeline changed"));
        }
        f.cases += 1;
    }
    f.report("pipelines");
}

#[test]
fn plan_targets() {
    let mut f = Findings::default();
    let target = "# a target\nratio = 1.0\nrandom = 100\n";
    let per_param = "[std]\nL4 = 0.05\nalpha3 = 0.01\ntheta5 = 0.02\n";
    let mut rng = ChaCha8Rng::seed_from_u64(seed() + 3);
    for case in 0..cases() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let text = mutate(if case % 2 == 0 { target } else { per_param }, &mut rng);
        f.input = String::from_utf8_lossy(&text).into_owned();
        std::fs::write(d.join("t.toml"), text).unwrap();
        let before = snapshot(d, &[d.join("plan")]);
        let c = format!("plan case {case}");
        run(
            &mut f,
            &c,
            d,
            &["plan", "--target-std", "t.toml", "--candidates", "800", "--verify", "5", "--out", "plan"],
            90,
        );
        if snapshot(d, &[d.join("plan")]) != before {
            f.data_lost.push(format!("{c}: a file outside the output folder changed"));
        }
        f.cases += 1;
    }
    f.report("plan targets");
}

#[test]
fn processed_datasets() {
    let mut f = Findings::default();
    let base = tempfile::tempdir().unwrap();
    let b = base.path();
    let meta = |args: &[&str]| {
        assert_cmd::Command::cargo_bin("meta").unwrap().current_dir(b).args(args).assert().success();
    };
    meta(&["simulate", "--identify", "40", "--verify", "8", "--out", "raw"]);
    meta(&["ingest", "raw", "--out", "p"]);
    meta(&["fit", "p", "--folds", "2", "--bootstrap", "10"]);
    std::fs::write(b.join("t.csv"), "X,Y,Z,A,B\n-100,-200,-50,2,3\n").unwrap();
    let files = [
        "fit.json",
        "frame.json",
        "machine.toml",
        "poses.parquet",
        "params.parquet",
        "residuals.parquet",
        "rejects.parquet",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed() + 4);
    for case in 0..cases() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        copy_tree(&b.join("p"), &d.join("p"));
        std::fs::copy(b.join("t.csv"), d.join("t.csv")).unwrap();
        let name = files[rng.random_range(0..files.len())];
        let path = d.join("p").join(name);
        let bytes = std::fs::read(&path).unwrap();
        let mutated = if name.ends_with(".parquet") {
            let mut v = bytes.clone();
            match rng.random_range(0..3) {
                0 => v.truncate(rng.random_range(0..v.len())),
                1 => {
                    for _ in 0..rng.random_range(1..8) {
                        let i = rng.random_range(0..v.len());
                        v[i] ^= 1 << rng.random_range(0..8);
                    }
                }
                _ => v.clear(),
            }
            v
        } else {
            mutate(&String::from_utf8_lossy(&bytes), &mut rng)
        };
        std::fs::write(&path, mutated).unwrap();
        let c = format!("dataset case {case} ({name})");
        // compensate's outputs: the table and the grid beside it
        let outputs: Vec<PathBuf> = ["r", "c.csv", "c.parquet", "compensation_grid.csv", "compensation_grid.parquet"]
            .iter()
            .map(|n| d.join(n))
            .collect();
        let before = snapshot(d, &outputs);
        let command: &[&str] = match case % 3 {
            0 => &["report", "p", "--out", "r"],
            1 => &["compensate", "p", "--targets", "t.csv", "--out", "c.csv"],
            _ => &["fit", "p", "--folds", "0", "--bootstrap", "0"],
        };
        let fitting = command[0] == "fit";
        run(&mut f, &c, d, command, 60);
        // a fit writes into its dataset; the others leave it as it is
        let except: Vec<PathBuf> = if fitting { vec![d.join("p")] } else { outputs.clone() };
        let after = snapshot(d, &outputs);
        let outside = |m: &BTreeMap<PathBuf, String>| -> BTreeMap<PathBuf, String> {
            m.iter()
                .filter(|(p, _)| !except.iter().any(|x| p.starts_with(x)))
                .map(|(p, h)| (p.clone(), h.clone()))
                .collect()
        };
        let (a, b) = (outside(&after), outside(&before));
        if a != b {
            let changed: Vec<String> =
                a.keys().chain(b.keys()).filter(|k| a.get(*k) != b.get(*k)).map(|k| k.display().to_string()).collect();
            f.data_lost.push(format!("{c}: files outside the output changed: {changed:?}"));
        }
        f.cases += 1;
    }
    f.report("processed datasets");
}
