//! The report's sections of the standards' accuracy figures, in their names: ISO 9283
//! (pose accuracy AP and repeatability RP at the cube poses P1-P5, AP before and after
//! the calibration) and ISO 230-2 (A, E, R, M and B of each linear axis), where the
//! session has their test poses (docs/uncertainty.md, "Standards").

use super::data::Dataset;
use super::num;
use super::page::Block;
use crate::dataset::iso_json::Iso230Figures;

/// The first page's line of each standard the session was tested to.
pub fn summary(d: &Dataset) -> Vec<String> {
    let mut lines = Vec::new();
    if let Some(s) = &d.fit.iso9283 {
        lines.push(format!(
            "ISO 9283: pose accuracy AP {} mm before calibration, {} mm after (the largest over {} poses); pose repeatability RP {} mm.",
            num(s.ap_before_mm, 4),
            num(s.ap_after_mm, 4),
            s.poses.len(),
            num(s.rp_mm, 4)
        ));
    }
    for a in &d.fit.iso230_2 {
        lines.push(format!(
            "ISO 230-2, axis {}: A {} mm, E {} mm, R {} mm, M {} mm, B {} mm (after calibration; {} targets, {} runs each way).",
            a.axis,
            num(a.after.a, 4),
            num(a.after.e, 4),
            num(a.after.r, 4),
            num(a.after.m, 4),
            num(a.after.b, 4),
            a.targets,
            a.runs
        ));
    }
    lines
}

pub fn section(d: &Dataset, b: &mut Vec<Block>) {
    if let Some(s) = &d.fit.iso9283 {
        b.push(Block::Heading(2, "ISO 9283: pose accuracy and repeatability".into()));
        b.push(Block::Para(
            "AP: the distance from the commanded position to the barycentre of the positions attained over the cycles, the command read by the nominal model (before) and by the calibrated one (after). RP = l̄ + 3 S_l: the radius of the sphere about the barycentre that holds the attained positions (the measurement's own noise included).".into(),
        ));
        let rows = s
            .poses
            .iter()
            .map(|p| {
                vec![
                    p.pose.clone(),
                    p.cycles.to_string(),
                    num(p.ap_before_mm, 4),
                    num(p.ap_after_mm, 4),
                    p.ap_xyz_after_mm.map(|v| num(v, 4)).join(" / "),
                    num(p.rp_mm, 4),
                ]
            })
            .collect();
        let head = ["pose", "cycles", "AP before (mm)", "AP after (mm)", "AP_x / AP_y / AP_z after (mm)", "RP (mm)"];
        b.push(Block::Table(head.map(String::from).to_vec(), rows));
        let angular: Vec<Vec<String>> = s
            .poses
            .iter()
            .filter_map(|p| {
                let o = p.orientation?;
                let urad = |v: [f64; 3]| v.map(|x| num(x * 1e6, 3)).join(" / ");
                Some(vec![p.pose.clone(), urad(o.ap_before_rad), urad(o.ap_after_rad), urad(o.rp_rad)])
            })
            .collect();
        if !angular.is_empty() {
            b.push(Block::Para("Orientation (µrad): AP_a / AP_b / AP_c, the mean angular deviation (for a tool axis, its direction's deviation in the base axes x / y / z; for a 6-DoF probe, the rotation's in the tool frame); RP = 3 S per angle.".into()));
            let head = ["pose", "AP_a / AP_b / AP_c before", "AP_a / AP_b / AP_c after", "RP_a / RP_b / RP_c"];
            b.push(Block::Table(head.map(String::from).to_vec(), angular));
        }
    }
    if d.fit.iso230_2.is_empty() {
        return;
    }
    b.push(Block::Heading(2, "ISO 230-2: positioning of the linear axes".into()));
    b.push(Block::Para(
        "The deviation at a target is the attained position less the target along the axis, the target read by the nominal model (before) and by the calibrated one (after). A kinematic model moves these figures little: a linear axis' positioning error is the controller's pitch compensation, not a link's placement.".into(),
    ));
    type Figure = (&'static str, fn(&Iso230Figures) -> f64);
    let figures: [Figure; 12] = [
        ("A (bidirectional accuracy)", |f| f.a),
        ("A↑", |f| f.a_up),
        ("A↓", |f| f.a_down),
        ("E (systematic positioning error)", |f| f.e),
        ("E↑", |f| f.e_up),
        ("E↓", |f| f.e_down),
        ("R (bidirectional repeatability)", |f| f.r),
        ("R↑", |f| f.r_up),
        ("R↓", |f| f.r_down),
        ("M (mean bidirectional positioning error)", |f| f.m),
        ("B (reversal value)", |f| f.b),
        ("B̄ (mean reversal value)", |f| f.b_mean),
    ];
    for a in &d.fit.iso230_2 {
        let rows = figures
            .iter()
            .map(|(name, get)| vec![name.to_string(), num(get(&a.before), 4), num(get(&a.after), 4)])
            .collect();
        let head = [
            format!("axis {} ({} targets, {} runs)", a.axis, a.targets, a.runs),
            format!("before ({})", a.unit),
            format!("after ({})", a.unit),
        ];
        b.push(Block::Table(head.to_vec(), rows));
    }
}
