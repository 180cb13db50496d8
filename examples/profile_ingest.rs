//! Stage timings of an ingest of `N` points (default 1,000,000): what the `ingest`
//! benchmark measures as a whole, split so that the slow stage shows.
//! `cargo run --release --example profile_ingest [-- N]`

use meta::dataset::records;
use meta::ingest::{axes, sa, session, stage as output};
use meta::machine::Machine;
use meta::simulate::{self, Dialect, SimSpec, sa_writer};
use std::path::Path;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1_000_000);
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml"))?;
    let poses = n / 2;
    let spec = SimSpec::paper(&m, m.nominal(), poses * 5 / 6, poses - poses * 5 / 6, 1);
    let s = simulate::simulate(&m, &spec);
    let files = sa_writer::render(&m, &s, &Dialect::default());
    let (sa_files, axes_files): (Vec<_>, Vec<_>) = files.into_iter().partition(|(n, _)| n != "axes.csv");
    let opts = session::IngestOptions::default();
    let dir = tempfile::tempdir()?;

    let t = Instant::now();
    let text = std::str::from_utf8(&sa_files[0].1)?;
    println!("  utf8 check: {:?}", t.elapsed());
    let t = Instant::now();
    let lines = meta::ingest::numbered_lines(text);
    println!("  numbered_lines ({}): {:?}", lines.len(), t.elapsed());
    let t = Instant::now();
    let f = sa::parse_bytes(&sa_files[0].1, "points.txt")?;
    println!("parse SA ({} points): {:?}", f.points.len(), t.elapsed());
    let t = Instant::now();
    let log = axes::parse(&axes_files[0].1[..], "axes.csv", &m)?;
    println!("parse axis log ({} rows): {:?}", log.rows.len(), t.elapsed());
    let t = Instant::now();
    let ing = session::ingest(&sa_files, ("axes.csv", &axes_files[0].1), &m, &opts)?;
    println!("ingest in memory ({} poses): {:?}", ing.poses.len(), t.elapsed());
    let t = Instant::now();
    let mut poses = records::poses_frame(&m, &ing.poses)?;
    println!("poses frame: {:?}", t.elapsed());
    let t = Instant::now();
    let mut points = records::points_frame(&ing.points)?;
    println!("points frame: {:?}", t.elapsed());
    let t = Instant::now();
    meta::table::write_parquet(&dir.path().join("poses.parquet"), &mut poses)?;
    println!("write poses: {:?}", t.elapsed());
    let t = Instant::now();
    meta::table::write_parquet(&dir.path().join("points.parquet"), &mut points)?;
    println!("write points: {:?}", t.elapsed());
    let t = Instant::now();
    output::write_all(dir.path(), &m, &ing, &opts, &[])?;
    println!("write_all: {:?}", t.elapsed());
    Ok(())
}
