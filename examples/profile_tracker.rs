//! Times the dwell-window stage of a tracker-log ingest of about N samples (default
//! 5,000,000): `cargo run --release --example profile_tracker [-- N]`.

use meta::ingest::tracker_log::{self, TrackerOptions};
use meta::machine::Machine;
use meta::simulate::{self, SimSpec, tracker_writer};
use std::path::Path;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(5_000_000);
    let m = Machine::load(Path::new("pipelines/machines/compound5.toml"))?;
    let poses = n / 400; // two points of 200 samples per pose
    let spec = SimSpec::paper(&m, m.nominal(), poses * 5 / 6, poses - poses * 5 / 6, 1);
    let s = simulate::simulate(&m, &spec);
    let t = tracker_writer::TrackerLogSpec::default();
    let (files, _) = tracker_writer::render(&m, &s, &t, 1);
    let opts = TrackerOptions { clock_offset_s: t.clock_offset_s, ..Default::default() };
    for _ in 0..3 {
        let start = Instant::now();
        let conv = tracker_log::convert(&files[0].1[..], &files[1].1, &m, &opts).map_err(anyhow::Error::msg)?;
        println!("{} points from {} MB of log: {:?}", conv.points.len(), files[0].1.len() / 1_000_000, start.elapsed());
    }
    Ok(())
}
