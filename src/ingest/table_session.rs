//! A session given as one table of poses: joint values and the measured TCP per row,
//! in any CSV layout, described by the `[table]` section of the session's
//! `dataset.toml`. Read with polars (every cell as text, so that a bad cell is a
//! reject naming its line and column, not a failed file); decimal comma, any
//! one-byte separator, UTF-8 or Windows-1252, CRLF and missing cells are handled.
//!
//! Such a session has no O / LX / LY points: the positions stay in the tracker's
//! frame, and the base frame is identified with the model (`frame = "fit"`).

use super::frame::BaseFrame;
use super::session::{Ingested, PoseRow, Reject, Set};
use crate::dataset::frame_json::Construction;
use crate::machine::{JointKind, Machine};
use polars::prelude::*;
use rand::seq::SliceRandom;
use std::collections::BTreeMap;
use std::sync::Arc;

#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// The CSV file, inside the session folder.
    pub file: String,
    #[serde(default = "comma")]
    pub separator: String,
    #[serde(default)]
    pub decimal_comma: bool,
    /// "utf-8" (default) or "windows-1252".
    #[serde(default = "utf8")]
    pub encoding: String,
    /// Column of the pose id (default: the line number).
    pub pose: Option<String>,
    /// Optional column: identify / verify. Else a seeded split by `verify_fraction`.
    pub set: Option<String>,
    pub verify_fraction: Option<f64>,
    /// Seed of that split (default 0).
    pub seed: Option<u64>,
    /// Machine joint name = column.
    pub joints: BTreeMap<String, String>,
    #[serde(default)]
    pub units: TableUnits,
    pub measured: Measured,
}

fn comma() -> String {
    ",".into()
}

fn utf8() -> String {
    "utf-8".into()
}

#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TableUnits {
    /// Unit of revolute joints: "deg" or "rad" (prismatic joints: `position`).
    #[serde(default = "deg")]
    pub joints: String,
    #[serde(default = "mm")]
    pub position: String,
    #[serde(default = "deg")]
    pub orientation: String,
}

impl Default for TableUnits {
    fn default() -> Self {
        TableUnits { joints: deg(), position: mm(), orientation: deg() }
    }
}

fn deg() -> String {
    "deg".into()
}

fn mm() -> String {
    "mm".into()
}

#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Measured {
    pub position: [String; 3],
    pub position_std: Option<[String; 3]>,
    /// Three angles (four columns x y z w for a quaternion).
    pub orientation: Option<Vec<String>>,
    /// "XYZ" (upper case: intrinsic), "xyz" (lower case: extrinsic), any order of
    /// the three axes; or "quaternion-xyzw", "rotvec".
    pub orientation_convention: Option<String>,
    /// Whether the fit uses the measured orientation (6-DoF residuals; default true).
    /// False keeps it out of the fit, for a probe whose orientation is not trusted.
    pub fit_orientation: Option<bool>,
}

/// The largest coordinate a measured position may have (mm): 10 km, far beyond any
/// tracker's range, far below a corrupt cell's `1e29`.
pub const MAX_COORDINATE_MM: f64 = 1e7;

/// Read the table session `spec` from `bytes` (the file's content, named `name`).
pub fn ingest(bytes: &[u8], name: &str, spec: &TableSpec, machine: &Machine) -> Result<Ingested, String> {
    let df = read_cells(bytes, name, spec)?;
    let cols = Columns::of(&df, name, spec, machine)?;
    let source: Arc<str> = Arc::from(name);
    let mut poses = Vec::new();
    let mut rejects = Vec::new();
    for r in 0..df.height() {
        let line = r + 2;
        let id = cols.ids.as_ref().and_then(|c| c[r].clone()).unwrap_or_else(|| format!("{line:05}"));
        let bad = |what: String| Reject { source: name.to_string(), line: Some(line), name: id.clone(), reason: what };
        let row = match cols.row(r, spec, machine) {
            Ok(row) => row,
            Err(e) => {
                rejects.push(bad(e));
                continue;
            }
        };
        let set = match &cols.sets {
            Some(c) => match c[r].as_deref().map(str::trim) {
                Some("identify") => Set::Identify,
                Some("verify") => Set::Verify,
                other => {
                    rejects.push(bad(format!("set `{}` is neither identify nor verify", other.unwrap_or(""))));
                    continue;
                }
            },
            None => Set::Identify,
        };
        poses.push(PoseRow {
            pose: id.as_str().into(),
            source: source.clone(),
            line,
            set,
            q: row.q,
            xyz: row.xyz,
            ijk: row.ijk,
            retract_measured: f64::NAN,
            retract_commanded: None,
            env: None,
            std: row.std,
            rot: row.rot,
        });
    }
    if cols.sets.is_none() {
        split(&mut poses, spec)?;
    }
    let mut seen = std::collections::HashSet::new();
    for p in &poses {
        if !seen.insert(p.pose.clone()) {
            return Err(format!("{name}, line {}: pose id `{}` is used twice; ids must be unique", p.line, p.pose));
        }
    }
    if poses.is_empty() {
        return Err(format!("{name}: no usable pose ({} rows rejected)", rejects.len()));
    }
    Ok(Ingested {
        poses,
        points: Vec::new(),
        rejects,
        frame: BaseFrame {
            construction: Construction::Fit,
            origin: [0.0; 3],
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            squareness_deg: f64::NAN,
            lines: Vec::new(),
        },
        unit: "mm".into(),
        warnings: Vec::new(),
        retractions: Vec::new(),
    })
}

/// A seeded identify / verify split of a table without a set column, the same for
/// the same file and seed.
fn split(poses: &mut [PoseRow], spec: &TableSpec) -> Result<(), String> {
    let share = spec.verify_fraction.unwrap_or(1.0 / 3.0);
    if !(0.0..1.0).contains(&share) {
        return Err(format!("[table] verify_fraction = {share} must be in [0, 1)"));
    }
    let mut order: Vec<usize> = (0..poses.len()).collect();
    order.shuffle(&mut crate::rng::stream(spec.seed.unwrap_or(0), 0));
    let n = (share * poses.len() as f64).round() as usize;
    for &i in &order[..n] {
        poses[i].set = Set::Verify;
    }
    Ok(())
}

/// Every cell of the table as text: the numbers are parsed cell by cell, so that a
/// bad cell is a reject naming its line and column.
fn read_cells(bytes: &[u8], name: &str, spec: &TableSpec) -> Result<DataFrame, String> {
    let text = decode(bytes, &spec.encoding, name)?;
    let sep = match spec.separator.as_bytes() {
        [b] => *b,
        _ if spec.separator == "\\t" => b'\t',
        _ => return Err(format!("{name}: separator `{}` must be one character, e.g. \";\"", spec.separator)),
    };
    if spec.decimal_comma && sep == b',' {
        return Err(format!("{name}: a decimal comma needs another separator (separator = \";\")"));
    }
    CsvReadOptions::default()
        .with_has_header(true)
        .with_infer_schema_length(Some(0))
        .with_parse_options(CsvParseOptions::default().with_separator(sep).with_truncate_ragged_lines(true))
        .into_reader_with_file_handle(std::io::Cursor::new(text.as_bytes()))
        .finish()
        .map_err(|e| format!("{name}: not a readable CSV with separator `{}`: {e}", spec.separator))
}

/// A column's cells as text (None where empty).
type Cells = Vec<Option<String>>;

/// The columns `[table]` names, as text, with the units they are in.
struct Columns {
    joints: Vec<Cells>,
    position: Vec<Cells>,
    std: Option<Vec<Cells>>,
    /// The convention, the factor to radians, the columns.
    orientation: Option<(Convention, f64, Vec<Cells>)>,
    ids: Option<Cells>,
    sets: Option<Cells>,
    /// Factors to deg (joint angles) and to mm (lengths).
    angle: f64,
    length: f64,
}

/// One row's values, in deg, mm and rad.
struct Row {
    q: Vec<f64>,
    xyz: [f64; 3],
    std: Option<[f64; 3]>,
    ijk: [f64; 3],
    rot: Option<[f64; 3]>,
}

impl Columns {
    fn of(df: &DataFrame, name: &str, spec: &TableSpec, machine: &Machine) -> Result<Columns, String> {
        let col = |c: &str, what: &str| -> Result<Cells, String> {
            let s = df.column(c).map_err(|_| {
                let have: Vec<&str> = df.get_column_names().into_iter().map(|n| n.as_str()).collect();
                format!("{name}: no column `{c}` ({what}); the header has {}", have.join(", "))
            })?;
            let s = s.str().map_err(|_| format!("{name}: column `{c}` is not text"))?;
            Ok(s.iter().map(|v| v.map(str::to_string)).collect())
        };
        let mut joints = Vec::new();
        for j in &machine.joints {
            let c = spec.joints.get(&j.name).ok_or_else(|| {
                format!(
                    "[table.joints] names no column for joint {} of machine {}: add {} = \"<column>\"",
                    j.name, machine.name, j.name
                )
            })?;
            joints.push(col(c, &format!("joint {}", j.name))?);
        }
        if let Some(extra) = spec.joints.keys().find(|k| machine.joint_index(k).is_none()) {
            let names: Vec<&str> = machine.joints.iter().map(|j| j.name.as_str()).collect();
            return Err(format!(
                "[table.joints]: machine {} has no joint `{extra}` (it has {})",
                machine.name,
                names.join(", ")
            ));
        }
        let angle = match spec.units.joints.as_str() {
            "deg" => 1.0,
            "rad" => 180.0 / std::f64::consts::PI,
            u => return Err(format!("[table.units] joints = \"{u}\" is unknown: use \"deg\" or \"rad\"")),
        };
        let length = crate::units::length(&spec.units.position)
            .ok_or_else(|| {
                format!("[table.units] position = \"{}\" is unknown: use mm, m, cm, um or in", spec.units.position)
            })?
            .mm;
        let position = spec.measured.position.iter().map(|c| col(c, "measured position")).collect::<Result<_, _>>()?;
        let std = match &spec.measured.position_std {
            Some(cs) => Some(cs.iter().map(|c| col(c, "position std")).collect::<Result<_, _>>()?),
            None => None,
        };
        let orientation = match &spec.measured.orientation {
            Some(cs) => {
                let (conv, unit) = orientation_of(spec, cs.len())?;
                Some((conv, unit, cs.iter().map(|c| col(c, "measured orientation")).collect::<Result<_, _>>()?))
            }
            None => None,
        };
        let ids = spec.pose.as_deref().map(|c| col(c, "pose id")).transpose()?;
        let sets = spec.set.as_deref().map(|c| col(c, "set")).transpose()?;
        Ok(Columns { joints, position, std, orientation, ids, sets, angle, length })
    }

    /// Row `r`'s values, or why the row cannot be used (the first bad cell).
    fn row(&self, r: usize, spec: &TableSpec, machine: &Machine) -> Result<Row, String> {
        let number = |v: &Option<String>| number(v, spec.decimal_comma);
        let mut q = Vec::with_capacity(machine.joints.len());
        for (j, c) in machine.joints.iter().zip(&self.joints) {
            let v = number(&c[r]).map_err(|e| format!("joint {} ({}) {e}", j.name, spec.joints[&j.name]))?;
            let value = if j.kind == JointKind::Revolute { v * self.angle } else { v * self.length };
            let (lo, hi) = j.range;
            // in range (which a value that overflowed in the unit is not either)
            if !(value >= lo - 1e-9 && value <= hi + 1e-9) {
                return Err(format!(
                    "joint {} ({}) = {} {} is outside the axis range {lo}..{hi}",
                    j.name,
                    spec.joints[&j.name],
                    value,
                    j.kind.unit().as_str()
                ));
            }
            q.push(value);
        }
        let mut xyz = [0.0; 3];
        for (k, value) in xyz.iter_mut().enumerate() {
            let column = &spec.measured.position[k];
            let v = number(&self.position[k][r]).map_err(|e| format!("position ({column}) {e}"))?;
            // a tracker measures within metres, not kilometres: a value beyond is a
            // corrupt cell (a typo of the decimal mark, 1e29), not a point
            if !((v * self.length).abs() <= MAX_COORDINATE_MM) {
                return Err(format!(
                    "position ({column}) = {v} is {} mm from the tracker, beyond any measurement ({} km): a corrupt cell",
                    v * self.length,
                    MAX_COORDINATE_MM / 1e6
                ));
            }
            *value = v * self.length;
        }
        let mut std = None;
        if let Some(s) = &self.std {
            let mut v3 = [0.0; 3];
            for k in 0..3 {
                let v = number(&s[k][r])
                    .and_then(|v| if v >= 0.0 { Ok(v) } else { Err(format!("{v} is negative")) })
                    .map_err(|e| format!("position std {e}"))?;
                v3[k] = v * self.length;
            }
            std = Some(v3);
        }
        // the tool axis: the z axis of the measured orientation, where there is one
        // (else zero: nothing measured, `Observation::measures_axis`); and the
        // orientation itself as a rotation vector, where it is fitted
        let (mut ijk, mut rot) = ([0.0, 0.0, 0.0], None);
        if let Some((conv, unit, cols)) = &self.orientation {
            let mut a = [0.0; 4];
            for (k, c) in cols.iter().enumerate() {
                a[k] = number(&c[r]).map_err(|e| format!("orientation {e}"))?;
            }
            let m = conv.rotation(a, *unit);
            // a zero quaternion (or an angle that overflowed) is no rotation
            if !(m.iter().all(|v| v.is_finite()) && (m.determinant() - 1.0).abs() < 1e-6) {
                return Err(format!("orientation {a:?} is not a rotation (a zero quaternion?)"));
            }
            ijk = [m[(0, 2)], m[(1, 2)], m[(2, 2)]];
            if spec.measured.fit_orientation.unwrap_or(true) {
                let v = crate::kinematics::so3::log(&m);
                rot = Some([v[0], v[1], v[2]]);
            }
        }
        Ok(Row { q, xyz, std, ijk, rot })
    }
}

/// The orientation's convention and its factor to radians, for `columns` columns.
fn orientation_of(spec: &TableSpec, columns: usize) -> Result<(Convention, f64), String> {
    let conv = Convention::parse(spec.measured.orientation_convention.as_deref().unwrap_or("XYZ"))?;
    let want = if conv == Convention::QuaternionXyzw { 4 } else { 3 };
    if columns != want {
        return Err(format!("[table.measured] orientation names {columns} columns; this convention needs {want}"));
    }
    let unit = match spec.units.orientation.as_str() {
        "deg" => std::f64::consts::PI / 180.0,
        "rad" => 1.0,
        u => return Err(format!("[table.units] orientation = \"{u}\" is unknown: use \"deg\" or \"rad\"")),
    };
    Ok((conv, unit))
}

/// A cell's number: missing, not a number and not finite are refused.
fn number(v: &Option<String>, decimal_comma: bool) -> Result<f64, String> {
    let v = v.as_deref().map(str::trim).unwrap_or("");
    if v.is_empty() {
        return Err("is missing".into());
    }
    let t = if decimal_comma { v.replace(',', ".") } else { v.to_string() };
    match t.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("`{v}` is not a number")),
    }
}

/// The text of a table in its encoding.
fn decode(bytes: &[u8], encoding: &str, name: &str) -> Result<String, String> {
    match encoding.to_ascii_lowercase().as_str() {
        "utf-8" | "utf8" => {
            let b = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
            String::from_utf8(b.to_vec()).map_err(|e| {
                format!(
                    "{name}: not UTF-8 (byte {}): set encoding = \"windows-1252\" in [table] if Excel wrote it",
                    e.utf8_error().valid_up_to()
                )
            })
        }
        "windows-1252" | "cp1252" | "latin-1" | "iso-8859-1" => Ok(bytes.iter().map(|&b| cp1252(b)).collect()),
        other => Err(format!("[table] encoding = \"{other}\" is unknown: use \"utf-8\" or \"windows-1252\"")),
    }
}

/// A Windows-1252 byte as a char (0x80-0x9F differ from Latin-1).
fn cp1252(b: u8) -> char {
    const HIGH: [char; 32] = [
        '\u{20AC}', '\u{81}', '\u{201A}', '\u{192}', '\u{201E}', '\u{2026}', '\u{2020}', '\u{2021}', '\u{2C6}',
        '\u{2030}', '\u{160}', '\u{2039}', '\u{152}', '\u{8D}', '\u{17D}', '\u{8F}', '\u{90}', '\u{2018}', '\u{2019}',
        '\u{201C}', '\u{201D}', '\u{2022}', '\u{2013}', '\u{2014}', '\u{2DC}', '\u{2122}', '\u{161}', '\u{203A}',
        '\u{153}', '\u{9D}', '\u{17E}', '\u{178}',
    ];
    if (0x80..0xA0).contains(&b) { HIGH[(b - 0x80) as usize] } else { b as char }
}

/// How three angles (or a quaternion, a rotation vector) give a rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Convention {
    /// Euler angles about these axes (0 x, 1 y, 2 z): intrinsic (R = R1 R2 R3) or
    /// extrinsic (R = R3 R2 R1).
    Euler {
        axes: [usize; 3],
        intrinsic: bool,
    },
    QuaternionXyzw,
    Rotvec,
}

impl Convention {
    pub fn parse(s: &str) -> Result<Convention, String> {
        match s {
            "quaternion-xyzw" => return Ok(Convention::QuaternionXyzw),
            "rotvec" => return Ok(Convention::Rotvec),
            _ => {}
        }
        let err = || {
            format!(
                "orientation_convention = \"{s}\" is unknown: use three axes, upper case for intrinsic (\"XYZ\", \"ZYX\") or lower case for extrinsic (\"xyz\"), or \"quaternion-xyzw\", \"rotvec\""
            )
        };
        let chars: Vec<char> = s.chars().collect();
        if chars.len() != 3 {
            return Err(err());
        }
        let upper = chars.iter().all(|c| c.is_ascii_uppercase());
        let lower = chars.iter().all(|c| c.is_ascii_lowercase());
        if !(upper || lower) {
            return Err(err());
        }
        let mut axes = [0; 3];
        for (k, c) in chars.iter().enumerate() {
            axes[k] = match c.to_ascii_lowercase() {
                'x' => 0,
                'y' => 1,
                'z' => 2,
                _ => return Err(err()),
            };
        }
        if axes[0] == axes[1] || axes[1] == axes[2] {
            return Err(err());
        }
        Ok(Convention::Euler { axes, intrinsic: upper })
    }

    /// The rotation of angles `a` (in units of `unit` rad; a quaternion uses all four).
    pub fn rotation(&self, a: [f64; 4], unit: f64) -> nalgebra::Matrix3<f64> {
        use nalgebra::{Rotation3, Unit, UnitQuaternion, Vector3};
        let axis = |k: usize| [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()][k];
        match *self {
            Convention::Euler { axes, intrinsic } => {
                let r: Vec<Rotation3<f64>> =
                    (0..3).map(|k| Rotation3::from_axis_angle(&axis(axes[k]), a[k] * unit)).collect();
                let m = if intrinsic { r[0] * r[1] * r[2] } else { r[2] * r[1] * r[0] };
                m.into_inner()
            }
            Convention::QuaternionXyzw => {
                let q = nalgebra::Quaternion::new(a[3], a[0], a[1], a[2]);
                UnitQuaternion::from_quaternion(q).to_rotation_matrix().into_inner()
            }
            Convention::Rotvec => {
                let v = Vector3::new(a[0], a[1], a[2]) * unit;
                match Unit::try_new(v, 1e-15) {
                    Some(ax) => Rotation3::from_axis_angle(&ax, v.norm()).into_inner(),
                    None => nalgebra::Matrix3::identity(),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn root() -> &'static Path {
        Path::new(env!("CARGO_MANIFEST_DIR"))
    }

    /// The real Series B table and its dataset.toml's [table].
    fn real() -> (Vec<u8>, TableSpec, Machine) {
        let dir = root().join("data/raw/ur10-ipa-b");
        #[derive(serde::Deserialize)]
        struct File {
            table: TableSpec,
        }
        let text = std::fs::read_to_string(dir.join("dataset.toml")).unwrap();
        let spec = toml::from_str::<File>(&text.replace("frame = \"fit\"", "")).unwrap().table;
        let bytes = std::fs::read(dir.join(&spec.file)).unwrap();
        let m = Machine::load(&root().join("pipelines/machines/ur10.toml")).unwrap();
        (bytes, spec, m)
    }

    /// The text of the real file with line `line` (1-based) changed by `f`.
    fn edited(bytes: &[u8], line: usize, f: impl Fn(&str) -> String) -> Vec<u8> {
        let text = String::from_utf8(bytes.to_vec()).unwrap();
        let lines: Vec<String> =
            text.split("\r\n").enumerate().map(|(i, l)| if i + 1 == line { f(l) } else { l.to_string() }).collect();
        lines.join("\r\n").into_bytes()
    }

    #[test]
    fn the_real_table_reads_whole() {
        let (bytes, spec, m) = real();
        let ing = ingest(&bytes, &spec.file, &spec, &m).unwrap();
        assert_eq!(ing.poses.len(), 1495);
        assert!(ing.rejects.is_empty(), "{:?}", ing.rejects.first());
        let first = &ing.poses[0];
        // the joints in rad, read with a decimal comma, in degrees here (the table's
        // value, which happens to be close to pi)
        let table_value: f64 = "-3.14159".parse().unwrap();
        assert!((first.q[0] - table_value.to_degrees()).abs() < 1e-9);
        assert_eq!(first.xyz, [383.76294, -3240.8734, 201.93157]);
        assert_eq!(first.line, 2);
        let verify = ing.poses.iter().filter(|p| p.set == Set::Verify).count();
        assert_eq!(verify, (0.33f64 * 1495.0).round() as usize);
        // the split is the seed's: the same twice
        let again = ingest(&bytes, &spec.file, &spec, &m).unwrap();
        assert!(ing.poses.iter().zip(&again.poses).all(|(a, b)| a.set == b.set));
    }

    #[test]
    fn a_missing_column_is_an_error_naming_it() {
        let (bytes, spec, m) = real();
        let broken = edited(&bytes, 1, |l| l.replace("elbow_joint", "elbow"));
        let e = ingest(&broken, &spec.file, &spec, &m).unwrap_err();
        assert!(e.contains("no column `elbow_joint`") && e.contains("joint q3"), "{e}");
    }

    #[test]
    fn text_in_a_number_and_a_short_row_are_rejects_and_the_rest_goes_on() {
        let (bytes, spec, m) = real();
        let broken = edited(&bytes, 10, |l| l.replacen("21,86750031;", "21,86750031;abc", 1));
        let broken = edited(&broken, 20, |l| l.split(';').take(9).collect::<Vec<_>>().join(";"));
        let ing = ingest(&broken, &spec.file, &spec, &m).unwrap();
        assert_eq!(ing.poses.len(), 1493);
        assert_eq!(ing.rejects.len(), 2, "{:?}", ing.rejects);
        assert_eq!(ing.rejects[0].line, Some(10));
        assert!(ing.rejects[0].reason.contains("is not a number"), "{}", ing.rejects[0].reason);
        assert_eq!(ing.rejects[1].line, Some(20));
        assert!(ing.rejects[1].reason.contains("is missing"), "{}", ing.rejects[1].reason);
    }

    #[test]
    fn an_unknown_orientation_convention_is_an_error() {
        let (bytes, mut spec, m) = real();
        spec.measured.orientation_convention = Some("XYX'".into());
        let e = ingest(&bytes, &spec.file, &spec, &m).unwrap_err();
        assert!(e.contains("orientation_convention") && e.contains("intrinsic"), "{e}");
        spec.measured.orientation_convention = Some("XXY".into());
        assert!(ingest(&bytes, &spec.file, &spec, &m).is_err());
    }

    #[test]
    fn windows_1252_is_read_when_said_and_explained_when_not() {
        let (_, mut spec, m) = real();
        // a header with a degree sign in Windows-1252 (0xB0), semicolons, decimal commas
        let mut bytes = b"shoulder_pan_joint;shoulder_lift_joint;elbow_joint;wrist_1_joint;wrist_2_joint;wrist_3_joint;T \xB0C;measurement_x;measurement_y;measurement_z\r\n".to_vec();
        bytes.extend_from_slice(b"0,1;0,2;0,3;0,4;0,5;0,6;21,5;1,5;2,5;3,5\r\n");
        spec.measured.orientation = None;
        spec.measured.position_std = None;
        let e = ingest(&bytes, "t.csv", &spec, &m).unwrap_err();
        assert!(e.contains("not UTF-8") && e.contains("windows-1252"), "{e}");
        spec.encoding = "windows-1252".into();
        let ing = ingest(&bytes, "t.csv", &spec, &m).unwrap();
        assert_eq!(ing.poses[0].xyz, [1.5, 2.5, 3.5]);
    }

    #[test]
    fn a_fitted_orientation_is_kept_as_its_rotation_vector() {
        // the real file's dataset.toml keeps its orientation out of the fit; by default
        // the orientation is fitted and kept, with its z axis as the tool axis
        let (bytes, mut spec, m) = real();
        let ing = ingest(&bytes, &spec.file, &spec, &m).unwrap();
        assert!(ing.poses.iter().all(|p| p.rot.is_none()));
        spec.measured.fit_orientation = None;
        let ing = ingest(&bytes, &spec.file, &spec, &m).unwrap();
        let p = &ing.poses[0];
        let rot = p.rot.expect("the orientation is fitted by default");
        let r = crate::kinematics::so3::exp(&nalgebra::Vector3::from(rot));
        let z = [r[(0, 2)], r[(1, 2)], r[(2, 2)]];
        assert!(z.iter().zip(p.ijk).all(|(a, b)| (a - b).abs() < 1e-12), "{z:?} vs {:?}", p.ijk);
        // the first row's angles, intrinsic XYZ in degrees, give the same rotation
        let text = String::from_utf8(bytes).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(';').collect();
        let row: Vec<&str> = text.lines().nth(1).unwrap().split(';').collect();
        let angle = |name: &str| -> f64 {
            let k = header.iter().position(|h| h.trim() == name).unwrap();
            row[k].trim().replace(',', ".").parse().unwrap()
        };
        let want = Convention::parse("XYZ").unwrap().rotation(
            [angle("measurement_rx"), angle("measurement_ry"), angle("measurement_rz"), 0.0],
            std::f64::consts::PI / 180.0,
        );
        assert!((want - r).abs().max() < 1e-12);
    }

    #[test]
    fn conventions_give_the_rotations_they_name() {
        let (a, b, c) = (10.0f64, -20.0f64, 30.0f64);
        let r = |axis: usize, x: f64| {
            let ax = [nalgebra::Vector3::x_axis(), nalgebra::Vector3::y_axis(), nalgebra::Vector3::z_axis()][axis];
            nalgebra::Rotation3::from_axis_angle(&ax, x.to_radians()).into_inner()
        };
        let deg = std::f64::consts::PI / 180.0;
        let xyz = Convention::parse("XYZ").unwrap().rotation([a, b, c, 0.0], deg);
        assert!((xyz - r(0, a) * r(1, b) * r(2, c)).abs().max() < 1e-12);
        let ext = Convention::parse("xyz").unwrap().rotation([a, b, c, 0.0], deg);
        assert!((ext - r(2, c) * r(1, b) * r(0, a)).abs().max() < 1e-12);
        let zyx = Convention::parse("ZYX").unwrap().rotation([c, b, a, 0.0], deg);
        assert!((zyx - r(2, c) * r(1, b) * r(0, a)).abs().max() < 1e-12);
        let s = (0.5f64).sqrt();
        let q = Convention::parse("quaternion-xyzw").unwrap().rotation([0.0, 0.0, s, s], 1.0);
        assert!((q - r(2, 90.0)).abs().max() < 1e-12);
        let v = Convention::parse("rotvec").unwrap().rotation([0.0, 90.0, 0.0, 0.0], deg);
        assert!((v - r(1, 90.0)).abs().max() < 1e-12);
    }
}
