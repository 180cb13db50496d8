//! The base frame from O, LX and LY (`first-joint`) against the frame identified with
//! the model (`--frame fit`) over simulated nights of one machine whose geometry never
//! changes: each night a new session (new noise, the same truth and tracker), ingested
//! both ways and fitted. Per parameter, the night-to-night scatter of the identified
//! value is compared with the std each way reports (first-joint: the covariance std
//! and the frame's first-order share combined, `std_total`; fit: the covariance std,
//! the frame being part of the model), and with the cluster std of each
//! (`std_cluster`, the nightly charts' model). A chart that judges nights by that std
//! needs the ratio near 1. `cargo test --release --test frame_nights -- --nocapture`
//! prints the table quoted in docs/validation.md and checks the fitted frame's ratios.

use assert_cmd::Command;
use std::path::Path;

fn meta(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("meta").unwrap();
    c.current_dir(dir);
    c
}

/// (parameter, identified value, std of `column`) of one fitted dataset.
fn params(dir: &Path, column: &str) -> Vec<(String, f64, f64)> {
    let path = dir.join("params.parquet");
    let df = meta::table::read_parquet(&path).unwrap();
    let names = meta::table::str_column(&df, "name", &path).unwrap();
    let value = meta::table::f64_column(&df, "identified", &path).unwrap();
    let std = meta::table::f64_column(&df, column, &path).unwrap();
    names.into_iter().zip(value).zip(std).map(|((n, v), s)| (n, v, s)).collect()
}

/// Per parameter: (name, scatter over the nights / rms std), for first-joint with
/// `std_total`, fit with `std`, first-joint and fit with `std_cluster`.
fn nights(n: u64, first_seed: u64) -> [Vec<(String, f64)>; 4] {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let mut runs: [Vec<Vec<(String, f64, f64)>>; 4] = Default::default();
    for night in 0..n {
        let raw = dir.path().join(format!("raw{night}"));
        meta(root)
            .args(["simulate", "--truth", "pipelines/table3-truth.toml", "--seed"])
            .arg((first_seed + night).to_string())
            .arg("--out")
            .arg(&raw)
            .assert()
            .success();
        for (k, frame) in ["first-joint", "fit"].iter().enumerate() {
            let out = dir.path().join(format!("{frame}{night}"));
            meta(root).arg("ingest").arg(&raw).args(["--frame", frame, "--out"]).arg(&out).assert().success();
            meta(root).arg("fit").arg(&out).args(["--folds", "0", "--bootstrap", "0"]).assert().success();
            runs[k].push(params(&out, if k == 0 { "std_total" } else { "std" }));
            runs[k + 2].push(params(&out, "std_cluster"));
        }
    }
    runs.map(|r| {
        r[0].iter()
            .enumerate()
            .map(|(c, (name, _, _))| {
                let v: Vec<f64> = r.iter().map(|p| p[c].1).collect();
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                let scatter = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0)).sqrt();
                // the rms: the scatter's variance against the mean variance
                let std = (r.iter().map(|p| p[c].2 * p[c].2).sum::<f64>() / r.len() as f64).sqrt();
                (name.clone(), scatter / std)
            })
            .collect()
    })
}

#[test]
fn over_40_nights_the_fitted_frames_cluster_std_describes_the_scatter() {
    // FRAME_NIGHTS_SEED: the first night's seed (101 for the figures in
    // docs/validation.md), to see whether a parameter's ratio is the method's or the draw's
    let first = std::env::var("FRAME_NIGHTS_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(101);
    let [fj, fit, fj_cluster, fit_cluster] = nights(40, first);
    println!(
        "| parameter | first-joint scatter / std_total | fit scatter / std | first-joint / std_cluster | fit / std_cluster |"
    );
    println!("|---|---|---|---|---|");
    let mut names: Vec<&String> = fit.iter().map(|(n, _)| n).collect();
    names.extend(fj.iter().map(|(n, _)| n).filter(|n| !fit.iter().any(|(m, _)| m == *n)));
    let show =
        |v: &[(String, f64)], n: &String| v.iter().find(|(m, _)| m == n).map_or("-".into(), |(_, r)| format!("{r:.2}"));
    for n in names {
        println!(
            "| {n} | {} | {} | {} | {} |",
            show(&fj, n),
            show(&fit, n),
            show(&fj_cluster, n),
            show(&fit_cluster, n)
        );
    }
    // 40 nights: a sample std over 39 degrees of freedom lies within 0.58..1.48 of the
    // true one for all of 18 parameters at a family-wise 0.1 % (Bonferroni, chi with
    // 39 df), if the std describes the scatter; their median within 0.85..1.2
    let outside: Vec<&(String, f64)> = fit_cluster.iter().filter(|(_, r)| !(0.58..1.48).contains(r)).collect();
    assert!(outside.is_empty(), "scatter/std_cluster outside 0.58..1.48: {outside:?} of {fit_cluster:?}");
    let mut r: Vec<f64> = fit_cluster.iter().map(|(_, r)| *r).collect();
    r.sort_by(f64::total_cmp);
    let median = r[r.len() / 2];
    assert!((0.85..1.2).contains(&median), "median scatter/std_cluster {median} of {fit_cluster:?}");
}
