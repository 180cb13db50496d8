//! The start of a base frame identified with the model (`frame = "fit"`): a
//! closed-form point-set registration (Kabsch / Horn, through the SVD of the
//! cross-covariance) of the nominal model's TCP positions onto the measured ones.
//! The transform found is put into the machine's base `frame` link, so that the
//! identification starts within the model's own error of the solution instead of
//! metres and radians away (where least squares on rotation angles has other minima).

use super::Observation;
use crate::kinematics::Chain;
use crate::machine::{Field, LinkKind, Machine};
use nalgebra::{Matrix3, Vector3};

/// The rigid transform `y = R p + t` that best maps `p` onto `y` (least squares),
/// and the rms of what remains.
pub fn kabsch(p: &[Vector3<f64>], y: &[Vector3<f64>]) -> Option<(Matrix3<f64>, Vector3<f64>, f64)> {
    if p.len() < 3 || p.len() != y.len() {
        return None;
    }
    let n = p.len() as f64;
    let pc = p.iter().sum::<Vector3<f64>>() / n;
    let yc = y.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (a, b) in p.iter().zip(y) {
        h += (a - pc) * (b - yc).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    // a reflection is not a rotation: flip the axis of the smallest singular value
    let d = (vt.transpose() * u.transpose()).determinant().signum();
    let r = vt.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let t = yc - r * pc;
    let rms = (p.iter().zip(y).map(|(a, b)| (r * a + t - b).norm_squared()).sum::<f64>() / n).sqrt();
    r.iter().all(|v| v.is_finite()).then_some((r, t, rms))
}

/// A registration of the points kept: rotation, translation, rms, which were kept.
pub type Trimmed = (Matrix3<f64>, Vector3<f64>, f64, Vec<bool>);

/// [`kabsch`] that no single point of any size can pull: registered on all points,
/// then again on those within [`TRIM`] times the median distance of the last
/// registration (a few rounds), so that a point a metre off (a typo in a table) drops
/// out while the nominal model's own error of a few mm stays in. Returns the
/// transform, the rms of the points kept, and which points were kept.
pub fn robust_kabsch(p: &[Vector3<f64>], y: &[Vector3<f64>]) -> Option<Trimmed> {
    let (mut r, mut t, _) = kabsch(p, y)?;
    let mut keep = vec![true; p.len()];
    for _ in 0..4 {
        let d: Vec<f64> = p.iter().zip(y).map(|(a, b)| (r * a + t - b).norm()).collect();
        let mut sorted: Vec<f64> = d.iter().copied().filter(|v| v.is_finite()).collect();
        if sorted.len() < 3 {
            return None;
        }
        sorted.sort_by(f64::total_cmp);
        let limit = TRIM * sorted[sorted.len() / 2] + 1e-9;
        let next: Vec<bool> = d.iter().map(|&v| v <= limit).collect();
        if next == keep {
            break;
        }
        keep = next;
        let (pk, yk): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) =
            p.iter().zip(y).zip(&keep).filter(|(_, k)| **k).map(|((a, b), _)| (*a, *b)).unzip();
        (r, t, _) = kabsch(&pk, &yk)?;
    }
    let kept: Vec<f64> =
        p.iter().zip(y).zip(&keep).filter(|(_, k)| **k).map(|((a, b), _)| (r * a + t - b).norm_squared()).collect();
    let rms = (kept.iter().sum::<f64>() / kept.len().max(1) as f64).sqrt();
    Some((r, t, rms, keep))
}

/// The multiple of the median distance beyond which a point is left out of the
/// registration: far above the spread of a model's own error (a registered nominal
/// model's distances are within 3 medians of each other), far below a gross error.
pub const TRIM: f64 = 5.0;

/// What the registration did, for the report.
#[derive(Debug, Clone)]
pub struct Registration {
    /// Start parameter vector (the nominal with the base frame link's parameters set).
    pub start: Vec<f64>,
    /// Rms distance of the nominal model's points from the measured ones after the
    /// registration (mm): the nominal model's own error.
    pub rms_mm: f64,
    /// The poses the registration used (those far off it left out).
    pub kept: Vec<bool>,
}

/// Register the nominal model onto `obs` and write the transform into the machine's
/// base frame link (its first link, of type `frame`, every field one parameter). Where
/// the last link is a `frame` whose translation is three identified parameters (a tool
/// offset), the offset is started the same way: given the base, the point
/// `o_i + R_i t` of the frame before it is linear in t (least squares, closed form),
/// and the base is registered again with it.
pub fn start(machine: &Machine, params: &[f64], obs: &[Observation]) -> Result<Registration, String> {
    let mut reg = register_base(machine, params, obs)?;
    let Some(tool) = tool_slots(machine) else { return Ok(reg) };
    // alternating, until the rms stops falling (at most 100 rounds): each step is
    // least squares, so none raises it; a tool 160 mm off its nominal ends within
    // 1e-6 mm (tests/any_chain.rs)
    let before = Machine { links: machine.links[..machine.links.len() - 1].to_vec(), ..machine.clone() };
    for _ in 0..100 {
        let chain = Chain::new(&before, &reg.start);
        let mut t = Vector3::zeros();
        let used: Vec<&Observation> = obs.iter().zip(&reg.kept).filter(|(_, k)| **k).map(|(o, _)| o).collect();
        for o in &used {
            let f = chain.transform(&o.q);
            let r = f.fixed_view::<3, 3>(0, 0).into_owned();
            let origin = Vector3::new(f[(0, 3)], f[(1, 3)], f[(2, 3)]);
            t += r.transpose() * (Vector3::new(o.y[0], o.y[1], o.y[2]) - origin);
        }
        t /= used.len().max(1) as f64;
        let mut p = reg.start.clone();
        for ((i, coef, constant), v) in tool.iter().zip([t.x, t.y, t.z]) {
            p[*i] = (v - constant) / coef;
        }
        let next = register_base(machine, &p, obs)?;
        if !(next.rms_mm < reg.rms_mm) {
            break;
        }
        let gain = reg.rms_mm - next.rms_mm;
        reg = next;
        if gain < 1e-12 * (1.0 + reg.rms_mm) {
            break;
        }
    }
    register_tool_rotation(machine, &mut reg.start, obs);
    Ok(reg)
}

/// Where every pose measures its orientation and the tool frame's rotations are
/// identified parameters (a 6-DoF probe on the flange at an unknown angle), start them
/// at the rotation that best maps the frame before the tool onto the measured
/// orientations: the chordal mean of `R_before_i' R_measured_i`, projected onto SO(3).
fn register_tool_rotation(machine: &Machine, params: &mut [f64], obs: &[Observation]) {
    let Some(LinkKind::Frame { rx, ry, rz, .. }) = machine.links.last().map(|l| &l.kind) else { return };
    let Some(slots) = [rx, ry, rz]
        .iter()
        .map(|f| one_parameter(f).filter(|(p, _, _)| machine.params[*p].identify))
        .collect::<Option<Vec<_>>>()
    else {
        return;
    };
    if machine.links.len() < 2 || obs.is_empty() || obs.iter().any(|o| o.rot.is_none()) {
        return;
    }
    let before = Machine { links: machine.links[..machine.links.len() - 1].to_vec(), ..machine.clone() };
    let chain = Chain::new(&before, params);
    let mut sum = Matrix3::zeros();
    for o in obs {
        let f = chain.transform(&o.q);
        let r = f.fixed_view::<3, 3>(0, 0).into_owned();
        let y = crate::kinematics::so3::exp(&Vector3::from(o.rot.unwrap_or_default()));
        sum += r.transpose() * y;
    }
    let Some(mean) = nearest_rotation(&sum) else { return };
    for ((p, coef, constant), v) in slots.into_iter().zip(xyz_intrinsic_deg(&mean)) {
        params[p] = (v - constant) / coef;
    }
}

/// The rotation nearest to `m` (Frobenius), through its SVD.
fn nearest_rotation(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let d = (u * vt).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt;
    r.iter().all(|v| v.is_finite()).then_some(r)
}

/// The intrinsic XYZ angles (deg) of `R = Rx(a) Ry(b) Rz(c)`, the rotation fields of a
/// `frame` link.
fn xyz_intrinsic_deg(r: &Matrix3<f64>) -> [f64; 3] {
    let b = r[(0, 2)].clamp(-1.0, 1.0).asin();
    let a = (-r[(1, 2)]).atan2(r[(2, 2)]);
    let c = (-r[(0, 1)]).atan2(r[(0, 0)]);
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// The base frame link's axes (columns, in the measurement's coordinates) at `params`:
/// what [`super::Observation::axes`] weighs residuals along.
pub fn base_axes(machine: &Machine, params: &[f64]) -> Option<Matrix3<f64>> {
    base_transform(machine, params).map(|t| t.fixed_view::<3, 3>(0, 0).into_owned())
}

/// The transform of the machine's first link alone at `params`.
fn base_transform(machine: &Machine, params: &[f64]) -> Option<nalgebra::Matrix4<f64>> {
    let base = machine.links.first()?;
    let m = Machine { links: vec![base.clone()], ..machine.clone() };
    Some(Chain::new(&m, params).transform(&vec![0.0; machine.joints.len()]))
}

/// (parameter, coefficient, constant) of a field that is `constant + coef * p`, one
/// parameter and nothing else: the value such a field must take sets p.
fn one_parameter(f: &Field) -> Option<(usize, f64, f64)> {
    match (f.params.as_slice(), f.joints.is_empty() && f.smooth.is_empty()) {
        ([(p, c)], true) if *c != 0.0 => Some((*p, *c, f.constant)),
        _ => None,
    }
}

/// The tool frame's x, y, z, when each is one identified parameter.
fn tool_slots(machine: &Machine) -> Option<Vec<(usize, f64, f64)>> {
    if machine.links.len() < 2 {
        return None;
    }
    let Some(LinkKind::Frame { x, y, z, .. }) = machine.links.last().map(|l| &l.kind) else { return None };
    [x, y, z].iter().map(|f| one_parameter(f).filter(|(p, _, _)| machine.params[*p].identify)).collect()
}

fn register_base(machine: &Machine, params: &[f64], obs: &[Observation]) -> Result<Registration, String> {
    let need = "frame = \"fit\" identifies the base frame with the model: the machine's first link must be a `frame` link whose fields are parameters (x = \"base_x\", ..., rz = \"base_rz\")";
    let Some(LinkKind::Frame { x, y, z, rx, ry, rz }) = machine.links.first().map(|l| &l.kind) else {
        return Err(format!("machine {}: {need}", machine.name));
    };
    let slots: Vec<(usize, f64, f64)> = [x, y, z, rx, ry, rz]
        .into_iter()
        .map(one_parameter)
        .collect::<Option<_>>()
        .ok_or_else(|| format!("machine {}: {need}", machine.name))?;
    let chain = Chain::new(machine, params);
    let (mut p, mut m) = (Vec::new(), Vec::new());
    for o in obs {
        let f = chain.pose(&o.q);
        p.push(Vector3::new(f[0], f[1], f[2]));
        m.push(Vector3::new(o.y[0], o.y[1], o.y[2]));
    }
    let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
    if obs.len() >= 3 && (!p.iter().all(finite) || !m.iter().all(finite)) {
        return Err(format!(
            "the registration of the base frame met a position that is not finite ({} of {} poses): check the machine's fields and the measured values",
            p.iter().zip(&m).filter(|(a, b)| !finite(a) || !finite(b)).count(),
            obs.len()
        ));
    }
    let (r, t, rms, kept) = robust_kabsch(&p, &m)
        .ok_or_else(|| format!("the registration of the base frame needs at least 3 poses ({} given)", obs.len()))?;
    // the new base: (R, t) after the nominal base
    let b0 = base_transform(machine, params).ok_or_else(|| format!("machine {}: {need}", machine.name))?;
    let r0 = b0.fixed_view::<3, 3>(0, 0).into_owned();
    let t0 = Vector3::new(b0[(0, 3)], b0[(1, 3)], b0[(2, 3)]);
    let rn = r * r0;
    let tn = r * t0 + t;
    let [a, b, c] = xyz_intrinsic_deg(&rn);
    let values = [tn[0], tn[1], tn[2], a, b, c];
    let mut start = params.to_vec();
    for ((p, coef, constant), v) in slots.into_iter().zip(values) {
        start[p] = (v - constant) / coef;
    }
    Ok(Registration { start, rms_mm: rms, kept })
}
