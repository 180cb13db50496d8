//! The standards' accuracy figures in `fit.json`: ISO 9283 (a robot's pose accuracy
//! and repeatability at the cube poses P1-P5) and ISO 230-2 (an NC axis' positioning
//! from bidirectional runs), each before and after the calibration.

/// ISO 9283 at one commanded pose.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Iso9283Pose {
    /// P1 .. P5.
    pub pose: String,
    pub cycles: usize,
    /// AP_P: the attained barycentre's distance from the commanded position, the
    /// command read by the nominal model (before) and by the calibrated one (after).
    pub ap_before_mm: f64,
    pub ap_after_mm: f64,
    /// AP_x, AP_y, AP_z after (base frame).
    pub ap_xyz_after_mm: [f64; 3],
    /// RP_l = l̄ + 3 S_l (the same for either model: the attained positions' spread).
    pub rp_mm: f64,
    /// The orientation's AP_a, AP_b, AP_c (the mean angular deviation, rad) before
    /// and after, and RP_a, RP_b, RP_c = 3 S (rad), where the session measures
    /// orientation (a 6-DoF probe: the rotation's, tool frame) or the tool axis (its
    /// direction's deviation, base axes; the component along the axis is ~0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<Iso9283Orientation>,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Iso9283Orientation {
    pub ap_before_rad: [f64; 3],
    pub ap_after_rad: [f64; 3],
    pub rp_rad: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Iso9283Json {
    pub poses: Vec<Iso9283Pose>,
    /// The largest AP and RP over the poses.
    pub ap_before_mm: f64,
    pub ap_after_mm: f64,
    pub rp_mm: f64,
}

/// ISO 230-2's figures of one axis, in the axis' unit.
pub use crate::accuracy::PositioningFigures as Iso230Figures;

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Iso230Axis {
    pub axis: String,
    pub unit: String,
    pub targets: usize,
    /// Runs each way at every target.
    pub runs: usize,
    /// The deviations (actual minus target along the axis) read by the nominal model
    /// and by the calibrated one.
    pub before: Iso230Figures,
    pub after: Iso230Figures,
}
