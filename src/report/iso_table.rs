//! The report's table of the machine's ISO 230-1 errors (the numbers `meta export`
//! writes for the controllers): each location error, and per axis its largest
//! component error over the travel. A robot, whose joints are not along the frame's
//! axes, has no such names: the section says so in one line.

use super::data::Dataset;
use super::page::Block;
use crate::export::iso230;

/// Points per axis the component errors are evaluated at.
const POINTS: usize = 21;

/// The identified parameter vector and the nominal it is compared with.
fn vectors(d: &Dataset) -> (Vec<f64>, Vec<f64>) {
    let m = &d.machine;
    let mut p = m.nominal();
    for r in &d.params {
        if let Some(i) = m.param_index(&r.name) {
            p[i] = r.identified;
        }
    }
    let frame_fit = d.frame.construction == crate::dataset::frame_json::Construction::Fit;
    let nominal = crate::dataset::fitted::nominal_for(m, &p, frame_fit);
    (nominal, p)
}

/// A value in µm or µrad.
fn micro(v: f64, unit: &str) -> String {
    match unit {
        "mm" => format!("{:+.2} µm", v * 1e3),
        "rad" => format!("{:+.2} µrad", v * 1e6),
        _ => format!("{v:+.3e}"),
    }
}

pub fn section(d: &Dataset, b: &mut Vec<Block>) {
    let m = &d.machine;
    b.push(Block::Heading(2, "Errors in ISO 230-1 terms".into()));
    let positions: Vec<Vec<f64>> = m.joints.iter().map(|j| j.spaced(POINTS)).collect();
    let (nominal, p) = vectors(d);
    let iso = match iso230::errors(m, &nominal, &p, &positions) {
        Ok(iso) => iso,
        Err(why) => {
            b.push(Block::Para(format!("No ISO 230-1 names: {why}.")));
            return;
        }
    };
    b.push(Block::Para(
        "The identified machine against nominal, through the axis lines (docs/controllers/iso230.md): the location errors, and each axis' largest component error over its travel. `meta export --format iso230` writes them all; the controller formats carry them."
            .into(),
    ));
    let mut rows: Vec<Vec<String>> = iso
        .location
        .iter()
        .map(|l| {
            let (axis, kind) = match l.axis {
                Some(j) => (m.joints[j].name.clone(), "location"),
                None => ("tool".to_string(), "the tool at home"),
            };
            vec![l.name.clone(), axis, kind.into(), micro(l.value, l.unit)]
        })
        .collect();
    for t in &iso.components {
        let (k, i, v) = (0..6)
            .flat_map(|k| t.values[k].iter().enumerate().map(move |(i, v)| (k, i, *v)))
            .fold((0, 0, 0.0_f64), |best, c| if c.2.abs() > best.2.abs() { c } else { best });
        if v.abs() > 1e-9 {
            let unit = if k < 3 { "mm" } else { "rad" };
            rows.push(vec![
                t.name(k),
                t.axis.name.clone(),
                format!("largest component, at {} = {:.1}", t.axis.name, t.positions[i]),
                micro(v, unit),
            ]);
        }
    }
    b.push(Block::Table(["error", "axis", "kind", "value"].map(String::from).to_vec(), rows));
    if iso.cross_axis_mm > 1e-6 {
        b.push(Block::Para(format!(
            "Terms that follow two axes at once move the tool by up to {:.4} mm: no per-axis error carries them.",
            iso.cross_axis_mm
        )));
    }
}
