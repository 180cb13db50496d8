//! Rotations as rotation vectors: the exponential and logarithm of SO(3) and the
//! inverse left Jacobian that carries a small rotation of the model into a change of
//! the rotation-vector residual `log(R_model' R_measured)`.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// The rotation matrix of a rotation vector (rad).
pub fn exp(v: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::new(*v).into_inner()
}

/// The rotation vector (rad, angle in [0, pi]) of a rotation matrix. The angle comes
/// from atan2 of the skew and symmetric parts, accurate to the ulp from 0 to pi (an
/// arccos of the trace loses half the digits of a small angle); near pi the axis comes
/// from the symmetric part, its sign from the skew part.
pub fn log(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = 0.5 * Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    let c = 0.5 * (r.trace() - 1.0);
    let sn = s.norm();
    let t = sn.atan2(c);
    if t < 1e-8 {
        // t / sin t = 1 + t^2 / 6: 1 to the ulp here
        return s;
    }
    if c > -0.9 {
        return s * (t / sn);
    }
    // near pi: (R + R') / 2 - cos t I = (1 - cos t) a a'
    let b = (0.5 * (r + r.transpose()) - Matrix3::identity() * c) / (1.0 - c);
    let k = (0..3).max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)])).unwrap_or(0);
    let mut a = b.column(k).into_owned() / b[(k, k)].max(f64::MIN_POSITIVE).sqrt();
    a /= a.norm().max(f64::MIN_POSITIVE);
    if a.dot(&s) < 0.0 {
        a = -a;
    }
    a * t
}

fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `J_l(phi)^-1`: `log(exp(-[v]) exp([phi])) = phi - J_l(phi)^-1 v` to first order in
/// v, so a model rotation turned by a small `w` (base frame) changes the residual
/// `log(R' Y)` by `-J_l^-1 R' w`.
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = hat(phi);
    // 1/t^2 - (1 + cos t) / (2 t sin t), with its series near 0 (1/12 + t^2/720)
    let c = if t < 1e-4 { 1.0 / 12.0 + t * t / 720.0 } else { 1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin()) };
    Matrix3::identity() - 0.5 * k + c * k * k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_inverts_exp_up_to_near_pi() {
        for v in [
            Vector3::new(0.1, -0.2, 0.3),
            Vector3::new(1e-9, 0.0, 0.0),
            Vector3::new(2e-5, 1e-5, 0.0),
            Vector3::new(0.0, 3.1, 0.0),
            Vector3::new(1.5, -2.0, 1.9),
            Vector3::new(0.0, 0.0, std::f64::consts::PI - 1e-7),
        ] {
            assert!((log(&exp(&v)) - v).norm() < 1e-12 * v.norm().max(1e-3), "{v:?}: {:?}", log(&exp(&v)));
        }
    }

    #[test]
    fn left_jacobian_inverse_is_the_derivative_of_the_residual() {
        for phi in [Vector3::new(0.3, -0.5, 0.9), Vector3::new(2e-5, 1e-5, 0.0), Vector3::new(0.0, 0.0, 2.8)] {
            let y = exp(&phi);
            let ji = left_jacobian_inverse(&phi);
            for k in 0..3 {
                let h = 1e-6;
                let mut w = Vector3::zeros();
                w[k] = h;
                let plus = log(&(exp(&(-w)) * y));
                let minus = log(&(exp(&w) * y));
                let numeric = (plus - minus) / (2.0 * h);
                let analytic = -ji.column(k);
                assert!((numeric - analytic).norm() < 1e-7, "{phi:?} {k}: {numeric:?} vs {analytic:?}");
            }
        }
    }
}
