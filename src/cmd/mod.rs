//! One module per subcommand, each with `Args` (clap derive) and
//! `run(args) -> anyhow::Result<Outcome>`: parse, call the library, print. `cli`
//! alone turns the outcome (or the error) into the exit code.
//!
//! Flag values are checked here by clap value parsers, so that a bad value is a
//! usage error (exit 2) before anything runs.

/// `println!` that does not panic when standard output is gone (`meta verify | head`):
/// a command's work is its files, and its words are lost with the pipe, not the run.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `eprintln!` that does not panic when standard error is gone.
macro_rules! say_err {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

pub(crate) use {say, say_err};

pub mod compensate;
pub mod export;
pub mod fit;
pub mod ingest;
pub mod init;
pub mod machines;
pub mod plan;
pub mod progress;
pub mod report;
pub mod run;
pub mod simulate;
pub mod uncertainty;

/// Test poses (name, joints) with the file they are planned in.
pub type TestPoseFile = (String, Vec<(String, Vec<f64>)>);

/// The flags of a standard's test poses, shared by `meta plan` and `meta simulate`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct IsoFlags {
    /// ISO 9283 test poses: this many cycles of P1-P5 on the ISO cube (the standard: 30).
    #[arg(long, value_name = "CYCLES", value_parser = clap::value_parser!(u32).range(2..=1000))]
    pub iso9283: Option<u32>,
    /// ISO 230-2 test runs of this linear axis (repeatable): bidirectional runs at
    /// targets over its stroke.
    #[arg(long = "iso230-2", value_name = "AXIS")]
    pub iso230_2: Vec<String>,
    /// ISO 230-2 targets per axis (default: 5 per metre of stroke, at least 5).
    #[arg(long, value_parser = clap::value_parser!(u32).range(2..=1000))]
    pub iso_targets: Option<u32>,
    /// ISO 230-2 runs each way (the standard: 5).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(2..=100))]
    pub iso_runs: u32,
}

impl IsoFlags {
    pub fn any(&self) -> bool {
        self.iso9283.is_some() || !self.iso230_2.is_empty()
    }

    /// The test poses asked, each set of them with the file name it is planned in.
    pub fn poses(
        &self,
        machine: &crate::machine::Machine,
        strokes: &[(f64, f64)],
        seed: u64,
    ) -> Result<Vec<TestPoseFile>, crate::error::UsageError> {
        let mut out = Vec::new();
        if let Some(cycles) = self.iso9283 {
            let p = crate::plan::iso::iso9283(machine, &machine.nominal(), strokes, cycles as usize)
                .map_err(crate::error::UsageError)?;
            out.push(("iso9283.csv".to_string(), p));
        }
        for axis in &self.iso230_2 {
            let targets = self.iso_targets.map(|t| t as usize);
            let p = crate::plan::iso::iso230(machine, axis, strokes, targets, self.iso_runs as usize, seed)
                .map_err(crate::error::UsageError)?;
            out.push((format!("iso230-2-{axis}.csv"), p));
        }
        Ok(out)
    }
}
pub mod verify;

use std::str::FromStr;

/// How a command ended, when it did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything done.
    Done,
    /// A nightly run flagged drift.
    Drift,
    /// A nightly run could not process some sessions (the others were processed).
    SessionsFailed,
    /// A toleranced session does not conform (ISO 14253-1: proven outside).
    DoesNotConform,
    /// A toleranced session's conformity is not proven either way.
    NotProven,
}

impl Outcome {
    /// The outcome of sessions' decisions: a proven failure over an unproven one.
    pub fn of_conformity<'a>(
        decisions: impl Iterator<Item = &'a crate::dataset::uncertainty_json::Conformity>,
    ) -> Outcome {
        use crate::accuracy::Decision;
        match crate::fit::conformity::overall(decisions.map(|c| c.decision)) {
            Decision::Conforms => Outcome::Done,
            Decision::NotProven => Outcome::NotProven,
            Decision::DoesNotConform => Outcome::DoesNotConform,
        }
    }
}

/// The tolerance's decision in one line: `CONFORMS` / `DOES NOT CONFORM` / `NOT
/// PROVEN`, each figure's value, U and limit.
pub fn conformity_line(c: &crate::dataset::uncertainty_json::Conformity) -> String {
    let figures: Vec<String> = c
        .figures
        .iter()
        .map(|f| {
            format!(
                "{} {:.4} mm (U {:.4} mm at {}) against {} mm: {}",
                f.figure,
                f.value_mm,
                f.expanded_mm,
                f.pose,
                f.limit_mm,
                f.decision.as_str()
            )
        })
        .collect();
    format!("tolerance (ISO 14253-1): {}; {}", c.decision.as_str().to_uppercase(), figures.join("; "))
}

/// A tolerance flag: `0.05` (volumetric, mm) or `volumetric=0.05,axis=0.03`.
pub fn parse_tolerance(s: &str) -> Result<crate::accuracy::Tolerance, String> {
    crate::accuracy::Tolerance::parse(s)
}

fn number(p: &str) -> Result<f64, String> {
    let v = f64::from_str(p.trim()).map_err(|_| format!("`{}` is not a number", p.trim()))?;
    if !v.is_finite() {
        return Err(format!("`{}` is not a finite number", p.trim()));
    }
    Ok(v)
}

/// Parse `a,b,c` into exactly N finite numbers.
pub fn parse_list<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers, got {}", parts.len()));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = number(p)?;
    }
    Ok(out)
}

/// Six positive sigmas `x,y,z,i,j,k`.
pub fn parse_sigma(s: &str) -> Result<[f64; 6], String> {
    let v = parse_list::<6>(s)?;
    if v.iter().any(|x| *x <= 0.0) {
        return Err("every sigma must be a positive number (x,y,z in mm, i,j,k in rad)".into());
    }
    Ok(v)
}

/// A point noise: one value (isotropic) or `x,y,z`, each >= 0 (mm).
pub fn parse_noise(s: &str) -> Result<[f64; 3], String> {
    let v = match s.split(',').count() {
        1 => [number(s)?; 3],
        _ => parse_list::<3>(s)?,
    };
    if v.iter().any(|x| *x < 0.0) {
        return Err("noise must be >= 0 mm".into());
    }
    Ok(v)
}

/// Folds of a cross-validation: 0 (none) or 2 or more.
pub fn parse_folds(s: &str) -> Result<usize, String> {
    let k: usize = s.trim().parse().map_err(|_| format!("`{s}` is not a whole number >= 0"))?;
    if k == 1 {
        return Err("1 fold leaves nothing to train on: use 0 (no cross-validation) or 2 or more".into());
    }
    if k > crate::fit::MAX_FOLDS {
        return Err(format!("{k} folds: at most {}", crate::fit::MAX_FOLDS));
    }
    Ok(k)
}

/// Bootstrap replicates: 0 (none) up to [`crate::fit::MAX_BOOTSTRAP`].
pub fn parse_bootstrap(s: &str) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|_| format!("`{s}` is not a whole number >= 0"))?;
    if n > crate::fit::MAX_BOOTSTRAP {
        return Err(format!("{n} replicates: at most {}", crate::fit::MAX_BOOTSTRAP));
    }
    Ok(n)
}

/// A number > 0.
pub fn parse_positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v <= 0.0 {
        return Err(format!("{v} must be a positive number"));
    }
    Ok(v)
}

/// A finite number.
pub fn parse_finite(s: &str) -> Result<f64, String> {
    number(s)
}

/// A share in 0..1.
pub fn parse_share(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if !(0.0..=1.0).contains(&v) {
        return Err(format!("{v} must be a share between 0 and 1"));
    }
    Ok(v)
}

/// A share strictly between 0 and 1.
pub fn parse_open_share(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if !(v > 0.0 && v < 1.0) {
        return Err(format!("{v} must be strictly between 0 and 1"));
    }
    Ok(v)
}

/// Parse `NAME=LO:HI`.
/// The machine's measuring strokes with `--stroke NAME=LO:HI` overrides, each inside
/// its joint's range.
pub fn strokes(machine: &crate::machine::Machine, given: &[(String, f64, f64)]) -> anyhow::Result<Vec<(f64, f64)>> {
    let mut strokes: Vec<(f64, f64)> = machine.joints.iter().map(|j| j.measure).collect();
    for (name, lo, hi) in given {
        let j = machine.joint_index(name).ok_or_else(|| {
            crate::error::DataError(format!("--stroke {name}=...: machine {} has no joint {name}", machine.name))
        })?;
        let (min, max) = machine.joints[j].range;
        if *lo < min || *hi > max {
            return Err(crate::error::DataError(format!(
                "--stroke {name}={lo}:{hi} leaves the joint's range {min}:{max}"
            ))
            .into());
        }
        strokes[j] = (*lo, *hi);
    }
    Ok(strokes)
}

pub fn parse_stroke(s: &str) -> Result<(String, f64, f64), String> {
    let (name, range) = s.split_once('=').ok_or("expected NAME=LO:HI, e.g. X=-280:0")?;
    let (lo, hi) = range.split_once(':').ok_or("expected NAME=LO:HI, e.g. X=-280:0")?;
    let (lo, hi) = (number(lo)?, number(hi)?);
    if lo > hi {
        return Err(format!("stroke {lo}:{hi} must be LO:HI with LO <= HI"));
    }
    if name.trim().is_empty() {
        return Err("expected NAME=LO:HI, e.g. X=-280:0: the joint name is empty".into());
    }
    Ok((name.trim().to_string(), lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_flag_values_are_refused_by_the_parsers() {
        assert!(parse_sigma("0.03,0.07,0,0.0003,0.0005,0.0001").is_err());
        assert!(parse_sigma("1,2").is_err());
        assert!(parse_sigma("0.03,0.07,0.05,0.0003,0.0005,0.0001").is_ok());
        assert!(parse_folds("1").is_err() && parse_folds("-3").is_err() && parse_folds("x").is_err());
        assert_eq!(parse_folds("0"), Ok(0));
        assert!(parse_stroke("X=0:-280").is_err() && parse_stroke("X=a:1").is_err() && parse_stroke("=1:2").is_err());
        assert!(parse_noise("-0.1").is_err() && parse_noise("0.1,0.2").is_err());
        assert_eq!(parse_noise("0.02"), Ok([0.02; 3]));
        assert!(parse_share("1.5").is_err() && parse_positive("0").is_err() && parse_finite("inf").is_err());
    }
}
