//! Heidenhain TNC compensation tables: a `.COM` table per axis (column `AXISPOS`, the
//! compensation points relative to the machine datum, and a value column per axis it
//! corrects) and the `.CMA` assignment that activates them (iTNC 530 HSCI Technical
//! Manual; table grammar after pyLSV2's table reader: `BEGIN NAME.COM MM`, a line of
//! column names whose positions fix the column widths, fixed-width rows, `[END]`).
//! Whether a value is the error or the correction is not public: meta writes the
//! error (actual - nominal) and emits a sign test. Old TNCs take at most 256 points
//! spaced by a power of two micrometres; the limits of newer ones are not public.

use super::tables::AxisTable;
use std::fmt::Write;

/// The most points of a table (old TNCs; newer ones are not known to take more).
pub const MAX_POINTS: usize = 256;
const WIDTH: usize = 16;

fn cell(x: f64) -> String {
    format!("{:<WIDTH$}", super::tables::signed(x, 5))
}

/// The `.COM` table `name` of `input`'s positions: `columns` are (axis name, values).
pub fn com(name: &str, input: &AxisTable, columns: &[(String, Vec<f64>)]) -> String {
    let mut s = format!("BEGIN {name} MM\n");
    let mut head = format!("{:<8}{:<WIDTH$}", "NR", "AXISPOS");
    for (c, _) in columns {
        head += &format!("{c:<WIDTH$}");
    }
    let _ = writeln!(s, "{}", head.trim_end());
    for (i, p) in input.positions.iter().enumerate() {
        let mut row = format!("{i:<8}{}", cell(*p));
        for (_, v) in columns {
            row += &cell(v[i]);
        }
        let _ = writeln!(s, "{}", row.trim_end());
    }
    s.push_str("[END]\n");
    s
}

/// The `.CMA` assignment: one line, active, naming each input axis' `.COM` table.
pub fn cma(name: &str, tables: &[(String, String)]) -> String {
    let mut s = format!("BEGIN {name} MM\n");
    let mut head = format!("{:<8}{:<8}", "NR", "ACTIVE");
    let mut row = format!("{:<8}{:<8}", 0, "*");
    for (axis, com) in tables {
        let w = com.len().max(axis.len()) + 2;
        head += &format!("{axis:<w$}");
        row += &format!("{com:<w$}");
    }
    let _ = writeln!(s, "{}\n{}", head.trim_end(), row.trim_end());
    s.push_str("[END]\n");
    s
}
