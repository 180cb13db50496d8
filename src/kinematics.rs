//! Forward kinematics of a machine definition and its analytic Jacobian.
//!
//! The pose is `[x y z i j k]`: the TCP position and the tool axis (the z axis of the
//! last frame). The Jacobian with respect to the parameters is assembled from the
//! derivative of each link matrix with respect to each of its fields, times the
//! coefficients with which the parameters enter that field:
//! `dT/dp = sum over fields f of (df/dp) * T_0..k-1 (dA_k/df) T_k+1..n`.
//! Only two columns of the suffix products are needed (the position and the z axis),
//! so the cost is one pass forward and one pass backward over the chain.

use crate::machine::{LinkKind, MAX_FIELDS, Machine, Motion as UrdfMotion};
use nalgebra::{Matrix3, Matrix4, Vector3};

pub mod ik;
pub mod so3;

pub type Pose = [f64; 6];

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Standard D-H link matrix `Rot(z,theta) Trans(z,d) Trans(x,a) Rot(x,alpha)` (radians).
pub fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct, //
        st,
        ct * ca,
        -ct * sa,
        a * st, //
        0.0,
        sa,
        ca,
        d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Hayati-Mirmirani link matrix `Trans(z,d) Rot(x,alpha) Rot(y,beta)` (radians).
pub fn hm(d: f64, alpha: f64, beta: f64) -> Matrix4<f64> {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    Matrix4::new(
        cb,
        0.0,
        sb,
        0.0, //
        sa * sb,
        ca,
        -sa * cb,
        0.0, //
        -ca * sb,
        sa,
        ca * cb,
        d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Field values of one link without the joint terms, in radians and millimetres, in
/// the order of the fields.
fn link_values(kind: &LinkKind, params: &[f64]) -> [f64; MAX_FIELDS] {
    let mut out = [0.0; MAX_FIELDS];
    for (i, (_, f)) in kind.fields().enumerate() {
        out[i] = f.static_value(params) * if kind.is_angle(i) { DEG } else { 1.0 };
    }
    out
}

/// A rigid frame: rotation columns x, y, z and origin o, in base coordinates.
/// Links are applied to it in place, which costs about half a 4x4 product.
#[derive(Debug, Clone, Copy)]
struct Frame {
    x: Vector3<f64>,
    y: Vector3<f64>,
    z: Vector3<f64>,
    o: Vector3<f64>,
}

impl Frame {
    fn identity() -> Frame {
        Frame { x: Vector3::x(), y: Vector3::y(), z: Vector3::z(), o: Vector3::zeros() }
    }

    /// `self * Rot(z,theta) Trans(z,d) Trans(x,a) Rot(x,alpha)`.
    fn apply_dh(&mut self, (st, ct): (f64, f64), d: f64, a: f64, (sa, ca): (f64, f64)) {
        let x = self.x * ct + self.y * st;
        let y = self.y * ct - self.x * st;
        self.o += self.z * d + x * a;
        self.x = x;
        let z = self.z;
        self.y = y * ca + z * sa;
        self.z = z * ca - y * sa;
    }

    /// `self * Rot(x,alpha)`.
    fn rot_x(&mut self, (s, c): (f64, f64)) {
        let y = self.y * c + self.z * s;
        self.z = self.z * c - self.y * s;
        self.y = y;
    }

    /// `self * Rot(y,beta)`.
    fn rot_y(&mut self, (s, c): (f64, f64)) {
        let x = self.x * c - self.z * s;
        self.z = self.x * s + self.z * c;
        self.x = x;
    }

    /// `self * Rot(z,theta)`.
    fn rot_z(&mut self, (s, c): (f64, f64)) {
        let x = self.x * c + self.y * s;
        self.y = self.y * c - self.x * s;
        self.x = x;
    }

    /// `self * Rot(x,alpha) Trans(x,a) Rot(z,theta) Trans(z,d)` (modified D-H).
    fn apply_mdh(&mut self, alpha: (f64, f64), a: f64, theta: (f64, f64), d: f64) {
        self.rot_x(alpha);
        self.o += self.x * a;
        self.rot_z(theta);
        self.o += self.z * d;
    }

    /// `self * Trans(x,y,z) Rot(x,rx) Rot(y,ry) Rot(z,rz)`.
    fn apply_frame(&mut self, t: [f64; 3], rx: (f64, f64), ry: (f64, f64), rz: (f64, f64)) {
        self.o += self.x * t[0] + self.y * t[1] + self.z * t[2];
        self.rot_x(rx);
        self.rot_y(ry);
        self.rot_z(rz);
    }

    /// `self * Trans(x,y,z) Rot(z,yaw) Rot(y,pitch) Rot(x,roll)`: a URDF origin.
    fn apply_origin(&mut self, t: [f64; 3], roll: (f64, f64), pitch: (f64, f64), yaw: (f64, f64)) {
        self.o += self.x * t[0] + self.y * t[1] + self.z * t[2];
        self.rot_z(yaw);
        self.rot_y(pitch);
        self.rot_x(roll);
    }

    /// The direction of `axis` (in this frame's coordinates) in base coordinates.
    fn along(&self, axis: &Vector3<f64>) -> Vector3<f64> {
        self.x * axis.x + self.y * axis.y + self.z * axis.z
    }

    /// `self * Rot(axis, angle)` for a unit `axis` of this frame (Rodrigues).
    fn rot_axis(&mut self, axis: &Vector3<f64>, (s, c): (f64, f64)) {
        let turn = |v: Vector3<f64>| v * c + axis.cross(&v) * s + axis * (axis.dot(&v) * (1.0 - c));
        let (x, y, z) = (turn(Vector3::x()), turn(Vector3::y()), turn(Vector3::z()));
        let r = (self.x, self.y, self.z);
        let to_base = |v: Vector3<f64>| r.0 * v.x + r.1 * v.y + r.2 * v.z;
        self.x = to_base(x);
        self.y = to_base(y);
        self.z = to_base(z);
    }

    /// A URDF joint: its origin, then its motion by `v[6]`.
    fn apply_urdf(&mut self, v: &[f64; MAX_FIELDS], trig: &[(f64, f64); MAX_FIELDS], axis: &Axis) {
        self.apply_origin([v[0], v[1], v[2]], trig[3], trig[4], trig[5]);
        match axis.motion {
            UrdfMotion::Fixed => {}
            UrdfMotion::Revolute => self.rot_axis(&axis.dir, trig[6]),
            UrdfMotion::Prismatic => self.o += self.along(&axis.dir) * v[6],
        }
    }

    /// `self * Trans(z,d) Rot(x,alpha) Rot(y,beta)`.
    fn apply_hm(&mut self, d: f64, (sa, ca): (f64, f64), (sb, cb): (f64, f64)) {
        self.o += self.z * d;
        let y = self.y * ca + self.z * sa;
        let z = self.z * ca - self.y * sa;
        let x = self.x;
        self.y = y;
        self.x = x * cb - z * sb;
        self.z = x * sb + z * cb;
    }

    /// `self * other`.
    fn then(&self, other: &Frame) -> Frame {
        let r = |v: &Vector3<f64>| self.x * v.x + self.y * v.y + self.z * v.z;
        Frame { x: r(&other.x), y: r(&other.y), z: r(&other.z), o: self.o + r(&other.o) }
    }

    fn matrix(&self) -> Matrix4<f64> {
        let (x, y, z, o) = (self.x, self.y, self.z, self.o);
        #[rustfmt::skip]
        let m = Matrix4::new(
            x.x, y.x, z.x, o.x,
            x.y, y.y, z.y, o.y,
            x.z, y.z, z.z, o.z,
            0.0, 0.0, 0.0, 1.0,
        );
        m
    }

    fn pose(&self) -> Pose {
        [self.o.x, self.o.y, self.o.z, self.z.x, self.z.y, self.z.z]
    }

    fn rotation(&self) -> Matrix3<f64> {
        Matrix3::from_columns(&[self.x, self.y, self.z])
    }
}

/// The chain prepared for one parameter vector: the links that no joint moves are
/// multiplied out once, and the sines and cosines of the angles that only parameters
/// set are computed once, so that a pose costs the joint-driven trig and the link
/// products. Build one per parameter vector, evaluate many poses.
pub struct Chain<'a> {
    /// Prepared from this machine's links (and valid only for it).
    machine: std::marker::PhantomData<&'a Machine>,
    links: Vec<PreparedLink<'a>>,
}

struct PreparedLink<'a> {
    /// Field values without the joint terms, in radians and millimetres.
    base: [f64; MAX_FIELDS],
    /// (sin, cos) of `base` for the angle fields.
    trig: [(f64, f64); MAX_FIELDS],
    /// (field index, joint, coefficient in radians or millimetres per joint unit).
    joints: Vec<(usize, usize, f64)>,
    /// (field index, f, factor): the terms that are functions of the joints, the
    /// factor being the parameter's value (or 1) in radians or millimetres.
    smooth: Vec<(usize, &'a crate::machine::expr::Node, f64)>,
    /// The link's frame when no joint moves it.
    fixed: Option<Frame>,
    kind: Kind,
    /// Which fields are angles.
    angle: [bool; MAX_FIELDS],
    /// A `urdf` link's motion and axis.
    axis: Axis,
}

/// The motion of a `urdf` link after its origin (for other links: fixed, unused).
#[derive(Clone, Copy)]
struct Axis {
    motion: UrdfMotion,
    dir: Vector3<f64>,
}

impl Axis {
    fn of(kind: &LinkKind) -> Axis {
        match kind {
            LinkKind::Urdf { axis, motion, .. } => Axis { motion: *motion, dir: Vector3::from(*axis) },
            _ => Axis { motion: UrdfMotion::Fixed, dir: Vector3::z() },
        }
    }
}

/// The link type, for the hot loop.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Dh,
    Hm,
    Mdh,
    Frame,
    Urdf,
}

impl Kind {
    fn of(kind: &LinkKind) -> Kind {
        match kind {
            LinkKind::Dh { .. } => Kind::Dh,
            LinkKind::Hm { .. } => Kind::Hm,
            LinkKind::Mdh { .. } => Kind::Mdh,
            LinkKind::Frame { .. } => Kind::Frame,
            LinkKind::Urdf { .. } => Kind::Urdf,
        }
    }
}

fn apply(f: &mut Frame, kind: Kind, v: &[f64; MAX_FIELDS], trig: &[(f64, f64); MAX_FIELDS], axis: &Axis) {
    match kind {
        Kind::Urdf => f.apply_urdf(v, trig, axis),
        Kind::Dh => f.apply_dh(trig[0], v[1], v[2], trig[3]),
        Kind::Hm => f.apply_hm(v[0], trig[1], trig[2]),
        Kind::Mdh => f.apply_mdh(trig[0], v[1], trig[2], v[3]),
        Kind::Frame => f.apply_frame([v[0], v[1], v[2]], trig[3], trig[4], trig[5]),
    }
}

impl<'a> Chain<'a> {
    pub fn new(machine: &'a Machine, params: &[f64]) -> Chain<'a> {
        let links = machine
            .links
            .iter()
            .map(|link| {
                let base = link_values(&link.kind, params);
                let kind = Kind::of(&link.kind);
                let angle: [bool; MAX_FIELDS] = std::array::from_fn(|i| link.kind.is_angle(i));
                let mut trig = [(0.0, 1.0); MAX_FIELDS];
                for (i, t) in trig.iter_mut().enumerate() {
                    if angle[i] {
                        *t = base[i].sin_cos();
                    }
                }
                let mut joints = Vec::new();
                let mut smooth = Vec::new();
                for (fi, (_, field)) in link.fields().enumerate() {
                    let scale = if angle[fi] { DEG } else { 1.0 };
                    joints.extend(field.joints.iter().map(|&(j, c)| (fi, j, c * scale)));
                    smooth.extend(field.smooth.iter().map(|(p, f)| (fi, f, scale * p.map_or(1.0, |p| params[p]))));
                }
                let axis = Axis::of(&link.kind);
                let fixed = (joints.is_empty() && smooth.is_empty()).then(|| {
                    let mut f = Frame::identity();
                    apply(&mut f, kind, &base, &trig, &axis);
                    f
                });
                PreparedLink { base, trig, joints, smooth, fixed, kind, angle, axis }
            })
            .collect();
        Chain { machine: std::marker::PhantomData, links }
    }

    /// Apply link `link` at joint values `q` to the frame `f`.
    fn advance(&self, f: &mut Frame, link: &PreparedLink<'_>, q: &[f64]) {
        if let Some(fixed) = &link.fixed {
            *f = f.then(fixed);
            return;
        }
        let (v, trig) = self.values(link, q);
        apply(f, link.kind, &v, &trig, &link.axis);
    }

    /// The link's field values and their (sin, cos) at `q`.
    fn values(&self, link: &PreparedLink, q: &[f64]) -> ([f64; MAX_FIELDS], [(f64, f64); MAX_FIELDS]) {
        let mut v = link.base;
        let mut trig = link.trig;
        for &(fi, j, c) in &link.joints {
            v[fi] += c * q[j];
        }
        for &(fi, f, c) in &link.smooth {
            v[fi] += c * f.eval(q);
        }
        for fi in link.joints.iter().map(|t| t.0).chain(link.smooth.iter().map(|t| t.0)) {
            if link.angle[fi] {
                trig[fi] = v[fi].sin_cos();
            }
        }
        (v, trig)
    }

    fn frame(&self, q: &[f64]) -> Frame {
        let mut f = Frame::identity();
        for l in &self.links {
            self.advance(&mut f, l, q);
        }
        f
    }

    /// Chain transform T_0n at the joint values `q` (chain order, mm and deg).
    pub fn transform(&self, q: &[f64]) -> Matrix4<f64> {
        self.frame(q).matrix()
    }

    pub fn pose(&self, q: &[f64]) -> Pose {
        self.frame(q).pose()
    }

    /// The pose and the tool's rotation matrix (its columns the tool x, y, z axes).
    pub fn pose_and_rotation(&self, q: &[f64]) -> (Pose, Matrix3<f64>) {
        let f = self.frame(q);
        (f.pose(), f.rotation())
    }
}

/// Chain transform T_0n for the full parameter vector and the joint values.
pub fn transform(machine: &Machine, params: &[f64], q: &[f64]) -> Matrix4<f64> {
    Chain::new(machine, params).transform(q)
}

/// Pose `[x y z i j k]` for the full parameter vector and the joint values.
pub fn pose(machine: &Machine, params: &[f64], q: &[f64]) -> Pose {
    Chain::new(machine, params).pose(q)
}

/// Direction of a joint's motion in the base frame at the zero pose, from the
/// nominal model (for compound5: Y -> +y, X -> +x).
pub fn joint_direction(machine: &Machine, joint: usize) -> Vector3<f64> {
    let p = machine.nominal();
    let mut q = vec![0.0; machine.joints.len()];
    q[joint] = 1.0;
    let a = pose(machine, &p, &q);
    q[joint] = -1.0;
    let b = pose(machine, &p, &q);
    Vector3::new(a[0] - b[0], a[1] - b[1], a[2] - b[2]).normalize()
}

/// Maps the machine's parameters to the columns of a Jacobian: `columns[p]` is the
/// column of parameter `p`, or `None` when it is held fixed.
#[derive(Debug, Clone)]
pub struct Columns {
    pub of_param: Vec<Option<usize>>,
    pub count: usize,
    /// Per link, the fields that carry free parameters: (field index, [(column,
    /// coefficient in the field's internal unit per parameter unit)], [(column, f,
    /// unit factor)] for the coefficients that are functions of the joints).
    active: Vec<Vec<ActiveField>>,
}

impl Columns {
    pub fn new(machine: &Machine, free: &[usize]) -> Columns {
        let mut of_param = vec![None; machine.params.len()];
        for (c, &p) in free.iter().enumerate() {
            of_param[p] = Some(c);
        }
        let active = machine
            .links
            .iter()
            .map(|link| {
                link.fields()
                    .enumerate()
                    .filter_map(|(fi, (_, field))| {
                        // angle fields are in degrees in the file, radians in the matrices
                        let scale = if link.kind.is_angle(fi) { DEG } else { 1.0 };
                        let cols: Vec<(usize, f64)> =
                            field.params.iter().filter_map(|&(p, c)| of_param[p].map(|col| (col, c * scale))).collect();
                        let smooth: Vec<(usize, crate::machine::expr::Node, f64)> = field
                            .smooth
                            .iter()
                            .filter_map(|(p, f)| p.and_then(|p| of_param[p]).map(|col| (col, f.clone(), scale)))
                            .collect();
                        (!cols.is_empty() || !smooth.is_empty()).then_some((fi, cols, smooth))
                    })
                    .collect()
            })
            .collect();
        Columns { of_param, count: free.len(), active }
    }
}

type ActiveField = (usize, Vec<(usize, f64)>, Vec<(usize, crate::machine::expr::Node, f64)>);

/// How a small change of one link field moves the end of the chain: a translation
/// along an axis, or a rotation about an axis through a point (all in the base frame).
enum Motion {
    Translate(Vector3<f64>),
    Rotate(Vector3<f64>, Vector3<f64>),
}

/// How field `fi` of a URDF joint moves what follows, given the frame `before` the
/// link and the frame after its origin (with the yaw's sine and cosine): the
/// translations along the axes before; yaw about z before, pitch about y after the
/// yaw, roll about x after the pitch, all through the new origin; the motion about or
/// along the axis of the origin frame.
fn urdf_motion(before: &Frame, origin: Option<&(Frame, (f64, f64))>, fi: usize, axis: &Axis) -> Motion {
    let Some((o, (s, c))) = origin else { return Motion::Translate(Vector3::zeros()) };
    match fi {
        0 => Motion::Translate(before.x),
        1 => Motion::Translate(before.y),
        2 => Motion::Translate(before.z),
        3 => Motion::Rotate(o.x, o.o),
        4 => Motion::Rotate(before.y * *c - before.x * *s, o.o),
        5 => Motion::Rotate(before.z, o.o),
        _ => match axis.motion {
            UrdfMotion::Revolute => Motion::Rotate(o.along(&axis.dir), o.o),
            UrdfMotion::Prismatic => Motion::Translate(o.along(&axis.dir)),
            UrdfMotion::Fixed => Motion::Translate(Vector3::zeros()),
        },
    }
}

/// Pose and its Jacobian with respect to the free parameters, written row-major into
/// `jac` (6 rows, `cols.count` columns), in the parameters' units (mm, deg).
///
/// The derivative of each link matrix with respect to each field, carried through the
/// rest of the chain, is a translation or a rotation of everything after it:
/// D-H `Rot(z,theta) Trans(z,d) Trans(x,a) Rot(x,alpha)`: theta rotates about z of the
/// frame before the link, d translates along it, a translates along x of the frame
/// after the link, alpha rotates about that x through the link's end; H-M
/// `Trans(z,d) Rot(x,alpha) Rot(y,beta)`: d along z before, alpha about x before
/// (through the end origin), beta about y after. With p and z the TCP position and
/// tool axis, a rotation about u through c gives (u x (p - c), u x z), a translation
/// along u gives (u, 0). One forward pass, no suffix products, no matrix derivatives.
pub fn pose_and_jacobian(machine: &Machine, params: &[f64], q: &[f64], cols: &Columns, jac: &mut [f64]) -> Pose {
    Chain::new(machine, params).pose_and_jacobian(q, cols, jac)
}

impl Chain<'_> {
    /// Pose and Jacobian at `q`; see [`pose_and_jacobian`].
    pub fn pose_and_jacobian(&self, q: &[f64], cols: &Columns, jac: &mut [f64]) -> Pose {
        self.jacobian(q, cols, jac, false).0
    }

    /// Pose, tool rotation and Jacobian with the angular velocity of the tool (base
    /// frame, rad per parameter unit) in rows 3..6 in place of the axis' derivative:
    /// what a measured orientation (a 6-DoF probe) is fitted with.
    pub fn pose_and_angular_jacobian(&self, q: &[f64], cols: &Columns, jac: &mut [f64]) -> (Pose, Matrix3<f64>) {
        self.jacobian(q, cols, jac, true)
    }

    fn jacobian(&self, q: &[f64], cols: &Columns, jac: &mut [f64], angular: bool) -> (Pose, Matrix3<f64>) {
        let m = cols.count;
        debug_assert_eq!(jac.len(), 6 * m);
        jac.iter_mut().for_each(|x| *x = 0.0);

        // A rotation about u through c moves the TCP by u x (p - c) = u x p - u x c,
        // and p is known only at the end of the chain; so the forward pass sums, per
        // column, a = sum(s u) over rotations and b = sum(s t) - sum(s u x c) over
        // translations t and rotations, and the end gives dp = a x p + b, dz = a x z.
        // a lives in the axis rows of `jac` and b in the position rows meanwhile.
        let mut f = Frame::identity();
        for (k, prepared) in self.links.iter().enumerate() {
            let before = f;
            self.advance(&mut f, prepared, q);
            // a URDF joint's origin frame, between its origin and its motion
            let origin = (prepared.kind == Kind::Urdf && !cols.active[k].is_empty()).then(|| {
                let (v, trig) = self.values(prepared, q);
                let mut o = before;
                o.apply_origin([v[0], v[1], v[2]], trig[3], trig[4], trig[5]);
                (o, trig[5])
            });
            for (fi, cols, smooth) in &cols.active[k] {
                let motion = match (prepared.kind, fi) {
                    (Kind::Urdf, _) => urdf_motion(&before, origin.as_ref(), *fi, &prepared.axis),
                    (Kind::Dh, 0) => Motion::Rotate(before.z, before.o),
                    (Kind::Dh, 1) => Motion::Translate(before.z),
                    (Kind::Dh, 2) => Motion::Translate(f.x),
                    (Kind::Dh, _) => Motion::Rotate(f.x, f.o),
                    (Kind::Hm, 0) => Motion::Translate(before.z),
                    (Kind::Hm, 1) => Motion::Rotate(before.x, f.o),
                    (Kind::Hm, _) => Motion::Rotate(f.y, f.o),
                    // Rot(x,alpha) about x before, through its origin; Trans(x,a) along
                    // it; theta and d about and along z after (through the end)
                    (Kind::Mdh, 0) => Motion::Rotate(before.x, before.o),
                    (Kind::Mdh, 1) => Motion::Translate(before.x),
                    (Kind::Mdh, 2) => Motion::Rotate(f.z, f.o),
                    (Kind::Mdh, _) => Motion::Translate(f.z),
                    (Kind::Frame, 0) => Motion::Translate(before.x),
                    (Kind::Frame, 1) => Motion::Translate(before.y),
                    (Kind::Frame, 2) => Motion::Translate(before.z),
                    // the rotations turn about the new origin: rx about x before, ry
                    // about y after Rot(x,rx), rz about z after
                    (Kind::Frame, 3) => Motion::Rotate(before.x, f.o),
                    (Kind::Frame, 4) => {
                        let (s, c) = self.values(prepared, q).1[3];
                        Motion::Rotate(before.y * c + before.z * s, f.o)
                    }
                    (Kind::Frame, _) => Motion::Rotate(f.z, f.o),
                };
                let (a, b) = match motion {
                    Motion::Translate(t) => (Vector3::zeros(), t),
                    Motion::Rotate(u, c) => (u, -u.cross(&c)),
                };
                let coefficients = cols.iter().copied().chain(smooth.iter().map(|(col, f, u)| (*col, u * f.eval(q))));
                for (col, s) in coefficients {
                    for r in 0..3 {
                        jac[r * m + col] += s * b[r];
                        jac[(3 + r) * m + col] += s * a[r];
                    }
                }
            }
        }
        let pose = f.pose();
        let (p, z) = (f.o, f.z);
        for col in 0..m {
            let a = Vector3::new(jac[3 * m + col], jac[4 * m + col], jac[5 * m + col]);
            let dp = a.cross(&p);
            let dz = a.cross(&z);
            for r in 0..3 {
                jac[r * m + col] += dp[r];
                if !angular {
                    jac[(3 + r) * m + col] = dz[r];
                }
            }
        }
        (pose, f.rotation())
    }
}

#[cfg(test)]
mod tests;
