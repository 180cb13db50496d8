//! `meta machines [show NAME]`: the machine definitions built into meta.

use super::Outcome;
use crate::machine::builtin;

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
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    match args.action {
        None => {
            for (name, _) in builtin::BUILTIN {
                let m = builtin::builtin(name).ok_or_else(|| anyhow::anyhow!("built-in {name} missing"))??;
                println!(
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
            print!("{text}");
        }
    }
    Ok(Outcome::Done)
}
