//! Forward kinematics of a machine definition and its analytic Jacobian.
//!
//! The pose is `[x y z i j k]`: the TCP position and the tool axis (the z axis of the
//! last frame). The Jacobian with respect to the parameters is assembled from the
//! derivative of each link matrix with respect to each of its fields, times the
//! coefficients with which the parameters enter that field:
//! `dT/dp = sum over fields f of (df/dp) * T_0..k-1 (dA_k/df) T_k+1..n`.
//! Only two columns of the suffix products are needed (the position and the z axis),
//! so the cost is one pass forward and one pass backward over the chain.

use crate::machine::{Field, LinkKind, Machine, Unit};
use nalgebra::{Matrix4, Vector4};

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

/// Derivatives of the D-H matrix with respect to theta, d, a, alpha (radians, mm).
fn dh_derivatives(theta: f64, _d: f64, a: f64, alpha: f64) -> [Matrix4<f64>; 4] {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    let z = 0.0;
    let d_theta = Matrix4::new(
        -st,
        -ct * ca,
        ct * sa,
        -a * st, //
        ct,
        -st * ca,
        st * sa,
        a * ct, //
        z,
        z,
        z,
        z, //
        z,
        z,
        z,
        z,
    );
    let mut d_d = Matrix4::zeros();
    d_d[(2, 3)] = 1.0;
    let mut d_a = Matrix4::zeros();
    d_a[(0, 3)] = ct;
    d_a[(1, 3)] = st;
    let d_alpha = Matrix4::new(
        z,
        st * sa,
        st * ca,
        z, //
        z,
        -ct * sa,
        -ct * ca,
        z, //
        z,
        ca,
        -sa,
        z, //
        z,
        z,
        z,
        z,
    );
    [d_theta, d_d, d_a, d_alpha]
}

/// Derivatives of the H-M matrix with respect to d, alpha, beta.
fn hm_derivatives(_d: f64, alpha: f64, beta: f64) -> [Matrix4<f64>; 3] {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let z = 0.0;
    let mut d_d = Matrix4::zeros();
    d_d[(2, 3)] = 1.0;
    let d_alpha = Matrix4::new(
        z,
        z,
        z,
        z, //
        ca * sb,
        -sa,
        -ca * cb,
        z, //
        sa * sb,
        ca,
        -sa * cb,
        z, //
        z,
        z,
        z,
        z,
    );
    let d_beta = Matrix4::new(
        -sb,
        z,
        cb,
        z, //
        sa * cb,
        z,
        sa * sb,
        z, //
        -ca * cb,
        z,
        -ca * sb,
        z, //
        z,
        z,
        z,
        z,
    );
    [d_d, d_alpha, d_beta]
}

/// Field values of one link, converted to radians and millimetres, in the order of
/// [`dh_derivatives`] / [`hm_derivatives`].
fn link_values(kind: &LinkKind, params: &[f64], q: &[f64]) -> ([f64; 4], usize) {
    let v = |f: &Field| f.value(params, q);
    match kind {
        LinkKind::Dh { theta, d, a, alpha } => ([v(theta) * DEG, v(d), v(a), v(alpha) * DEG], 4),
        LinkKind::Hm { d, alpha, beta } => ([v(d), v(alpha) * DEG, v(beta) * DEG, 0.0], 3),
    }
}

fn link_matrix(kind: &LinkKind, vals: &[f64; 4]) -> Matrix4<f64> {
    match kind {
        LinkKind::Dh { .. } => dh(vals[0], vals[1], vals[2], vals[3]),
        LinkKind::Hm { .. } => hm(vals[0], vals[1], vals[2]),
    }
}

/// Chain transform T_0n for the full parameter vector and the joint values.
pub fn transform(machine: &Machine, params: &[f64], q: &[f64]) -> Matrix4<f64> {
    let mut t = Matrix4::identity();
    for link in &machine.links {
        let (vals, _) = link_values(&link.kind, params, q);
        t *= link_matrix(&link.kind, &vals);
    }
    t
}

/// Pose `[x y z i j k]` for the full parameter vector and the joint values.
pub fn pose(machine: &Machine, params: &[f64], q: &[f64]) -> Pose {
    pose_of(&transform(machine, params, q))
}

pub fn pose_of(t: &Matrix4<f64>) -> Pose {
    [t[(0, 3)], t[(1, 3)], t[(2, 3)], t[(0, 2)], t[(1, 2)], t[(2, 2)]]
}

/// Maps the machine's parameters to the columns of a Jacobian: `columns[p]` is the
/// column of parameter `p`, or `None` when it is held fixed.
#[derive(Debug, Clone)]
pub struct Columns {
    pub of_param: Vec<Option<usize>>,
    pub count: usize,
}

impl Columns {
    pub fn new(n_params: usize, free: &[usize]) -> Columns {
        let mut of_param = vec![None; n_params];
        for (c, &p) in free.iter().enumerate() {
            of_param[p] = Some(c);
        }
        Columns { of_param, count: free.len() }
    }
}

/// Pose and its Jacobian with respect to the free parameters, written row-major into
/// `jac` (6 rows, `cols.count` columns), in the parameters' units (mm, deg).
pub fn pose_and_jacobian(machine: &Machine, params: &[f64], q: &[f64], cols: &Columns, jac: &mut [f64]) -> Pose {
    let m = cols.count;
    debug_assert_eq!(jac.len(), 6 * m);
    jac.iter_mut().for_each(|x| *x = 0.0);
    let n = machine.links.len();

    // Forward pass: link matrices and prefix products P_k = A_0 .. A_{k-1}.
    let mut vals = Vec::with_capacity(n);
    let mut mats = Vec::with_capacity(n);
    let mut prefix = Vec::with_capacity(n + 1);
    let mut t = Matrix4::identity();
    for link in &machine.links {
        let (v, _) = link_values(&link.kind, params, q);
        let a = link_matrix(&link.kind, &v);
        prefix.push(t);
        t *= a;
        vals.push(v);
        mats.push(a);
    }
    let pose = pose_of(&t);

    // Backward pass: the position column (s3) and z column (s2) of the suffix
    // product S_k = A_{k+1} .. A_n.
    let mut s3 = Vector4::new(0.0, 0.0, 0.0, 1.0);
    let mut s2 = Vector4::new(0.0, 0.0, 1.0, 0.0);
    for k in (0..n).rev() {
        let link = &machine.links[k];
        let fields = link.fields();
        let derivs: Vec<Matrix4<f64>> = match &link.kind {
            LinkKind::Dh { .. } => dh_derivatives(vals[k][0], vals[k][1], vals[k][2], vals[k][3]).to_vec(),
            LinkKind::Hm { .. } => hm_derivatives(vals[k][0], vals[k][1], vals[k][2]).to_vec(),
        };
        for ((fname, field), dmat) in fields.iter().zip(derivs.iter()) {
            let free: Vec<(usize, f64)> =
                field.params.iter().filter_map(|&(p, c)| cols.of_param[p].map(|col| (col, c))).collect();
            if free.is_empty() {
                continue;
            }
            let dpos = prefix[k] * (dmat * s3);
            let dax = prefix[k] * (dmat * s2);
            let g = [dpos[0], dpos[1], dpos[2], dax[0], dax[1], dax[2]];
            // angle fields are in degrees in the file, radians in the matrices
            let unit_scale = if field_unit(fname) == Unit::Deg { DEG } else { 1.0 };
            for (col, c) in free {
                let s = c * unit_scale;
                for r in 0..6 {
                    jac[r * m + col] += s * g[r];
                }
            }
        }
        s3 = mats[k] * s3;
        s2 = mats[k] * s2;
    }
    pose
}

/// Unit of a link field by its name.
pub fn field_unit(name: &str) -> Unit {
    match name {
        "theta" | "alpha" | "beta" => Unit::Deg,
        _ => Unit::Mm,
    }
}

#[cfg(test)]
mod tests;
