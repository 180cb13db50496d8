//! Siemens SINUMERIK 840D sl / 828D: leadscrew compensation (LEC, `%_N_AX_EEC_INI`)
//! and cross compensation (CEC, `%_N_NC_CEC_INI`), from the Function Manual Extended
//! Functions (K3).
//!
//! - **LEC**: `$AA_ENC_COMP[0,N,axis]` at equidistant points `_MIN + N _STEP` up to
//!   `_MAX`. The value is the measured deviation (actual minus nominal, ISO 230-2's
//!   sign): the control alters the actual value by it, so a positive value moves the
//!   axis negative. The first and last values act over the rest of the travel: where
//!   the table does not cover it they are written 0. The point count must fit the
//!   user's MD38000 `$MA_MM_ENC_COMP_MAX_POINTS` (`--points-max`).
//! - **CEC**: `$AN_CEC[t,N]` with the input (base) axis, the output (compensated)
//!   axis, step, min, max: one table per pair of linear axes, the straightness and
//!   squareness of the input axis' motion along the output axis. The sign of a CEC
//!   value is **not public**; the file assumes LEC's and says so, and the sign test
//!   checks it on the machine.
//! - **Swivel data** `$TC_CARR` (CYCLE800): the rotary axes' vectors and offsets, see
//!   [`carr`].

use super::iso230::{Iso230, IsoAxis};
use super::tables::{AxisTable, along, ends_zeroed};
use std::fmt::Write;

/// The most LEC points meta writes per axis (MD38000's maximum is not public; the
/// 808D takes 200, the 840D sl more): the user's MD38000 is given by --points-max.
pub const LEC_MAX_POINTS: usize = 5000;
/// LEC points when --points-max is not given: the 808D's and 828D's fixed size.
pub const LEC_DEFAULT_POINTS: usize = 200;
/// CEC points per table when --points-max is not given (828D: 200, fixed).
pub const CEC_DEFAULT_POINTS: usize = 200;
/// Tables meta writes at most (828D: 8).
pub const CEC_MAX_TABLES: usize = 8;

fn comment(s: &mut String, header: &str) {
    for line in header.lines() {
        let _ = writeln!(s, "; {line}");
    }
}

/// A value in the file: 0.1 nm or 1e-7 deg is below any control's resolution.
fn v(x: f64) -> String {
    super::tables::fixed(x, 7)
}

/// `%_N_AX_EEC_INI` for the axes of `tables`.
pub fn lec(tables: &[AxisTable], header: &str) -> String {
    let mut s = String::from("%_N_AX_EEC_INI\n");
    comment(&mut s, header);
    let _ = writeln!(
        s,
        "; values: the measured deviation (actual - nominal) in mm or deg; a positive value moves the axis negative.\n\
         ; Load with MD32700 ENC_COMP_ENABLE = 0, then set it to 1; active after referencing."
    );
    s.push_str("CHANDATA(1)\n");
    for t in tables {
        let _ = writeln!(s, "; axis {} ({}): {} points", t.name, t.unit(), t.positions.len());
        let n = t.positions.len();
        // the ends act over the rest of the travel: 0 where the table stops short
        for (i, e) in ends_zeroed(&t.positioning, t.covers_travel).iter().enumerate() {
            let _ = writeln!(s, "$AA_ENC_COMP[0,{i},{}]={}", t.name, v(*e));
        }
        let _ = writeln!(s, "$AA_ENC_COMP_STEP[0,{}]={}", t.name, v(t.step));
        let _ = writeln!(s, "$AA_ENC_COMP_MIN[0,{}]={}", t.name, v(t.positions[0]));
        let _ = writeln!(s, "$AA_ENC_COMP_MAX[0,{}]={}", t.name, v(t.positions[n - 1]));
        let _ = writeln!(s, "$AA_ENC_COMP_IS_MODULO[0,{}]=0", t.name);
    }
    s.push_str("M17\n");
    s
}

/// One CEC table: the motion error of `input` along `output`.
pub struct CecTable<'a> {
    pub input: &'a AxisTable,
    pub output: &'a IsoAxis,
    pub values: Vec<f64>,
}

/// The CEC tables of `tables`' linear axes: each ordered pair, the input axis' motion
/// error along the output axis (every other linear axis of `iso`).
pub fn cec_tables<'a>(iso: &'a Iso230, tables: &'a [AxisTable]) -> Vec<CecTable<'a>> {
    let mut out = Vec::new();
    for input in tables.iter().filter(|t| t.linear) {
        for output in iso.axes.iter().filter(|o| o.linear && o.joint != input.joint) {
            out.push(CecTable { input, output, values: along(iso, input, output.joint) });
        }
    }
    out
}

/// `%_N_NC_CEC_INI` of `cec`.
pub fn cec(cec: &[CecTable], header: &str) -> String {
    let mut s = String::from("%_N_NC_CEC_INI\n");
    comment(&mut s, header);
    let _ = writeln!(
        s,
        "; THE SIGN OF $AN_CEC VALUES IS NOT PUBLIC. This file assumes LEC's: each value is the output axis'\n\
         ; deviation (actual - nominal, mm) caused by the input axis' motion, which the control takes off.\n\
         ; Run the sign test (the .sign-test file beside this one) before production; if the measured change has\n\
         ; the opposite sign, negate every $AN_CEC value. Enable with MD32710 CEC_ENABLE (output axis) and\n\
         ; MD41300 CEC_TABLE_ENABLE[t]; the points must fit MD18342 MM_CEC_MAX_POINTS[t]."
    );
    s.push_str("CHANDATA(1)\n");
    for (t, c) in cec.iter().enumerate() {
        let n = c.input.positions.len();
        let _ = writeln!(s, "; table {t}: {} error of axis {}'s motion", c.output.name, c.input.name);
        for (i, e) in ends_zeroed(&c.values, c.input.covers_travel).iter().enumerate() {
            let _ = writeln!(s, "$AN_CEC[{t},{i}]={}", v(*e));
        }
        let _ = writeln!(s, "$AN_CEC_INPUT_AXIS[{t}]=({})", c.input.name);
        let _ = writeln!(s, "$AN_CEC_OUTPUT_AXIS[{t}]=({})", c.output.name);
        let _ = writeln!(s, "$AN_CEC_STEP[{t}]={}", v(c.input.step));
        let _ = writeln!(s, "$AN_CEC_MIN[{t}]={}", v(c.input.positions[0]));
        let _ = writeln!(s, "$AN_CEC_MAX[{t}]={}", v(c.input.positions[n - 1]));
        let _ = writeln!(s, "$AN_CEC_DIRECTION[{t}]=0\n$AN_CEC_MULT_BY_TABLE[{t}]=0\n$AN_CEC_IS_MODULO[{t}]=0");
    }
    s.push_str("M17\n");
    s
}

/// The swivel data set `$TC_CARR..[n]` of a machine with two rotary axes: their axis
/// vectors V1, V2 and offset vectors I1..I4 (mm, machine frame, at home), from the
/// calibrated axis lines. Kind "T" (head: both axes move the tool), "P" (table: both
/// move the workpiece) or "M" (mixed) is given by the caller from the machine's chain.
pub fn carr(iso: &Iso230, set: usize, kind: char, header: &str) -> Result<String, String> {
    let rotary: Vec<usize> = (0..iso.axes.len()).filter(|&k| !iso.axes[k].linear).collect();
    if rotary.len() != 2 {
        return Err(format!("swivel data ($TC_CARR) describe two rotary axes; this machine has {}", rotary.len()));
    }
    let (l1, l2) = (&iso.lines[rotary[0]], &iso.lines[rotary[1]]);
    // the chain goes from the first rotary axis to the second to the tool:
    // I1 from the first axis' point to the second's, I2 from the second's to the tool,
    // and the closure I3 = -(I1 + I2) back to the first axis
    let i1 = l2.point - l1.point;
    let i2 = iso.tool - l2.point;
    let i3 = -(i1 + i2);
    let mut s = String::from("%_N_TC_CARR_SPF\n");
    comment(&mut s, header);
    let _ = writeln!(
        s,
        "; swivel data set {set}: rotary axes {} (V1) and {} (V2), calibrated axis lines at home, mm, machine frame.\n\
         ; I1 = axis 1 -> axis 2, I2 = axis 2 -> tool point, I3 = closure; I4 unused (0). Check the kind and the\n\
         ; directions against CYCLE800's convention for this machine (an axis moving the workpiece reverses its vector).",
        iso.axes[rotary[0]].name, iso.axes[rotary[1]].name
    );
    // 1e-9: a direction to 1e-7 would move a tool 400 mm away by 40 nm
    let put = |s: &mut String, first: usize, x: &nalgebra::Vector3<f64>| {
        for k in 0..3 {
            let _ = writeln!(s, "$TC_CARR{}[{set}]={}", first + k, super::tables::fixed(x[k], 9));
        }
    };
    put(&mut s, 1, &i1);
    put(&mut s, 4, &i2);
    put(&mut s, 7, &l1.direction);
    put(&mut s, 10, &l2.direction);
    put(&mut s, 15, &i3);
    put(&mut s, 18, &nalgebra::Vector3::zeros());
    let _ = writeln!(s, "$TC_CARR23[{set}]=\"{kind}\"");
    let _ = writeln!(
        s,
        "$TC_CARR35[{set}]=\"{}\"\n$TC_CARR36[{set}]=\"{}\"",
        iso.axes[rotary[0]].name, iso.axes[rotary[1]].name
    );
    s.push_str("M17\n");
    Ok(s)
}
