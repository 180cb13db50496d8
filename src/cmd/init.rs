//! `meta init [DIR]`: set up a measurement project in a folder of the user's own.

use super::Outcome;
use crate::project::{self, Done};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Project folder (created if needed; default: the current folder).
    #[arg(default_value = ".")]
    pub dir: PathBuf,
    /// The built-in machine the pipelines use (see `meta machines`).
    #[arg(long, default_value = "compound5")]
    pub machine: String,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    // the units and cron lines run this very binary
    let meta = std::env::current_exe().map_err(|e| anyhow::anyhow!("cannot tell where this meta is: {e}"))?;
    let done = project::init(&args.dir, &args.machine, &meta)?;
    for d in &done {
        match d {
            Done::Written(p) => say!("wrote {}", p.display()),
            Done::Kept(p) => say!("kept {} (it exists)", p.display()),
        }
    }
    let dir = crate::pipeline::absolute(&args.dir);
    say!(
        "project for {} in {}: copy a session into {}/data/raw/<name>, then run `meta run` there",
        args.machine,
        dir.display(),
        dir.display()
    );
    Ok(Outcome::Done)
}
