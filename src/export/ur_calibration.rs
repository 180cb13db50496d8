//! The ROS `ur_calibration` kinematics YAML of a Universal Robots arm: the six joints'
//! origins (`shoulder`, `upper_arm`, `forearm`, `wrist_1`, `wrist_2`, `wrist_3`, each
//! `x y z roll pitch yaw` in m and rad) that `ur_description` puts into its URDF.
//!
//! The split follows ur_calibration (src/calibration.cpp): each D-H link
//! `Rz(theta + q) Tz(d) Tx(a) Rx(alpha)` is the joint's part `Tz(d) Rz(theta)` and a
//! passive part `Tx(a) Rx(alpha)`; joint 1's origin is its own part, joint i's the
//! passive part of i-1 then its own. The angles are URDF's rpy (R = Rz(yaw) Ry(pitch)
//! Rx(roll)), which ur_description reads; ur_calibration's own extractor writes
//! Eigen's XYZ angles, equal where one angle is non-zero.
//!
//! The `hash` ties a YAML to the controller's calibration (`std::hash` of its D-H
//! text): it cannot be reproduced, so meta writes its own and the driver will log that
//! the calibration does not match the robot's, and run on. The YAML corrects the ROS
//! model only (TF, planning), never the controller.

use crate::machine::urdf_out::rpy;
use crate::machine::{LinkKind, Machine};
use nalgebra::{Matrix4, Rotation3, Vector3};
use std::fmt::Write;

const NAMES: [&str; 6] = ["shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3"];

/// The D-H values (theta without q, d, a, alpha; mm and deg) of the six joint links.
fn dh_links(machine: &Machine, params: &[f64]) -> Result<Vec<[f64; 4]>, String> {
    let mut out = Vec::new();
    for link in &machine.links {
        match &link.kind {
            LinkKind::Dh { theta, d, a, alpha } => {
                let j = out.len();
                let own = theta.joints.len() == 1 && theta.joints[0] == (j, 1.0) && theta.smooth.is_empty();
                let still = [d, a, alpha].iter().all(|f| f.joints.is_empty() && f.smooth.is_empty());
                if !(own && still) {
                    return Err(format!(
                        "not a Universal Robots arm: link {}: a UR joint link is `theta = \"theta + q\"` with d, a and \
                         alpha constant",
                        link.name
                    ));
                }
                out.push([
                    theta.static_value(params),
                    d.static_value(params),
                    a.static_value(params),
                    alpha.static_value(params),
                ]);
            }
            LinkKind::Frame { .. } if out.is_empty() || out.len() == 6 => {}
            _ => {
                return Err(format!(
                    "not a Universal Robots arm: link {}: a UR arm is six D-H links (a base and a tool frame around them)",
                    link.name
                ));
            }
        }
    }
    if out.len() != 6 || machine.joints.len() != 6 {
        return Err(format!(
            "not a Universal Robots arm: a UR arm has six revolute D-H joints; machine {} has {}",
            machine.name,
            out.len()
        ));
    }
    Ok(out)
}

fn rz(deg: f64) -> Matrix4<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), deg.to_radians()).to_homogeneous()
}

fn rx(deg: f64) -> Matrix4<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), deg.to_radians()).to_homogeneous()
}

/// The six joint origins (lengths in mm).
pub fn origins(machine: &Machine, params: &[f64]) -> Result<Vec<Matrix4<f64>>, String> {
    let dh = dh_links(machine, params)?;
    let own = |l: &[f64; 4]| Matrix4::new_translation(&Vector3::new(0.0, 0.0, l[1])) * rz(l[0]);
    let passive = |l: &[f64; 4]| Matrix4::new_translation(&Vector3::new(l[2], 0.0, 0.0)) * rx(l[3]);
    Ok((0..6).map(|i| if i == 0 { own(&dh[0]) } else { passive(&dh[i - 1]) * own(&dh[i]) }).collect())
}

/// The YAML text, `header` as comments first.
pub fn yaml(machine: &Machine, params: &[f64], header: &str, hash: &str) -> Result<String, String> {
    let origins = origins(machine, params)?;
    let mut s = String::new();
    for line in header.lines() {
        let _ = writeln!(s, "# {line}");
    }
    let _ = writeln!(
        s,
        "# The hash below is meta's: the controller's (std::hash of its D-H text) cannot be reproduced, so the\n\
         # driver will log that the calibration does not match the robot's and run on. This file corrects the ROS\n\
         # model (TF, planning) only, never the controller. The tool point is not part of it: set it as the TCP."
    );
    s.push_str("kinematics:\n");
    for (name, o) in NAMES.iter().zip(&origins) {
        let r = rpy(&o.fixed_view::<3, 3>(0, 0).into_owned());
        // + 0.0: a negative zero is written 0
        let (o, r) = (o.map(|v| v + 0.0), r.map(|v| v + 0.0));
        let _ = writeln!(
            s,
            "  {name}:\n    x: {}\n    y: {}\n    z: {}\n    roll: {}\n    pitch: {}\n    yaw: {}",
            o[(0, 3)] / 1000.0,
            o[(1, 3)] / 1000.0,
            o[(2, 3)] / 1000.0,
            r[0],
            r[1],
            r[2]
        );
    }
    let _ = writeln!(s, "  hash: calib_meta_{hash}");
    Ok(s)
}

/// What the YAML does not hold, with its values: the base frame, the flange's passive
/// part and the tool.
pub fn left_out(machine: &Machine, params: &[f64]) -> Result<Vec<String>, String> {
    let dh = dh_links(machine, params)?;
    let mut out = Vec::new();
    let frame_at = |k: &LinkKind| -> Option<[f64; 6]> {
        match k {
            LinkKind::Frame { x, y, z, rx, ry, rz } => Some([x, y, z, rx, ry, rz].map(|f| f.static_value(params))),
            _ => None,
        }
    };
    if let Some(b) = machine.links.first().and_then(|l| frame_at(&l.kind)) {
        out.push(format!(
            "the base frame (measurement -> robot base): {:.3} {:.3} {:.3} mm, {:.4} {:.4} {:.4} deg: the robot's \
             placement, not in the robot description",
            b[0], b[1], b[2], b[3], b[4], b[5]
        ));
    }
    let [_, _, a6, alpha6] = dh[5];
    if a6 != 0.0 || alpha6 != 0.0 {
        out.push(format!(
            "the flange's passive part a6 = {a6:.4} mm, alpha6 = {alpha6:.5} deg: ur_description's flange is fixed"
        ));
    }
    if machine.links.len() > 1
        && let Some(t) = machine.links.last().and_then(|l| frame_at(&l.kind))
    {
        out.push(format!("the tool: {:.3} {:.3} {:.3} mm from the flange: set it as the TCP", t[0], t[1], t[2]));
    }
    Ok(out)
}
