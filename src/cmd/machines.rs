//! `meta machines [show NAME | import URDF]`: the machine definitions built into
//! meta, and machine files made from a robot's URDF.

use super::Outcome;
use crate::machine::{Machine, builtin, urdf};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
}

#[derive(clap::Subcommand, Debug)]
pub enum Action {
    /// Print a built-in machine's definition as TOML, to copy and edit.
    Show {
        /// A built-in machine's name.
        name: String,
    },
    /// Write a machine file from a URDF robot description: the chain from --base to
    /// --tip, one `urdf` link per moving joint, a base frame and a tool point.
    Import {
        /// The URDF file.
        urdf: PathBuf,
        /// The link the chain starts at (the robot's base, measured in the tracker's
        /// frame through a base frame the fit identifies).
        #[arg(long)]
        base: String,
        /// The link the chain ends at; the measured point is a tool point on it.
        #[arg(long)]
        tip: String,
        /// What else the machine identifies: none, a joint offset per joint, or those
        /// and the six placement errors of every joint origin.
        #[arg(long, value_enum, default_value = "full")]
        errors: urdf::Errors,
        /// The machine file to write (default: <robot>.toml here). An existing file is
        /// kept unless --force.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing --out file.
        #[arg(long)]
        force: bool,
    },
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    match args.action {
        None => {
            for (name, _) in builtin::BUILTIN {
                let m = builtin::builtin(name).ok_or_else(|| anyhow::anyhow!("built-in {name} missing"))??;
                say!(
                    "{name:<12} {} ({} joints, {} parameters, {} identified)",
                    m.description,
                    m.joints.len(),
                    m.params.len(),
                    m.identified().len()
                );
            }
        }
        Some(Action::Show { name }) => {
            let text = builtin::text(&name).ok_or_else(|| builtin::unknown(&name))?;
            {
                use std::io::Write as _;
                let _ = write!(std::io::stdout(), "{text}");
            }
        }
        Some(Action::Import { urdf: path, base, tip, errors, out, force }) => {
            import(&path, &base, &tip, errors, out, force)?
        }
    }
    Ok(Outcome::Done)
}

fn import(
    path: &std::path::Path,
    base: &str,
    tip: &str,
    errors: urdf::Errors,
    out: Option<PathBuf>,
    force: bool,
) -> anyhow::Result<()> {
    let bytes = std::fs::read(path)
        .map_err(|e| crate::machine::MachineError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
    let text = String::from_utf8(bytes).map_err(|_| crate::machine::MachineError::Urdf {
        path: path.to_path_buf(),
        line: None,
        message: "not UTF-8 text: save the URDF as UTF-8".into(),
    })?;
    let robot = urdf::parse(&text, path)?;
    let source = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let toml = urdf::machine_text(&robot, base, tip, errors, &source)
        .map_err(|message| crate::machine::MachineError::Urdf { path: path.to_path_buf(), line: None, message })?;
    let out = out.unwrap_or_else(|| PathBuf::from(format!("{}.toml", robot.name)));
    let machine = Machine::from_toml(&toml, &out)?;
    if out.exists() && !force {
        return Err(crate::error::UsageError(format!(
            "{} exists: give another --out, or --force to replace it",
            out.display()
        ))
        .into());
    }
    crate::atomic::write(&out, toml.as_bytes()).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
    say_err!("meta: machines import {}", path.display());
    say!(
        "{}: {} joints, {} parameters ({} to identify), chain {base} -> {tip}",
        out.display(),
        machine.joints.len(),
        machine.params.len(),
        machine.identified().len()
    );
    Ok(())
}
