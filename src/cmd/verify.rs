//! `meta verify NEW --model FITTED [--register base,tool]`: a calibration checked on
//! another session, its chain kept and the frames named identified again.

use super::Outcome;
use crate::fit::reverify;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The new session, ingested (`meta ingest`) with the model's machine.
    pub dataset: PathBuf,
    /// The fitted dataset whose calibration is judged (after `meta fit`).
    #[arg(long)]
    pub model: PathBuf,
    /// What is identified again on the new session: `base` (the base frame), `tool`
    /// (the tool point; its rotation too where the poses measure orientation), or
    /// parameter names.
    #[arg(long, value_delimiter = ',', default_value = "base,tool")]
    pub register: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let progress = super::progress::Terminal::new();
    crate::progress::Progress::stage(&progress, &format!("verify {}", args.dataset.display()));
    let (machine, v) = reverify::reverify_dataset(&args.dataset, &args.model, &args.register)?;
    let names: Vec<&str> = v.register.iter().map(|&i| machine.params[i].name.as_str()).collect();
    let again = if names.is_empty() {
        "nothing identified again: the machine has no base or tool frame link, so the calibration is carried over in each session's own base frame, its construction's error included (ingest both sessions with --frame fit to identify the base again)".into()
    } else {
        format!("{} identified again ({})", args.register.join(" and "), names.join(" "))
    };
    say!(
        "verified the calibration of {} on {}: {}, {again}",
        args.model.display(),
        args.dataset.display(),
        crate::text::count(v.poses.len(), "pose", "poses")
    );
    say!(
        "position error RMS: {:.4} mm nominal -> {:.4} mm calibrated ({}); the calibration's own frames carried over: {:.4} mm",
        v.rms.before,
        v.rms.after,
        crate::fit::verify::change(v.rms.before, v.rms.after),
        v.rms.transfer
    );
    say!("{:<28} {:>5} {:>12} {:>12} {:>10}", "Table 4 (every pose)", "unit", "before", "after", "reduction");
    for r in v.rows() {
        say!("{:<28} {:>5} {:>12.5} {:>12.5} {:>9.1}%", r.error, r.unit, r.before, r.after, r.reduction_pct);
    }
    let path = write(&args.dataset, &args.model, &machine, &v)?;
    say!(
        "wrote {} and {} (.svg)",
        path.display(),
        args.dataset.join(format!("{}.png", crate::report::verify_figure::STEM)).display()
    );
    Ok(Outcome::Done)
}

/// What a verification writes beside the new session's poses: `verify.json` (its
/// path returned) and the figure; for `meta verify` and `verify` pipelines.
pub fn write(
    dataset: &std::path::Path,
    model: &std::path::Path,
    machine: &crate::machine::Machine,
    v: &reverify::Reverified,
) -> anyhow::Result<PathBuf> {
    let path = reverify::write(dataset, model, machine, v)?;
    let model_name = model.file_name().unwrap_or_default().to_string_lossy().into_owned();
    crate::report::verify_figure::write(dataset, &model_name, v)?;
    Ok(path)
}
