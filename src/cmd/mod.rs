//! One module per subcommand, each with `Args` (clap derive) and
//! `run(args) -> anyhow::Result<u8>` returning the exit code.

pub mod compensate;
pub mod fit;
pub mod ingest;
pub mod report;
pub mod run;
pub mod simulate;

use std::str::FromStr;

/// Parse `a,b,c` into exactly N numbers (for clap's `value_parser`).
pub fn parse_list<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers, got {}", parts.len()));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = f64::from_str(p).map_err(|_| format!("`{p}` is not a number"))?;
        if !o.is_finite() {
            return Err(format!("`{p}` is not a finite number"));
        }
    }
    Ok(out)
}

/// Parse `NAME=LO:HI`.
pub fn parse_stroke(s: &str) -> Result<(String, f64, f64), String> {
    let (name, range) = s.split_once('=').ok_or("expected NAME=LO:HI, e.g. X=-280:0")?;
    let (lo, hi) = range.split_once(':').ok_or("expected NAME=LO:HI, e.g. X=-280:0")?;
    let lo: f64 = lo.trim().parse().map_err(|_| format!("`{lo}` is not a number"))?;
    let hi: f64 = hi.trim().parse().map_err(|_| format!("`{hi}` is not a number"))?;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(format!("stroke {lo}:{hi} must be LO:HI with LO <= HI"));
    }
    Ok((name.trim().to_string(), lo, hi))
}

/// The parameters to identify: the machine's `identify = true` set, with `free` added
/// and `fix` taken away (names from the command line).
pub fn free_parameters(
    machine: &crate::machine::Machine,
    fix: &[String],
    free: &[String],
) -> Result<Vec<usize>, crate::cli::DataError> {
    let fix = machine.param_indices(fix).map_err(|e| crate::cli::DataError(format!("--fix: {e}")))?;
    let add = machine.param_indices(free).map_err(|e| crate::cli::DataError(format!("--free: {e}")))?;
    Ok((0..machine.params.len())
        .filter(|i| (machine.params[*i].identify || add.contains(i)) && !fix.contains(i))
        .collect())
}
