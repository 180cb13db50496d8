//! LinuxCNC: a `COMP_FILE` per joint (type 0: nominal, forward, reverse, absolute
//! positions) and the `[JOINT_n]` lines that load them.
//!
//! The loader (src/emc/motion/usrmotintf.cc) reads `%lf %lf %lf` lines and stops at
//! the first line that is not three numbers, so the files hold nothing else: no
//! header, comment or blank line. At most 256 triplets, nominal strictly increasing.
//! Type 0's columns are where the joint actually is when commanded to `nominal`,
//! travelling forward and in reverse; LinuxCNC turns them into the trim `nominal -
//! actual` it adds to the joint command, holding the end trims beyond the table.
//! meta's model has no backlash: both columns are the same.

use super::tables::AxisTable;
use std::fmt::Write;

/// `EMCMOT_COMP_SIZE`.
pub const MAX_POINTS: usize = 256;

/// The digits written: 1 nm, 1e-7 deg.
fn number(v: f64, linear: bool) -> String {
    super::tables::fixed(v, if linear { 6 } else { 7 })
}

/// One joint's COMP_FILE, or why it cannot be written.
pub fn comp_file(t: &AxisTable) -> Result<String, String> {
    if t.positions.len() > MAX_POINTS {
        return Err(format!("{} has {} points; LinuxCNC takes at most {MAX_POINTS}", t.name, t.positions.len()));
    }
    // the actual positions must increase too: a correction that changes faster than the
    // axis moves would turn the joint back
    if let Some(w) = t.positions.windows(2).zip(t.positioning.windows(2)).position(|(p, e)| p[1] + e[1] <= p[0] + e[0])
    {
        return Err(format!(
            "{}: the correction changes faster than the axis moves between {} and {} {}: the model's error there is not a \
             positioning error a table can carry",
            t.name,
            t.positions[w],
            t.positions[w + 1],
            t.unit()
        ));
    }
    let mut s = String::new();
    let mut last: Option<f64> = None;
    for (p, e) in t.positions.iter().zip(&t.positioning) {
        let nominal = number(*p, t.linear);
        let n: f64 = nominal.parse().unwrap_or(*p);
        if last.is_some_and(|l| n <= l) {
            return Err(format!(
                "{}: positions {} and {nominal} are equal at the written precision; LinuxCNC needs them to increase: \
                 use a larger --step",
                t.name,
                last.unwrap_or_default()
            ));
        }
        last = Some(n);
        let actual = number(p + e, t.linear);
        let _ = writeln!(s, "{nominal} {actual} {actual}");
    }
    Ok(s)
}

/// The ini lines that load the files `files[i]` for the joints of `tables`.
pub fn ini(tables: &[AxisTable], files: &[String], header: &str) -> String {
    let mut s = String::new();
    for line in header.lines() {
        let _ = writeln!(s, "# {line}");
    }
    let _ = writeln!(
        s,
        "# Add to the machine's .ini. The joint numbers are the machine file's order of joints (the first is\n\
         # JOINT_0): check them against your [KINS] before loading. COMP_FILE disables BACKLASH."
    );
    for (t, f) in tables.iter().zip(files) {
        let _ = writeln!(
            s,
            "\n[JOINT_{}]\n# axis {} ({}), {} points\nCOMP_FILE = {f}\nCOMP_FILE_TYPE = 0",
            t.joint,
            t.name,
            t.unit(),
            t.positions.len()
        );
    }
    s
}
