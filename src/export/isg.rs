//! ISG kernel / Beckhoff TwinCAT CNC volumetric compensation (VOLCOMP): the `.lis`
//! configuration and an `ISG_CSV` error file in ISO 230-1's names (ISG writes the
//! location errors without the `E`: `C0Y`), offsets in mm and angles in rad,
//! positions of linear axes in mm and of rotary axes in degrees (Beckhoff infosys,
//! tf5280_volumetric_comp). VOLCOMP compensates the tool's position only, not its
//! orientation.

use super::iso230::Iso230;
use crate::kinematics::Chain;
use crate::machine::Machine;
use std::fmt::Write;

fn number(x: f64) -> String {
    super::tables::fixed(x, 9)
}

/// The error file: the location errors as one block, then each axis' component
/// errors at its positions.
pub fn csv(iso: &Iso230, header: &str) -> String {
    let mut s = String::new();
    for line in header.lines() {
        let _ = writeln!(s, "// {line}");
    }
    let _ = writeln!(
        s,
        "// location errors (mm, rad), then per axis its component errors against its position (mm or deg)"
    );
    // the axes' location errors and the tool's zero point (ISG's P0X..); the tool's
    // axis does not move the tool point, which is all VOLCOMP corrects
    let located: Vec<_> = iso.location.iter().filter(|l| l.axis.is_some() || l.name.starts_with("P0")).collect();
    let names: Vec<String> = located.iter().map(|l| l.name.trim_start_matches('E').to_string()).collect();
    let _ = writeln!(s, "{}", names.join(" "));
    let _ = writeln!(s, "{}", located.iter().map(|l| number(l.value)).collect::<Vec<_>>().join(" "));
    for t in &iso.components {
        s.push_str("#\n");
        let cols: Vec<String> = (0..6).map(|k| t.name(k)).collect();
        let _ = writeln!(s, "{} {}", t.axis.letter, cols.join(" "));
        for (i, p) in t.positions.iter().enumerate() {
            let vals: Vec<String> = (0..6).map(|k| number(t.values[k][i])).collect();
            let _ = writeln!(s, "{} {}", number(*p), vals.join(" "));
        }
    }
    s
}

/// The `.lis` configuration naming the error file `csv_path`. Logical axis numbers
/// are the machine file's order (1 first): check them against the channel's.
pub fn lis(iso: &Iso230, csv_path: &str) -> String {
    let mut s = String::new();
    for (k, a) in iso.axes.iter().enumerate() {
        let _ = writeln!(s, "{} {}", a.letter, k + 1);
    }
    let chain: String = iso.axes.iter().map(|a| a.letter).collect();
    let _ = writeln!(
        s,
        "chain        {chain}\nworkpiece_axes 0\ninterpolation GRID\nfile[0]        {csv_path}\nfile_format[0] ISG_CSV"
    );
    s
}

/// The sign test as a target list (VOLCOMP has no program dialect of meta's): each
/// axis at both ends of its travel, the others at 0, the five points of the largest
/// predicted error first; per point the change of the measured tool position
/// (mm, frame x y z) when `#VOLCOMP ON` is switched on: minus the predicted error.
pub fn sign_test(iso: &Iso230, machine: &Machine, nominal: &[f64]) -> String {
    let chain = Chain::new(machine, nominal);
    let mut points: Vec<(Vec<f64>, [f64; 3])> = Vec::new();
    for (j, joint) in machine.joints.iter().enumerate() {
        for end in [joint.range.0, joint.range.1] {
            let mut q: Vec<f64> = machine.joints.iter().map(|jt| 0.0_f64.clamp(jt.range.0, jt.range.1)).collect();
            q[j] = end;
            let p = chain.pose(&q);
            let e = iso.tool_at(&q) - nalgebra::Vector3::new(p[0], p[1], p[2]);
            points.push((q, [-e[0], -e[1], -e[2]]));
        }
    }
    let size = |c: &[f64; 3]| c.iter().map(|v| v * v).sum::<f64>();
    points.sort_by(|a, b| size(&b.1).total_cmp(&size(&a.1)));
    let mut s = String::from("point");
    for j in &machine.joints {
        let unit = if j.kind == crate::machine::JointKind::Prismatic { "mm" } else { "deg" };
        let _ = write!(s, ",{}[{unit}]", j.name);
    }
    s.push_str(",change_x[mm],change_y[mm],change_z[mm]\n");
    for (k, (q, c)) in points.iter().take(5).enumerate() {
        let _ = write!(s, "S{}", k + 1);
        for v in q {
            let _ = write!(s, ",{v}");
        }
        let _ = writeln!(s, ",{:.6},{:.6},{:.6}", c[0], c[1], c[2]);
    }
    s
}
