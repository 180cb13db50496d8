//! Each parameter's session-to-session spread in a nightly history against its
//! sessions' own std (covariance and base frame): `cargo run --release --example history_spread -- history.parquet`.
//! A ratio well above 1 means the sessions scatter more than their covariance says.

fn main() -> anyhow::Result<()> {
    let path = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "history.parquet".into()));
    let rows = meta::nightly::history::read(&path)?;
    let mut params: Vec<&str> = Vec::new();
    for r in &rows {
        if !params.contains(&r.parameter.as_str()) {
            params.push(&r.parameter);
        }
    }
    for p in params {
        let v: Vec<f64> = rows.iter().filter(|r| r.parameter == p).map(|r| r.identified).collect();
        let s: Vec<f64> = rows.iter().filter(|r| r.parameter == p).map(|r| r.std_total).collect();
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let spread = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let std = (s.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        println!("{p:8} spread {spread:10.5} std {std:10.5} ratio {:5.2}", spread / std);
    }
    Ok(())
}
