//! The uncertainty of the corrected model's TCP position (GUM, first order): the
//! parameters' covariance carried through the chain's Jacobian at a configuration,
//! `V_p = J_p V_θ J_pᵀ`, and its expanded uncertainty. The building block of issue
//! 28's TCP uncertainty map; Monte Carlo (JCGM 101) is its check.

use crate::kinematics::{self, Columns};
use crate::machine::Machine;
use nalgebra::{DMatrix, Matrix3, SymmetricEigen};

/// The TCP position's covariance (mm²) at `q` for the parameters `params`, whose
/// free ones `free` have the covariance `cov` (their units: mm, deg).
pub fn position_covariance(
    machine: &Machine,
    params: &[f64],
    free: &[usize],
    cov: &DMatrix<f64>,
    q: &[f64],
) -> Matrix3<f64> {
    let cols = Columns::new(machine, free);
    let mut jac = vec![0.0; 6 * cols.count];
    kinematics::pose_and_jacobian(machine, params, q, &cols, &mut jac);
    let j = DMatrix::from_row_slice(3, cols.count, &jac[..3 * cols.count]);
    let v = &j * cov * j.transpose();
    Matrix3::from_fn(|r, c| v[(r, c)])
}

/// The expanded uncertainty (coverage factor `k`) of the position along its worst
/// direction: `k` times the square root of the covariance's largest eigenvalue (mm).
pub fn expanded_worst(cov: &Matrix3<f64>, k: f64) -> f64 {
    let e = SymmetricEigen::new(*cov);
    k * e.eigenvalues.iter().copied().fold(0.0_f64, f64::max).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Chain;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn the_propagated_covariance_is_what_monte_carlo_draws_of_the_parameters_give() {
        let m = crate::machine::builtin::builtin("compound5").unwrap().unwrap();
        let p = m.nominal();
        let free = m.identified();
        let n = free.len();
        // a covariance with correlations: L L' with L lower triangular, small enough
        // for the chain to be linear over it (0.01 mm, 0.001 deg)
        let mut l = DMatrix::<f64>::zeros(n, n);
        for r in 0..n {
            for c in 0..=r {
                let scale = if m.params[free[r]].unit == crate::machine::Unit::Deg { 1e-3 } else { 1e-2 };
                l[(r, c)] = scale * if r == c { 1.0 } else { 0.3 };
            }
        }
        let cov = &l * l.transpose();
        let q = [-300.0, -150.0, -100.0, 5.0, -4.0];
        let v = position_covariance(&m, &p, &free, &cov, &q);
        let draws = 20_000;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(28);
        let mut samples = Vec::with_capacity(draws);
        for _ in 0..draws {
            let z: Vec<f64> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
            let d = &l * nalgebra::DVector::from_vec(z);
            let mut pp = p.clone();
            for (k, &i) in free.iter().enumerate() {
                pp[i] += d[k];
            }
            let pose = Chain::new(&m, &pp).pose(&q);
            samples.push([pose[0], pose[1], pose[2]]);
        }
        let mean: [f64; 3] = std::array::from_fn(|a| samples.iter().map(|s| s[a]).sum::<f64>() / draws as f64);
        for r in 0..3 {
            for c in 0..3 {
                let mc = samples.iter().map(|s| (s[r] - mean[r]) * (s[c] - mean[c])).sum::<f64>() / (draws - 1) as f64;
                // the sample covariance's standard error is about sqrt(2 / draws) of the
                // scale: 1 % at 20,000 draws; 5 % of the diagonal's scale is 5 of them
                let scale = (v[(r, r)] * v[(c, c)]).sqrt();
                assert!((mc - v[(r, c)]).abs() < 0.05 * scale, "V[{r},{c}] = {} against Monte Carlo {mc}", v[(r, c)]);
            }
        }
        let u = expanded_worst(&v, 2.0);
        assert!(u > 0.0 && u * u / 4.0 <= v.trace() + 1e-18);
    }
}
