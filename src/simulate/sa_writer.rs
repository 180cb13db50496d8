//! Writes a simulated session the way Spatial Analyzer and a CNC log write them, in
//! any of the dialects that ingest must read (docs/formats.md): separator, name format,
//! length unit, header or none, BOM, line ends, one file or several.

use super::{AxisRow, Role, Session};
use crate::dataset::Set;
use crate::machine::{JointKind, Machine};
use std::fmt::Write as _;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum Separator {
    /// A comma and two spaces, as SA writes it.
    Comma,
    Tab,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum NameFormat {
    /// `Collection, Group, Point`
    CollectionGroupPoint,
    /// `Group, Point`
    GroupPoint,
    /// `Point` (retracted tips as `017'`)
    Point,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum LengthUnit {
    Mm,
    M,
    Cm,
    In,
    Ft,
}

impl LengthUnit {
    pub fn mm(self) -> f64 {
        match self {
            LengthUnit::Mm => 1.0,
            LengthUnit::M => 1000.0,
            LengthUnit::Cm => 10.0,
            LengthUnit::In => 25.4,
            LengthUnit::Ft => 304.8,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            LengthUnit::Mm => "mm",
            LengthUnit::M => "m",
            LengthUnit::Cm => "cm",
            LengthUnit::In => "in",
            LengthUnit::Ft => "ft",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum LineEnding {
    Lf,
    Crlf,
    Cr,
}

impl LineEnding {
    fn as_str(self) -> &'static str {
        match self {
            LineEnding::Lf => "\n",
            LineEnding::Crlf => "\r\n",
            LineEnding::Cr => "\r",
        }
    }
}

/// How the session's files are written.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Dialect {
    pub separator: Separator,
    pub names: NameFormat,
    pub unit: LengthUnit,
    pub line_ending: LineEnding,
    pub bom: bool,
    /// Write the `//` comment header (AXES and format lines).
    pub header: bool,
    /// Frame points (O and the lines) in one file, poses in another.
    pub split: bool,
    /// Decimals of the coordinates, in mm (more are written for coarser units).
    pub decimals: usize,
    pub collection: String,
    /// Axis log units.
    pub axes_length: LengthUnit,
    pub axes_angle_rad: bool,
    /// Write the identify/verify set column.
    pub write_set: bool,
}

impl Default for Dialect {
    fn default() -> Self {
        Dialect {
            separator: Separator::Comma,
            names: NameFormat::CollectionGroupPoint,
            unit: LengthUnit::Mm,
            line_ending: LineEnding::Lf,
            bom: false,
            header: true,
            split: false,
            decimals: 6,
            collection: "Calib Session 1".into(),
            axes_length: LengthUnit::Mm,
            axes_angle_rad: false,
            write_set: true,
        }
    }
}

/// The files of a session: (file name, contents).
pub fn render(machine: &Machine, session: &Session, d: &Dialect) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    let is_frame = |r: Role| matches!(r, Role::Origin | Role::Line(_));
    if d.split {
        files.push(("frame.txt".to_string(), sa_file(session, d, &|r| is_frame(r))));
        files.push(("poses.txt".to_string(), sa_file(session, d, &|r| !is_frame(r))));
    } else {
        files.push(("points.txt".to_string(), sa_file(session, d, &|_| true)));
    }
    files.push(("axes.csv".to_string(), axes_file(machine, &session.axes, d)));
    files
}

fn sa_file(session: &Session, d: &Dialect, keep: &dyn Fn(Role) -> bool) -> Vec<u8> {
    let nl = d.line_ending.as_str();
    let sep = match d.separator {
        Separator::Comma => ",  ",
        Separator::Tab => "\t",
    };
    let mut s = String::new();
    if d.bom {
        s.push('\u{feff}');
    }
    if d.header {
        // SA pads the first line with two trailing spaces.
        let _ = write!(s, "// SpatialAnalyzer SA 2022.2.0624.7 ( x64 )  {nl}");
        let _ = write!(s, "// Points Relative to Coordinate Frame 'A::World'{nl}");
        let _ = write!(s, "// AXES = CARTESIAN: X,  Y,  Z ({}){nl}", d.unit.as_str());
        let cols = match d.names {
            NameFormat::CollectionGroupPoint => "Collection,  Group,  Point,  X,  Y,  Z",
            NameFormat::GroupPoint => "Group,  Point,  X,  Y,  Z",
            NameFormat::Point => "Point,  X,  Y,  Z",
        };
        let _ = write!(s, "// {cols}{nl}{nl}");
    }
    // keep the resolution in mm whatever the unit
    let decimals = d.decimals + (d.unit.mm().log10().ceil().max(0.0) as usize);
    for p in session.points.iter().filter(|p| keep(p.role)) {
        let names: Vec<String> = match d.names {
            NameFormat::CollectionGroupPoint => vec![d.collection.clone(), p.group.clone(), p.id.clone()],
            NameFormat::GroupPoint => vec![p.group.clone(), p.id.clone()],
            NameFormat::Point => {
                vec![if p.role == Role::Retracted { format!("{}'", p.id) } else { p.id.clone() }]
            }
        };
        let v = p.tracker / d.unit.mm();
        let nums = [v.x, v.y, v.z].map(|x| format!("{x:.decimals$}"));
        let _ = write!(s, "{}{sep}{}{nl}", names.join(sep), nums.join(sep));
    }
    s.into_bytes()
}

/// An axes.csv of `rows` as the default dialect writes it (mm, deg, a `set` column):
/// what `meta plan` writes as plan.csv.
pub fn axes_csv(machine: &Machine, rows: &[AxisRow]) -> Vec<u8> {
    axes_file(machine, rows, &Dialect::default())
}

fn axes_file(machine: &Machine, rows: &[AxisRow], d: &Dialect) -> Vec<u8> {
    let nl = d.line_ending.as_str();
    let order = machine.axis_column_order();
    let mut s = String::from("pose");
    for &j in &order {
        let jt = &machine.joints[j];
        let unit = match jt.kind {
            JointKind::Prismatic => d.axes_length.as_str(),
            JointKind::Revolute if d.axes_angle_rad => "rad",
            JointKind::Revolute => "deg",
        };
        let _ = write!(s, ",{}[{unit}]", jt.name);
    }
    let _ = write!(s, ",retract[{}]", d.axes_length.as_str());
    if d.write_set {
        s.push_str(",set");
    }
    s.push_str(nl);
    let exact = d.axes_length != LengthUnit::Mm || d.axes_angle_rad;
    for row in rows {
        s.push_str(&row.id);
        for &j in &order {
            let v = match machine.joints[j].kind {
                JointKind::Prismatic => row.q[j] / d.axes_length.mm(),
                JointKind::Revolute if d.axes_angle_rad => row.q[j].to_radians(),
                JointKind::Revolute => row.q[j],
            };
            // converted values keep every digit, so that ingest recovers the commanded value
            if exact {
                let _ = write!(s, ",{v:.12}");
            } else {
                let _ = write!(s, ",{v:.4}");
            }
        }
        match row.retract {
            Some(r) => {
                let _ = write!(s, ",{:.6}", r / d.axes_length.mm());
            }
            None => s.push(','),
        }
        if d.write_set {
            s.push(',');
            s.push_str(row.set.map_or("", Set::as_str));
        }
        s.push_str(nl);
    }
    s.into_bytes()
}
