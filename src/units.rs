//! Units of the inputs: the one place that knows what `mm`, `m`, `in`, `rad` mean.
//! SA exports, axis logs (`X[m]`, `A[rad]`), tracker logs and compensation targets all
//! read their units here, so a unit that one of them takes, all of them take.
//!
//! Inside meta lengths are millimetres and joint angles degrees.

/// A length unit: millimetres per unit, and the power of ten when it is one (so that
/// a decimal can be shifted in its text and the same point exported in mm, cm or m
/// gives the very same f64).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Length {
    pub name: &'static str,
    pub mm: f64,
    pub pow10: Option<i32>,
}

/// An angle unit: degrees per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Angle {
    pub name: &'static str,
    pub deg: f64,
}

pub const MM: Length = Length { name: "mm", mm: 1.0, pow10: Some(0) };

pub const LENGTHS: [Length; 6] = [
    MM,
    Length { name: "m", mm: 1000.0, pow10: Some(3) },
    Length { name: "cm", mm: 10.0, pow10: Some(1) },
    Length { name: "um", mm: 0.001, pow10: Some(-3) },
    Length { name: "in", mm: 25.4, pow10: None },
    Length { name: "ft", mm: 304.8, pow10: None },
];

pub const DEG: Angle = Angle { name: "deg", deg: 1.0 };

pub const ANGLES: [Angle; 3] = [
    DEG,
    Angle { name: "rad", deg: 180.0 / std::f64::consts::PI },
    Angle { name: "mrad", deg: 0.18 / std::f64::consts::PI },
];

/// A length unit by name or a common spelling (`mm`, `millimeters`, `µm`, `"`).
pub fn length(name: &str) -> Option<Length> {
    let n = name.trim().to_ascii_lowercase();
    let n = match n.as_str() {
        "millimeters" | "millimetres" | "millimeter" | "millimetre" => "mm",
        "meters" | "metres" | "meter" | "metre" => "m",
        "centimeters" | "centimetres" | "centimeter" | "centimetre" => "cm",
        "µm" | "μm" | "micron" | "microns" | "micrometers" | "micrometres" => "um",
        "inch" | "inches" | "\"" => "in",
        "feet" | "foot" => "ft",
        other => other,
    }
    .to_string();
    LENGTHS.iter().copied().find(|u| u.name == n)
}

/// An angle unit by name or a common spelling (`deg`, `°`, `degrees`, `radians`).
pub fn angle(name: &str) -> Option<Angle> {
    let n = name.trim().to_ascii_lowercase();
    let n = match n.as_str() {
        "°" | "degree" | "degrees" => "deg",
        "radian" | "radians" => "rad",
        "milliradian" | "milliradians" => "mrad",
        other => other,
    }
    .to_string();
    ANGLES.iter().copied().find(|u| u.name == n)
}

/// The length units meta reads, for messages: `mm, m, cm, um, in, ft`.
pub fn length_names() -> String {
    LENGTHS.iter().map(|u| u.name).collect::<Vec<_>>().join(", ")
}

/// The angle units meta reads, for messages: `deg, rad, mrad`.
pub fn angle_names() -> String {
    ANGLES.iter().map(|u| u.name).collect::<Vec<_>>().join(", ")
}

/// A column header with its unit in brackets: `X[mm]` -> (`X`, `mm`); no brackets
/// gives an empty unit.
pub fn split_header(h: &str) -> (String, String) {
    let h = h.trim();
    match (h.find('['), h.ends_with(']')) {
        (Some(i), true) => (h[..i].trim().to_string(), h[i + 1..h.len() - 1].trim().to_string()),
        _ => (h.to_string(), String::new()),
    }
}

/// Factor to meta's unit (mm or deg) of a joint column's unit; an empty unit means
/// mm or deg. `None` for a unit of the wrong kind or an unknown one.
pub fn joint_factor(prismatic: bool, unit: &str) -> Option<f64> {
    if unit.trim().is_empty() {
        return Some(1.0);
    }
    if prismatic { length(unit).map(|u| u.mm) } else { angle(unit).map(|u| u.deg) }
}

/// The message for a unit a joint column cannot have.
pub fn joint_unit_hint(prismatic: bool) -> String {
    if prismatic { format!("use a length: {}", length_names()) } else { format!("use an angle: {}", angle_names()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reader_gets_the_same_units() {
        assert_eq!(length("cm").map(|u| u.mm), Some(10.0));
        assert_eq!(length("µm").map(|u| u.mm), Some(0.001));
        assert_eq!(length("Millimeters"), Some(MM));
        assert_eq!(length("furlong"), None);
        assert_eq!(angle("°"), Some(DEG));
        assert!((angle("rad").unwrap().deg - 57.29577951308232).abs() < 1e-12);
        assert_eq!(joint_factor(true, "cm"), Some(10.0));
        assert_eq!(joint_factor(true, "deg"), None, "a linear axis is not in degrees");
        assert_eq!(joint_factor(false, "m"), None, "a rotary axis is not in metres");
        assert_eq!(joint_factor(false, ""), Some(1.0));
        assert_eq!(split_header(" X [ cm ] "), ("X".into(), "cm".into()));
        assert_eq!(split_header("pose"), ("pose".into(), String::new()));
    }
}
