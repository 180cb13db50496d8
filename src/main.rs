//! The `meta` binary: parse the command line, run, map the outcome to an exit code.
//! All logic lives in the library (`meta::cli`).

fn main() -> std::process::ExitCode {
    meta::cli::main()
}
