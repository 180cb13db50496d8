//! The machine's base frame from tracker points: the origin O and the trajectories
//! of the first two prismatic joints moving alone, each fitted by orthogonal least
//! squares.
//!
//! Which line is the primary axis matters (model.md): link 0-1 is fixed, so the model
//! makes the motion of the chain's first joint exactly parallel to its base-frame
//! direction, while the second joint's direction is free through the identified
//! angles. The default construction therefore takes the first joint's line as exact
//! and uses the second only to fix the plane (`FirstJoint`). The paper's construction
//! (x along lx, the second joint for compound5) is kept as `Paper` so that its numbers
//! can be reproduced; it leaves a systematic error when the axes are not square.

use nalgebra::{DMatrix, Matrix3, Vector3};

pub use crate::dataset::frame_json::Construction;

/// A straight line fitted to the points of one joint moving alone.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LineFit {
    pub joint: String,
    pub points: usize,
    /// Tracker frame, mm.
    pub centroid: [f64; 3],
    /// Unit direction, oriented along the joint's positive motion.
    pub direction: [f64; 3],
    pub rms_mm: f64,
    pub max_mm: f64,
    /// (joint value, distance from the fitted line) per point, in stroke order.
    pub deviations: Vec<(f64, f64)>,
}

/// Fit a line through `points` (tracker frame) measured at joint values `values`.
pub fn fit_line(joint: &str, points: &[Vector3<f64>], values: &[f64]) -> Result<LineFit, String> {
    let n = points.len();
    if n < 3 {
        return Err(format!("line of axis {joint} has {n} points: it needs at least 3"));
    }
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p) / n as f64;
    let m = DMatrix::from_fn(n, 3, |r, k| points[r][k] - c[k]);
    let svd = m.svd(false, true);
    let vt = svd.v_t.ok_or("line fit failed")?;
    let (imax, _) =
        svd.singular_values.iter().enumerate().fold((0, f64::MIN), |acc, (i, &s)| if s > acc.1 { (i, s) } else { acc });
    let mut d = Vector3::new(vt[(imax, 0)], vt[(imax, 1)], vt[(imax, 2)]).normalize();
    // orient along the positive motion: projections must grow with the joint value
    let vmean = values.iter().sum::<f64>() / n as f64;
    let slope: f64 = points.iter().zip(values).map(|(p, v)| (p - c).dot(&d) * (v - vmean)).sum();
    if slope.abs() < f64::EPSILON || values.iter().all(|v| (v - values[0]).abs() < 1e-12) {
        return Err(format!("line of axis {joint}: the axis log shows no motion along it"));
    }
    if slope < 0.0 {
        d = -d;
    }
    let mut deviations: Vec<(f64, f64)> = points
        .iter()
        .zip(values)
        .map(|(p, v)| {
            let r = p - c;
            (*v, (r - d * r.dot(&d)).norm())
        })
        .collect();
    deviations.sort_by(|a, b| a.0.total_cmp(&b.0));
    let rms = (deviations.iter().map(|(_, e)| e * e).sum::<f64>() / n as f64).sqrt();
    let max = deviations.iter().map(|(_, e)| *e).fold(0.0, f64::max);
    Ok(LineFit {
        joint: joint.into(),
        points: n,
        centroid: c.into(),
        direction: d.into(),
        rms_mm: rms,
        max_mm: max,
        deviations,
    })
}

/// A line point set aside as an outlier of its line.
#[derive(Debug, Clone, PartialEq)]
pub struct LineOutlier {
    /// Index into the points given.
    pub index: usize,
    pub distance_mm: f64,
    pub threshold_mm: f64,
    /// The scatter of the line's other points about it (per perpendicular axis).
    pub sigma_mm: f64,
}

/// Family-wise error of the line-point test over a line's points.
pub const LINE_ALPHA: f64 = 0.001;

/// A resolution below which a line's scatter is not believed: a simulated line can be
/// straight to the last bit, and every point would then look far from it.
const SIGMA_FLOOR_MM: f64 = 1e-4;

/// A line fitted robustly: the point farthest from the line is set aside when it is
/// far from the scatter of the others (externally studentized: its squared distance
/// over twice the others' mean square per degree of freedom, F(2, 2(n-1) - 4)
/// distributed, at a family-wise error of [`LINE_ALPHA`] over the points), the line
/// refitted, and so on until none is.
pub fn fit_line_robust(
    joint: &str,
    points: &[Vector3<f64>],
    values: &[f64],
) -> Result<(LineFit, Vec<LineOutlier>), String> {
    let mut keep: Vec<usize> = (0..points.len()).collect();
    let mut outliers = Vec::new();
    loop {
        let p: Vec<Vector3<f64>> = keep.iter().map(|&i| points[i]).collect();
        let v: Vec<f64> = keep.iter().map(|&i| values[i]).collect();
        let fit = fit_line(joint, &p, &v)?;
        let n = keep.len();
        // 2 perpendicular errors per point, 4 taken by the line
        let nu = 2.0 * (n as f64 - 1.0) - 4.0;
        if n <= 4 || nu < 2.0 {
            return Ok((fit, outliers));
        }
        let (c, d) = (Vector3::from(fit.centroid), Vector3::from(fit.direction));
        let dist = |q: &Vector3<f64>| {
            let r = q - c;
            (r - d * r.dot(&d)).norm()
        };
        let dk: Vec<f64> = p.iter().map(dist).collect();
        let Some((k, worst)) = dk.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(k, v)| (k, *v)) else {
            return Ok((fit, outliers));
        };
        let others: f64 = dk.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, x)| x * x).sum();
        let sigma = (others / nu).sqrt().max(SIGMA_FLOOR_MM);
        let f = crate::stats::f_isf(LINE_ALPHA / n as f64, 2.0, nu);
        let threshold = sigma * (2.0 * f).sqrt();
        if worst > threshold {
            outliers.push(LineOutlier { index: keep[k], distance_mm: worst, threshold_mm: threshold, sigma_mm: sigma });
            keep.remove(k);
        } else {
            return Ok((fit, outliers));
        }
    }
}

/// How far the origin is from a fitted line, and the largest distance its own and
/// the line's uncertainty explain (the F(2, 2n - 4) tail at [`LINE_ALPHA`]), when it
/// is farther: at the zero pose the origin lies on the line of every axis.
pub fn origin_off_line(origin: &Vector3<f64>, line: &LineFit) -> Option<(f64, f64)> {
    let (c, d) = (Vector3::from(line.centroid), Vector3::from(line.direction));
    let r = origin - c;
    let dist = (r - d * r.dot(&d)).norm();
    let n = line.deviations.len() as f64;
    let nu = 2.0 * n - 4.0;
    if nu < 2.0 {
        return None;
    }
    // the line's scatter per perpendicular axis, and the line's position where the
    // origin projects: 1/n and the lever of the stroke
    let sigma = (line.deviations.iter().map(|p| p.1 * p.1).sum::<f64>() / nu).sqrt().max(SIGMA_FLOOR_MM);
    let t: Vec<f64> = line.deviations.iter().map(|p| p.0).collect();
    let mean = t.iter().sum::<f64>() / n;
    let sxx: f64 = t.iter().map(|x| (x - mean).powi(2)).sum();
    let lever = if sxx > 0.0 { mean * mean / sxx } else { 0.0 };
    let s = sigma * (1.0 + 1.0 / n + lever).sqrt();
    // d^2 / (2 s^2) is F(2, nu): the limit at LINE_ALPHA
    let limit = s * (2.0 * crate::stats::f_isf(LINE_ALPHA, 2.0, nu)).sqrt();
    (dist > limit).then_some((dist, limit))
}

/// Direction of each joint's motion in the base frame at the zero pose, from the
/// nominal model (for compound5: Y -> +y, X -> +x).
pub use crate::kinematics::joint_direction as model_direction;

/// The base frame: a tracker point p is at `rotation * (p - origin)` in the base frame.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BaseFrame {
    pub construction: Construction,
    pub origin: [f64; 3],
    /// Rows: the base x, y, z axes in tracker coordinates.
    pub rotation: [[f64; 3]; 3],
    /// Angle between the two measured lines minus the angle the model gives them (deg).
    pub squareness_deg: f64,
    /// First joint's line, then the second's.
    pub lines: Vec<LineFit>,
}

fn triad(primary: Vector3<f64>, secondary: Vector3<f64>) -> Matrix3<f64> {
    let e1 = primary.normalize();
    let e3 = e1.cross(&secondary).normalize();
    let e2 = e3.cross(&e1);
    Matrix3::from_columns(&[e1, e2, e3])
}

impl BaseFrame {
    /// The frame of a session without axis lines (a robot), identified with the
    /// model: the poses stay in the tracker's coordinates.
    pub fn fitted_without_lines() -> BaseFrame {
        BaseFrame {
            construction: Construction::Fit,
            origin: [0.0; 3],
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            squareness_deg: f64::NAN,
            lines: Vec::new(),
        }
    }

    /// Build the frame from O and the lines of the first (`first`) and second joint.
    pub fn build(
        origin: Vector3<f64>,
        first: LineFit,
        second: LineFit,
        model_first: Vector3<f64>,
        model_second: Vector3<f64>,
        construction: Construction,
    ) -> Result<BaseFrame, String> {
        let l1 = Vector3::from(first.direction);
        let l2 = Vector3::from(second.direction);
        let sin = l1.cross(&l2).norm();
        if sin < 1e-3 {
            return Err(format!(
                "the lines of axes {} and {} are parallel: they cannot define a plane",
                first.joint, second.joint
            ));
        }
        let (measured, model) = match construction {
            Construction::FirstJoint | Construction::Fit => (triad(l1, l2), triad(model_first, model_second)),
            Construction::Paper => (triad(l2, l1), triad(model_second, model_first)),
        };
        // a fitted frame keeps the poses in the tracker's coordinates (the model's
        // base frame link carries the transform); the lines stay for the record
        let (origin, r) = match construction {
            Construction::Fit => (Vector3::zeros(), Matrix3::identity()),
            _ => (origin, model * measured.transpose()),
        };
        let measured_angle = l1.dot(&l2).clamp(-1.0, 1.0).acos();
        let model_angle = model_first.dot(&model_second).clamp(-1.0, 1.0).acos();
        Ok(BaseFrame {
            construction,
            origin: origin.into(),
            rotation: [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
            squareness_deg: (measured_angle - model_angle).to_degrees(),
            lines: vec![first, second],
        })
    }

    pub fn matrix(&self) -> Matrix3<f64> {
        let r = self.rotation;
        Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2])
    }

    /// A tracker point in the base frame.
    pub fn to_base(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.matrix() * (p - Vector3::from(self.origin))
    }

    /// A tracker direction in the base frame.
    pub fn dir_to_base(&self, d: &Vector3<f64>) -> Vector3<f64> {
        self.matrix() * d
    }
}
