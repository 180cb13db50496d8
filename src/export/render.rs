//! Each format rendered in memory from a fitted machine: its files' bytes, its units
//! and sign convention, and what of the machine's errors it leaves out. Nothing is
//! written here: every limit is checked before the first file is.

use super::grid::{self, AxisGrid, GridRequest};
use super::iso230::{self, Iso230};
use super::tables::{self, AxisTable, SignRow};
use super::{Fitted, Format, heidenhain, isg, linuxcnc, sinumerik, ur_calibration};
use crate::machine::Machine;
use crate::nc::Dialect;

/// A format's files (name relative to `--out`: "" for the main file of a one-file
/// format, a suffix after it for the others; names inside the folder otherwise).
pub struct Rendered {
    pub files: Vec<(String, Vec<u8>)>,
    pub units: String,
    pub sign_convention: String,
    pub left_out: Vec<String>,
}

/// Render `format` of `f`; the error says what to change.
/// `parquet`: iso230 as parquet (by `--out`'s extension), else CSV.
pub fn render(
    f: &Fitted,
    format: Format,
    req: &GridRequest,
    provenance: &str,
    parquet: bool,
) -> Result<Rendered, String> {
    let m = &f.machine;
    let header = format!("{provenance}\nmachine {}: {}", m.name, m.description);
    match format {
        Format::Urdf => urdf(f, &header),
        Format::UrCalibration => {
            let hash = &f.fit_blake3[..12];
            let text = ur_calibration::yaml(m, &f.identified, &header, hash)?;
            let mut r = one(text, "m and rad (URDF's rpy)", "the identified joint origins themselves, not corrections");
            r.left_out = ur_calibration::left_out(m, &f.identified)?;
            Ok(r)
        }
        Format::Iso230 => {
            let (iso, _) = errors(f, Format::Iso230, req, usize::MAX, grid::DEFAULT_POINTS)?;
            let bytes = super::iso230_file::bytes(&iso, &f.machine, parquet).map_err(|e| e.to_string())?;
            let mut r = one_bytes(bytes, ISO_UNITS, ISO_SIGN);
            r.left_out = cross_axis(&iso);
            Ok(r)
        }
        Format::Linuxcnc => linuxcnc_files(f, req, &header),
        Format::SinumerikLec => lec(f, req, &header),
        Format::SinumerikCec => cec(f, req, &header),
        Format::SinumerikCarr => {
            let (iso, _) = errors(f, format, req, usize::MAX, 2)?;
            let text = sinumerik::carr(&iso, 1, 'T', &header)?;
            let mut r = one(text, "mm (vectors unitless)", "the calibrated axis lines themselves, not corrections");
            r.left_out = vec!["the linear axes' errors (export sinumerik-lec and sinumerik-cec)".into()];
            Ok(r)
        }
        Format::Isg => isg_files(f, req, &header),
        Format::Heidenhain => heidenhain_files(f, req, &header),
    }
}

const ISO_UNITS: &str = "location and linear errors mm, angular errors rad; positions mm (linear) or deg (rotary)";
const ISO_SIGN: &str = "ISO 230-1: actual minus nominal, of the tool relative to the measurement frame";
const DEVIATION: &str = "the measured deviation: actual minus nominal position (ISO 230-2), in the axis' own sense";

fn one(text: String, units: &str, sign: &str) -> Rendered {
    one_bytes(text.into_bytes(), units, sign)
}

fn one_bytes(bytes: Vec<u8>, units: &str, sign: &str) -> Rendered {
    Rendered {
        files: vec![(String::new(), bytes)],
        units: units.into(),
        sign_convention: sign.into(),
        left_out: vec![],
    }
}

fn urdf(f: &Fitted, header: &str) -> Result<Rendered, String> {
    let m = &f.machine;
    let header = format!(
        "{header}\nThe identified kinematics of {}: every joint origin and axis as calibrated, the joint\noffsets folded into the origins (a joint reads what it read in the measurement). Units:\nm and rad (URDF's). Kinematics only: the links carry no visuals or inertias, and the limits are the\nmachine file's strokes with effort and velocity 0 (meta does not know the drives): copy\nthe origins into the maker's URDF, or chain this one under a robot description.\nThe link `measurement` is the frame the poses were measured in; the last link is the\nmeasured point.",
        m.name
    );
    let text = crate::machine::urdf_out::text(m, &f.identified, &header)?;
    Ok(one(
        text,
        "m and rad (URDF's)",
        "the identified model itself: the joint origins as they are, not corrections to add",
    ))
}

/// The ISO errors at the grids of the axes `format` carries (`linear_only`: the
/// linear ones), under `limit` points (`default` when no --points-max).
fn errors(
    f: &Fitted,
    format: Format,
    req: &GridRequest,
    limit: usize,
    default: usize,
) -> Result<(Iso230, Vec<AxisGrid>), String> {
    errors_of(f, format, req, limit, default, false)
}

fn errors_of(
    f: &Fitted,
    format: Format,
    req: &GridRequest,
    limit: usize,
    default: usize,
    linear_only: bool,
) -> Result<(Iso230, Vec<AxisGrid>), String> {
    let m = &f.machine;
    let axes = iso230::axes(m)?;
    let carried: Vec<usize> = axes.iter().filter(|a| a.linear || !linear_only).map(|a| a.joint).collect();
    let grids = grid::grids(&m.joints, &carried, req, format.name(), limit, default)?;
    let mut positions = vec![Vec::new(); m.joints.len()];
    for g in &grids {
        positions[g.joint] = g.positions.clone();
    }
    // the axes without a grid: their location errors still count, their tables are
    // those of the whole travel (for what is left out)
    for a in &axes {
        if positions[a.joint].is_empty() {
            positions[a.joint] = m.joints[a.joint].spaced(21);
        }
    }
    let iso = iso230::errors(m, &f.nominal, &f.identified, &positions)?;
    Ok((iso, grids))
}

fn cross_axis(iso: &Iso230) -> Vec<String> {
    if iso.cross_axis_mm > 1e-6 {
        vec![format!(
            "terms that follow two axes at once (up to {:.4} mm at the tool): no per-axis error carries them",
            iso.cross_axis_mm
        )]
    } else {
        vec![]
    }
}

/// The non-zero location errors of the linear (`Some(true)`), rotary (`Some(false)`)
/// or all axes, each with its name and value, for the list of what a format leaves out.
fn location_errors(iso: &Iso230, linear: Option<bool>) -> Vec<String> {
    let mut out = Vec::new();
    for a in iso.axes.iter().filter(|a| linear.is_none_or(|l| a.linear == l)) {
        for l in iso.location.iter().filter(|l| l.axis == Some(a.joint) && l.value.abs() > 1e-9) {
            out.push(format!("{} = {:+.6} {}", l.name, l.value, l.unit));
        }
    }
    out
}

fn linuxcnc_files(f: &Fitted, req: &GridRequest, header: &str) -> Result<Rendered, String> {
    let (iso, grids) = errors(f, Format::Linuxcnc, req, linuxcnc::MAX_POINTS, grid::DEFAULT_POINTS)?;
    let tables = tables::axis_tables(&iso, &grids);
    let mut files = Vec::new();
    let mut names = Vec::new();
    for t in &tables {
        let name = format!("{}.comp", t.name);
        files.push((name.clone(), linuxcnc::comp_file(t)?.into_bytes()));
        names.push(name);
    }
    files.push(("linuxcnc.ini".into(), linuxcnc::ini(&tables, &names, header).into_bytes()));
    files.push((
        "sign-test.ngc".into(),
        positioning_sign_test(&f.machine, Dialect::Linuxcnc, header, &tables, -1.0, false),
    ));
    let mut left_out = location_errors(&iso, None);
    left_out.insert(0, "every error but each joint's own positioning: squareness, straightness, angular and rotary-axis location errors".into());
    left_out.extend(cross_axis(&iso));
    Ok(Rendered {
        files,
        units: "joint units: mm, deg".into(),
        sign_convention: "type 0: the actual position when commanded to nominal (LinuxCNC trims by nominal - actual)"
            .into(),
        left_out,
    })
}

/// `zero_ends`: the format writes 0 at the ends of a table short of the travel.
fn positioning_sign_test(
    m: &Machine,
    d: Dialect,
    header: &str,
    tables: &[AxisTable],
    sign: f64,
    zero_ends: bool,
) -> Vec<u8> {
    let rows: Vec<_> = tables
        .iter()
        .map(|t| SignRow {
            what: format!("positioning of {}", t.name),
            joint: t.joint,
            positions: t.positions.clone(),
            values: tables::ends_zeroed(&t.positioning, t.covers_travel || !zero_ends),
            sign,
        })
        .collect();
    tables::sign_test(m, d, "SIGNTEST", header, &rows).into_bytes()
}

fn lec(f: &Fitted, req: &GridRequest, header: &str) -> Result<Rendered, String> {
    let (iso, grids) = errors(f, Format::SinumerikLec, req, sinumerik::LEC_MAX_POINTS, sinumerik::LEC_DEFAULT_POINTS)?;
    let tables = tables::axis_tables(&iso, &grids);
    let text = sinumerik::lec(&tables, header);
    let mut left_out = location_errors(&iso, None);
    left_out.insert(
        0,
        "every error but each axis' own positioning (export sinumerik-cec for the linear axes' cross errors)".into(),
    );
    left_out.extend(cross_axis(&iso));
    Ok(Rendered {
        files: vec![
            (String::new(), text.into_bytes()),
            (
                "sign-test.mpf".into(),
                positioning_sign_test(&f.machine, Dialect::Sinumerik, header, &tables, -1.0, true),
            ),
        ],
        units: "mm (linear axes), deg (rotary axes)".into(),
        sign_convention: DEVIATION.into(),
        left_out,
    })
}

fn cec(f: &Fitted, req: &GridRequest, header: &str) -> Result<Rendered, String> {
    let (iso, grids) = errors_of(f, Format::SinumerikCec, req, usize::MAX, sinumerik::CEC_DEFAULT_POINTS, true)?;
    let tables = tables::axis_tables(&iso, &grids);
    let cec = sinumerik::cec_tables(&iso, &tables);
    if cec.is_empty() {
        return Err("cross compensation needs two linear axes".into());
    }
    if cec.len() > sinumerik::CEC_MAX_TABLES {
        return Err(format!("{} tables; a SINUMERIK takes 8 (828D): choose one input axis with --axis", cec.len()));
    }
    let text = sinumerik::cec(&cec, header);
    let rows: Vec<_> = cec
        .iter()
        .map(|c| SignRow {
            what: format!("{} error of {}'s motion", c.output.name, c.input.name),
            joint: c.input.joint,
            positions: c.input.positions.clone(),
            values: tables::ends_zeroed(&c.values, c.input.covers_travel),
            sign: -1.0,
        })
        .collect();
    let sign = tables::sign_test(&f.machine, Dialect::Sinumerik, "SIGNTEST", header, &rows).into_bytes();
    let mut left_out = vec!["each axis' own positioning (export sinumerik-lec)".to_string()];
    left_out.extend(location_errors(&iso, Some(false)));
    left_out.push("the angular errors' Abbe terms away from the tool point at home".into());
    left_out.extend(cross_axis(&iso));
    Ok(Rendered {
        files: vec![(String::new(), text.into_bytes()), ("sign-test.mpf".into(), sign)],
        units: "mm".into(),
        sign_convention: "NOT PUBLIC for CEC: written as LEC's (the output axis' deviation, actual - nominal); check with the sign test".into(),
        left_out,
    })
}

fn isg_files(f: &Fitted, req: &GridRequest, header: &str) -> Result<Rendered, String> {
    let (iso, _) = errors(f, Format::Isg, req, 100_000, grid::DEFAULT_POINTS)?;
    let csv = isg::csv(&iso, header);
    let lis = isg::lis(&iso, "errors.csv");
    let sign = isg::sign_test(&iso, &f.machine, &f.nominal);
    let mut left_out = vec!["the tool's orientation (VOLCOMP compensates position only)".to_string()];
    left_out.extend(cross_axis(&iso));
    Ok(Rendered {
        files: vec![
            ("errors.csv".into(), csv.into_bytes()),
            ("volcomp.lis".into(), lis.into_bytes()),
            ("sign-test.csv".into(), sign.into_bytes()),
        ],
        units: ISO_UNITS.into(),
        sign_convention: ISO_SIGN.into(),
        left_out,
    })
}

fn heidenhain_files(f: &Fitted, req: &GridRequest, header: &str) -> Result<Rendered, String> {
    let (iso, grids) = errors_of(f, Format::Heidenhain, req, heidenhain::MAX_POINTS, grid::DEFAULT_POINTS, true)?;
    let tables = tables::axis_tables(&iso, &grids);
    let mut files = Vec::new();
    let mut cma = Vec::new();
    let mut rows = Vec::new();
    for t in &tables {
        let columns: Vec<(String, Vec<f64>)> =
            iso.axes.iter().filter(|o| o.linear).map(|o| (o.name.clone(), tables::along(&iso, t, o.joint))).collect();
        let name = format!("{}.COM", t.name);
        files.push((name.clone(), heidenhain::com(&name, t, &columns).into_bytes()));
        for (c, v) in &columns {
            rows.push(SignRow {
                what: format!("{c} column of {name}"),
                joint: t.joint,
                positions: t.positions.clone(),
                values: v.clone(),
                sign: -1.0,
            });
        }
        cma.push((t.name.clone(), name));
    }
    files.push(("COMP.CMA".into(), heidenhain::cma("COMP.CMA", &cma).into_bytes()));
    files.push((
        "SIGNTEST.H".into(),
        tables::sign_test(&f.machine, Dialect::Heidenhain, "SIGNTEST", header, &rows).into_bytes(),
    ));
    let mut left_out = vec!["the rotary axes' errors (Heidenhain's KinematicsComp is not written)".to_string()];
    left_out.extend(location_errors(&iso, Some(false)));
    left_out.extend(cross_axis(&iso));
    Ok(Rendered {
        files,
        units: "mm".into(),
        sign_convention: "the deviation (actual - nominal); whether a TNC takes the error or the correction is NOT PUBLIC: check with the sign test".into(),
        left_out,
    })
}
