//! How far apart two fits of the same session are, in units of each parameter's
//! std: `cargo run --release --example compare_fits -- DATASET_A DATASET_B`.
//! Used to check that a change of the solver leaves the identification as it was.

use meta::dataset::fit_tables::read_params;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [a, b] = args.as_slice() else { anyhow::bail!("usage: compare_fits DATASET_A DATASET_B") };
    let pa = read_params(&Path::new(a).join("params.parquet"))?;
    let pb = read_params(&Path::new(b).join("params.parquet"))?;
    let mut worst = 0.0f64;
    for (x, y) in pa.iter().zip(&pb) {
        anyhow::ensure!(x.name == y.name, "the parameters differ: {} and {}", x.name, y.name);
        let z = (x.identified - y.identified).abs() / x.std;
        worst = worst.max(z);
        println!("{:<8} {:>22.15} {:>22.15} {:>10.2e} std", x.name, x.identified, y.identified, z);
    }
    println!("largest difference: {worst:.2e} std");
    Ok(())
}
