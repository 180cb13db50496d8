//! The distributions meta's tests and alarms are set from: chi-square, F, normal and
//! Student t, their tails and quantiles. Tails are computed directly (not as one minus
//! the lower probability), so that the quantiles at a family-wise error of 0.001 over
//! hundreds of poses (tail 1e-6) are exact to many digits.
//!
//! ln Gamma by Lanczos (g = 7, 9 terms), the regularized incomplete gamma and beta
//! functions by series and continued fractions (Numerical Recipes, 3rd ed., 6.2, 6.4).

const EPS: f64 = 1e-15;

/// ln Gamma(x), x > 0.
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularized lower and upper incomplete gamma (P(a, x), Q(a, x)).
fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if !(x > 0.0) {
        return (0.0, 1.0);
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        // series
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * EPS {
                break;
            }
        }
        let p = (sum.ln() - x + a * x.ln() - gln).exp();
        (p, 1.0 - p)
    } else {
        // continued fraction (modified Lentz)
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < EPS {
                break;
            }
        }
        let q = (-x + a * x.ln() - gln).exp() * h;
        (1.0 - q, q)
    }
}

/// P(X > x) for X chi-square with `k` degrees of freedom.
pub fn chi2_sf(x: f64, k: f64) -> f64 {
    gamma_pq(0.5 * k, 0.5 * x).1
}

pub fn chi2_cdf(x: f64, k: f64) -> f64 {
    gamma_pq(0.5 * k, 0.5 * x).0
}

/// Regularized incomplete beta I_x(a, b).
pub fn beta_inc(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_cf(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_cf(b, a, 1.0 - x) / b
    }
}

fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let tiny = 1e-300;
    let nonzero = |v: f64| if v.abs() < tiny { tiny } else { v };
    // one term of the modified Lentz evaluation: c and d updated, the factor of h
    let term = |aa: f64, c: &mut f64, d: &mut f64| -> f64 {
        *d = 1.0 / nonzero(1.0 + aa * *d);
        *c = nonzero(1.0 + aa / *c);
        *d * *c
    };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / nonzero(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..10_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        // the even and the odd term of the fraction
        h *= term(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = term(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), &mut c, &mut d);
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// P(X > x) for X ~ F(d1, d2), computed from the small side of the beta function.
pub fn f_sf(x: f64, d1: f64, d2: f64) -> f64 {
    if !(x > 0.0) {
        return 1.0;
    }
    // P(X > x) = I_{d2/(d2 + d1 x)}(d2/2, d1/2)
    beta_inc(0.5 * d2, 0.5 * d1, d2 / (d2 + d1 * x))
}

/// P(|T| > t) for T ~ Student t with `nu` degrees of freedom.
pub fn t_sf2(t: f64, nu: f64) -> f64 {
    beta_inc(0.5 * nu, 0.5, nu / (nu + t * t))
}

/// P(Z > z) for Z standard normal.
pub fn normal_sf(z: f64) -> f64 {
    if z >= 0.0 { 0.5 * gamma_pq(0.5, 0.5 * z * z).1 } else { 1.0 - normal_sf(-z) }
}

/// The x at which a decreasing tail function `sf` equals `p` (0 < p < 1), by
/// bisection in a bracket found by doubling from `start`.
fn tail_quantile(p: f64, sf: impl Fn(f64) -> f64, lower: f64, start: f64) -> f64 {
    if !(p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    let (mut lo, mut hi) = (lower, start);
    while sf(hi) > p {
        lo = hi;
        hi *= 2.0;
        if hi > 1e300 {
            return f64::INFINITY;
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sf(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-14 * hi.abs().max(1e-300) {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The x with P(X > x) = `p` for X chi-square with `k` degrees of freedom.
pub fn chi2_isf(p: f64, k: f64) -> f64 {
    tail_quantile(p, |x| chi2_sf(x, k), 0.0, k.max(1.0))
}

/// The x with P(X > x) = `p` for X ~ F(d1, d2).
pub fn f_isf(p: f64, d1: f64, d2: f64) -> f64 {
    tail_quantile(p, |x| f_sf(x, d1, d2), 0.0, 1.0)
}

/// The z with P(Z > z) = `p` for Z standard normal.
pub fn normal_isf(p: f64) -> f64 {
    if p > 0.5 {
        return -normal_isf(1.0 - p);
    }
    tail_quantile(p, normal_sf, 0.0, 1.0)
}

/// The t with P(|T| > t) = `p` for T ~ Student t with `nu` degrees of freedom.
pub fn t_isf2(p: f64, nu: f64) -> f64 {
    tail_quantile(p, |t| t_sf2(t, nu), 0.0, 1.0)
}

/// The `p` quantile of sorted values, linear between order statistics (NaN when empty).
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => {
            let at = p.clamp(0.0, 1.0) * (n - 1) as f64;
            let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
            sorted[lo] + (sorted[hi] - sorted[lo]) * (at - lo as f64)
        }
    }
}

/// Every combination of `levels` evenly spaced values per stroke, both ends
/// included, the first stroke varying fastest.
pub fn grid(strokes: &[(f64, f64)], levels: usize) -> Vec<Vec<f64>> {
    let levels = levels.max(2);
    (0..levels.pow(strokes.len() as u32))
        .map(|g| {
            let mut c = g;
            strokes
                .iter()
                .map(|&(lo, hi)| {
                    let v = lo + (hi - lo) * (c % levels) as f64 / (levels - 1) as f64;
                    c /= levels;
                    v
                })
                .collect()
        })
        .collect()
}

/// `n` points of the Halton sequence (bases 2, 3, 5, ...) scaled into `strokes`,
/// skipping the first `skip` (a seed's offset).
pub fn halton(strokes: &[(f64, f64)], n: usize, skip: usize) -> Vec<Vec<f64>> {
    const PRIMES: [u64; 12] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37];
    let radical = |mut i: u64, b: u64| {
        let (mut f, mut r) = (1.0, 0.0);
        while i > 0 {
            f /= b as f64;
            r += f * (i % b) as f64;
            i /= b;
        }
        r
    };
    (0..n)
        .map(|k| {
            strokes
                .iter()
                .enumerate()
                .map(|(d, &(lo, hi))| lo + (hi - lo) * radical((k + skip + 1) as u64, PRIMES[d % PRIMES.len()]))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{ChiSquared, Distribution, FisherF};

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn quantiles_match_the_tables() {
        // chi2 with 6 dof from its closed form Q = exp(-x/2)(1 + x/2 + x^2/8); the rest
        // from the tables (scipy.stats: f.isf, norm.isf, t.isf, chi2.isf(0.01, 1))
        assert!(close(chi2_isf(0.05, 6.0), 12.591587243743977, 1e-10));
        assert!(close(chi2_isf(1e-3, 6.0), 22.457744484825323, 1e-10));
        assert!(close(chi2_isf(1e-5, 6.0), 33.107056816828994, 1e-9)); // closed form for even k
        assert!(close(chi2_isf(0.01, 1.0), 6.6348966010212145, 1e-10));
        assert!(close(f_isf(0.05, 6.0, 100.0), 2.1906, 1e-4));
        assert!(close(normal_isf(0.025), 1.959963984540054, 1e-10));
        assert!(close(t_isf2(0.05, 4.0), 2.7764451051977987, 1e-10));
        assert!(close(ln_gamma(10.0), (362880.0f64).ln(), 1e-14));
        assert!(close(normal_isf(0.9), -1.2815515655446004, 1e-10));
    }

    #[test]
    fn tails_are_what_samples_show() {
        // statistics measured, not assumed: 200,000 draws against each tail
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let n = 200_000;
        let chi = ChiSquared::new(6.0).unwrap();
        let q = chi2_isf(0.01, 6.0);
        let over = (0..n).filter(|_| chi.sample(&mut rng) > q).count() as f64 / n as f64;
        // binomial std of 1 % in 200,000 draws: 2.2e-4
        assert!((over - 0.01).abs() < 1e-3, "{over}");
        let f = FisherF::new(6.0, 50.0).unwrap();
        let q = f_isf(0.05, 6.0, 50.0);
        let over = (0..n).filter(|_| f.sample(&mut rng) > q).count() as f64 / n as f64;
        assert!((over - 0.05).abs() < 2e-3, "{over}");
    }
}
