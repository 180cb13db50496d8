//! The uncertainty statement as users meet it, on copies of the committed demo
//! session: `uncertainty.json` and `tcp_map.parquet` after every fit, the entries
//! without data listed as not included, a tracker's MPE in `dataset.toml` weighing the
//! fit, and a tolerance's ISO 14253-1 decision in the words and the exit code.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn meta() -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// A copy of the demo session under `dir/name`, with `dataset_toml` beside it when given.
fn demo_copy(dir: &Path, name: &str, dataset_toml: Option<&str>) -> PathBuf {
    let raw = dir.join(name);
    std::fs::create_dir_all(&raw).unwrap();
    for f in ["axes.csv", "points.txt"] {
        std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/raw/demo").join(f), raw.join(f)).unwrap();
    }
    if let Some(t) = dataset_toml {
        std::fs::write(raw.join("dataset.toml"), t).unwrap();
    }
    raw
}

/// Ingest `raw` into `out` and fit it quickly (no folds, no bootstrap), with `extra` flags.
fn ingest_and_fit(raw: &Path, out: &Path, extra: &[&str]) -> assert_cmd::assert::Assert {
    meta().arg("ingest").arg(raw).arg("--out").arg(out).assert().success();
    meta().arg("fit").arg(out).args(["--folds", "0", "--bootstrap", "0"]).args(extra).assert()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn stdout(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stdout).into_owned()
}

const TRACKER: &str = "[tracker]\nmpe = { distance_um = 15, distance_um_per_m = 6, transverse_um = 15, transverse_um_per_m = 6 }\nposition_mm = [1500, -800, 200]\nsmr_centring_um = 2.5\n";

#[test]
fn every_fit_writes_its_budget_and_map_and_lists_what_it_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let raw = demo_copy(dir.path(), "raw", None);
    let out = dir.path().join("demo");
    let a = ingest_and_fit(&raw, &out, &[]).success();
    let said = stdout(&a);
    assert!(said.contains("uncertainty: TCP U (k = 2) up to"), "{said}");
    let u = json(&out.join("uncertainty.json"));
    // every parameter: U = 2 u_c, and u_c the root of its contributions' squares
    let params = u["parameters"].as_array().unwrap();
    assert_eq!(params.len(), 16, "{u}");
    for p in params {
        let uc = p["u_c"].as_f64().unwrap();
        assert!(uc > 0.0 && (p["U"].as_f64().unwrap() - 2.0 * uc).abs() <= 1e-12 * uc, "{p}");
        let sum: f64 = p["contributions"].as_object().unwrap().values().map(|v| v.as_f64().unwrap().powi(2)).sum();
        assert!((sum.sqrt() - uc).abs() <= 1e-9 * uc, "{p}");
    }
    // an SA export without a tracker description or a temperature: those entries are
    // listed as not included, each with its reason, and contribute nothing
    let entries = u["entries"].as_array().unwrap();
    let left_out: Vec<&serde_json::Value> = entries.iter().filter(|e| !e["included"].as_bool().unwrap()).collect();
    for name in ["tracker", "smr_centring", "averaging", "temperature", "refraction"] {
        let e = left_out.iter().find(|e| e["name"] == name).unwrap_or_else(|| panic!("{name} not listed: {u}"));
        assert!(e["basis"].as_str().unwrap().len() > 10, "{e}");
        assert!(params.iter().all(|p| p["contributions"].get(name).is_none_or(|c| c.as_f64() == Some(0.0))), "{name}");
    }
    // the map: its rows' largest U is the one the summary names
    let map = meta::table::read_parquet(&out.join("tcp_map.parquet")).unwrap();
    let expanded: Vec<f64> = map.column("U_mm").unwrap().f64().unwrap().into_no_null_iter().collect();
    let max = expanded.iter().copied().fold(0.0, f64::max);
    assert_eq!(expanded.len(), u["tcp"]["points"].as_u64().unwrap() as usize);
    assert!((max - u["tcp"]["max_U_mm"].as_f64().unwrap()).abs() <= 1e-9 * max, "{max} {}", u["tcp"]);
    assert!(expanded.iter().all(|u| u.is_finite() && *u > 0.0));
}

#[test]
fn a_tracker_in_dataset_toml_weighs_the_fit_and_enters_the_budget() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain");
    ingest_and_fit(&demo_copy(dir.path(), "raw-plain", None), &plain, &[]).success();
    let tracked = dir.path().join("tracked");
    ingest_and_fit(&demo_copy(dir.path(), "raw-tracked", Some(TRACKER)), &tracked, &[]).success();
    let frame = json(&tracked.join("frame.json"));
    assert!(frame["instrument"]["mpe"]["distance_um"].as_f64() == Some(15.0), "{frame}");
    let (p, t) = (json(&plain.join("uncertainty.json")), json(&tracked.join("uncertainty.json")));
    let entry = |u: &serde_json::Value, name: &str| {
        u["entries"].as_array().unwrap().iter().find(|e| e["name"] == name).cloned()
    };
    assert_eq!(entry(&t, "tracker").unwrap()["included"], true, "{t}");
    assert_eq!(entry(&t, "smr_centring").unwrap()["included"], true, "{t}");
    // the points weighted by the tracker's covariance, not the machine file's sigma:
    // the parameters' uncertainties move
    let uc = |u: &serde_json::Value| -> Vec<f64> {
        u["parameters"].as_array().unwrap().iter().map(|x| x["u_c"].as_f64().unwrap()).collect()
    };
    let moved = uc(&p).iter().zip(uc(&t)).filter(|(a, b)| (*a - b).abs() > 0.01 * a.abs()).count();
    assert!(moved >= 8, "the tracker changed {moved} of 16 uncertainties\n{p}\n{t}");
}

#[test]
fn a_tolerance_is_decided_under_iso_14253_1_with_its_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let wide = ingest_and_fit(&demo_copy(dir.path(), "raw", None), &out, &["--tolerance", "5"]).code(0);
    assert!(stdout(&wide).contains("tolerance (ISO 14253-1): CONFORMS"), "{}", stdout(&wide));
    let fit = json(&out.join("fit.json"));
    let figure = &fit["conformity"]["figures"][0];
    let (value, expanded) = (figure["value_mm"].as_f64().unwrap(), figure["U_mm"].as_f64().unwrap());
    assert!(value > 0.0 && expanded > 0.0, "{fit}");
    let fit_again = |tol: String| {
        meta().arg("fit").arg(&out).args(["--folds", "0", "--bootstrap", "0", "--tolerance", &tol]).assert()
    };
    // the limit below the measured value less U: does not conform (6)
    let a = fit_again(format!("{}", 0.5 * (value - expanded))).code(6);
    assert!(stdout(&a).contains("DOES NOT CONFORM"), "{}", stdout(&a));
    assert_eq!(json(&out.join("fit.json"))["conformity"]["decision"], "does_not_conform");
    // the limit at the measured value: inside the uncertainty range, not proven (7)
    let a = fit_again(format!("{value}")).code(7);
    assert!(stdout(&a).contains("NOT PROVEN"), "{}", stdout(&a));
    // per axis as well as volumetric
    let a = fit_again("volumetric=5,axis=5".into()).code(0);
    assert!(stdout(&a).contains("axis"), "{}", stdout(&a));
    // a tolerance that is not one: a usage error that says the form
    let a = meta().arg("fit").arg(&out).args(["--tolerance", "tight"]).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(err.contains("--tolerance") && err.contains("tight"), "{err}");
}

/// `meta uncertainty` on `dataset` with `draws` draws, in `threads` threads.
fn monte_carlo(dataset: &Path, draws: &str, threads: &str) -> assert_cmd::assert::Assert {
    meta().env("RAYON_NUM_THREADS", threads).arg("uncertainty").arg(dataset).args(["--monte-carlo", draws]).assert()
}

#[test]
fn monte_carlo_agrees_with_gum_within_ten_percent_on_simulated_sessions() {
    // sessions of known truth with a tracker (rectangular MPE), its SMR, a temperature
    // away from 20 °C: every input the budget has, drawn by Monte Carlo from its own
    // distribution (the product alpha (T - 20), the frame's rigid motion) and the
    // identification solved again; GUM's first order must hold within 10 %. The
    // sampling error of a 95 % interval's half-width at 4000 draws is about 2 %.
    let dir = tempfile::tempdir().unwrap();
    let truth = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/table3-truth.toml");
    let mut worst: f64 = 0.0;
    for seed in 1..=4 {
        let raw = dir.path().join(format!("raw-{seed}"));
        meta()
            .args(["simulate", "--seed", &seed.to_string(), "--out"])
            .arg(&raw)
            .arg("--truth")
            .arg(&truth)
            .assert()
            .success();
        std::fs::write(raw.join("dataset.toml"), format!("{TRACKER}[uncertainty]\ntemperature_c = 23.5\n")).unwrap();
        let out = dir.path().join(format!("s{seed}"));
        ingest_and_fit(&raw, &out, &[]).success();
        let said = stdout(&monte_carlo(&out, "4000", "2").success());
        assert!(said.contains("Monte Carlo (JCGM 101): 4000 draws") && said.contains("MC/GUM"), "{said}");
        let mc = &json(&out.join("uncertainty.json"))["monte_carlo"];
        assert_eq!(mc["converged"], 4000, "{mc}");
        for p in mc["parameters"].as_array().unwrap() {
            let r = p["ratio"].as_f64().unwrap();
            worst = worst.max((r - 1.0).abs());
            assert!((0.9..=1.1).contains(&r), "session {seed}: {p}");
        }
        let map = mc["tcp_max_U_mm"].as_f64().unwrap() / mc["tcp_max_U_gum_mm"].as_f64().unwrap();
        worst = worst.max((map - 1.0).abs());
        assert!((0.9..=1.1).contains(&map), "session {seed}: the map's maximum {mc}");
        assert_eq!(mc["within_10_pct"], true, "{mc}");
    }
    println!("largest difference of Monte Carlo's U from GUM's over 4 sessions: {:.1} %", worst * 100.0);
}

#[test]
fn monte_carlo_is_the_same_for_any_thread_count_and_says_what_it_needs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let raw = demo_copy(dir.path(), "raw", None);
    meta().arg("ingest").arg(&raw).arg("--out").arg(&out).assert().success();
    // not fitted: a data error that says what to run
    let a = monte_carlo(&out, "1000", "2").code(3);
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(err.contains("not fitted") && err.contains("meta fit"), "{err}");
    meta().arg("fit").arg(&out).args(["--folds", "2", "--bootstrap", "20", "--seed", "5"]).assert().success();
    let params = std::fs::read(out.join("params.parquet")).unwrap();
    monte_carlo(&out, "1000", "1").success();
    let one = std::fs::read(out.join("uncertainty.json")).unwrap();
    // the map's Monte Carlo U per point beside GUM's, its largest the one stated
    let map = meta::table::read_parquet(&out.join("tcp_map.parquet")).unwrap();
    let mc: Vec<f64> = map.column("U_mc_mm").unwrap().f64().unwrap().into_no_null_iter().collect();
    let largest = mc.iter().copied().fold(0.0, f64::max);
    let stated = json(&out.join("uncertainty.json"))["monte_carlo"]["tcp_max_U_mm"].as_f64().unwrap();
    assert!((largest - stated).abs() <= 1e-12 * stated, "{largest} {stated}");
    monte_carlo(&out, "1000", "2").success();
    assert_eq!(one, std::fs::read(out.join("uncertainty.json")).unwrap(), "one thread and two give the same file");
    // the fit was run again as it was asked (its folds and seed): its tables unchanged
    assert_eq!(params, std::fs::read(out.join("params.parquet")).unwrap());
    let fit = json(&out.join("fit.json"));
    assert_eq!(fit["settings"]["folds"], 2, "{}", fit["settings"]);
    assert_eq!(fit["settings"]["seed"], 5, "{}", fit["settings"]);
    // another seed of the draws, other draws
    meta().arg("uncertainty").arg(&out).args(["--monte-carlo", "1000", "--seed", "9"]).assert().success();
    let u = json(&out.join("uncertainty.json"));
    assert_eq!(u["monte_carlo"]["seed"], 9);
    assert_ne!(one, std::fs::read(out.join("uncertainty.json")).unwrap());
    // a count of draws that is not one
    let a = meta().arg("uncertainty").arg(&out).args(["--monte-carlo", "10"]).assert().code(2);
    assert!(String::from_utf8_lossy(&a.get_output().stderr).contains("--monte-carlo"));
}

#[test]
fn a_tracker_described_in_a_file_of_its_own_is_the_same_tracker() {
    let dir = tempfile::tempdir().unwrap();
    let inline = dir.path().join("inline");
    ingest_and_fit(&demo_copy(dir.path(), "raw-inline", Some(TRACKER)), &inline, &[]).success();
    // one instrument file for every session, named from each dataset.toml
    let body = TRACKER.trim_start_matches("[tracker]\n");
    std::fs::write(dir.path().join("at960.toml"), body).unwrap();
    let named = dir.path().join("named");
    let raw = demo_copy(dir.path(), "raw-named", Some("tracker_file = \"../at960.toml\"\n"));
    ingest_and_fit(&raw, &named, &[]).success();
    let frame = |d: &Path| json(&d.join("frame.json"))["instrument"].clone();
    assert_eq!(frame(&inline), frame(&named));
    assert_eq!(
        json(&inline.join("uncertainty.json"))["parameters"],
        json(&named.join("uncertainty.json"))["parameters"]
    );
    // both, or a file that is not there: what to do, naming the file
    std::fs::write(raw.join("dataset.toml"), format!("tracker_file = \"../at960.toml\"\n{TRACKER}")).unwrap();
    let a = meta().arg("ingest").arg(&raw).arg("--out").arg(dir.path().join("x")).assert().code(3);
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(err.contains("dataset.toml") && err.contains("both [tracker] and tracker_file"), "{err}");
    std::fs::write(raw.join("dataset.toml"), "tracker_file = \"../at901.toml\"\n").unwrap();
    let a = meta().arg("ingest").arg(&raw).arg("--out").arg(dir.path().join("x")).assert().code(3);
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(err.contains("at901.toml"), "{err}");
    assert!(!dir.path().join("x").exists(), "nothing written");
}

#[test]
fn with_a_robust_loss_the_budget_answers_as_the_fit_does() {
    // a robust fit answers to the data through its final weights, not through its
    // sandwich: the budget's response and Monte Carlo's re-solves must agree
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ingest_and_fit(&demo_copy(dir.path(), "raw", None), &out, &["--loss", "huber"]).success();
    monte_carlo(&out, "3000", "2").success();
    let mc = &json(&out.join("uncertainty.json"))["monte_carlo"];
    assert_eq!(mc["within_10_pct"], true, "{mc}");
}
