//! The inputs of an uncertainty budget (GUM, JCGM 100), as plain numbers: a laser
//! tracker's maximum permissible error turned into each point's covariance, the air's
//! refractive index from the recorded weather, the thermal expansion to the 20 °C of
//! ISO 1, and the combination of the entries. Formulas and their sources:
//! `../shared/reference/controllers-and-uncertainty.md` section 2.

use nalgebra::{Matrix3, Vector3};

/// How a bound becomes a standard uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    /// A bound ±a with every value inside equally likely: u = a / √3 (the default for
    /// an MPE, more cautious than "typical results are half the MPE").
    Rectangular,
    /// A bound ±a most likely near 0: u = a / √6.
    Triangular,
    /// A certificate's expanded uncertainty with its coverage factor: u = U / k.
    Normal { k: f64 },
}

impl Distribution {
    /// The standard uncertainty of the bound (or expanded uncertainty) `a`.
    pub fn standard(self, a: f64) -> f64 {
        match self {
            Distribution::Rectangular => a / 3f64.sqrt(),
            Distribution::Triangular => a / 6f64.sqrt(),
            Distribution::Normal { k } => a / k,
        }
    }
}

/// A tracker's MPE, A + B L per ASME B89.4.19 / ISO 10360-10: along the beam (the
/// distance meter) and across it (the angle encoders), in µm and µm per m of range.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackerMpe {
    pub distance_um: f64,
    pub distance_um_per_m: f64,
    pub transverse_um: f64,
    pub transverse_um_per_m: f64,
    pub distribution: Distribution,
}

impl TrackerMpe {
    /// The covariance (mm²) of a point at `point` measured from a tracker at `tracker`
    /// (mm, one frame): `σ_r² r̂r̂ᵀ + σ_t² (I - r̂r̂ᵀ)`, each σ the MPE at that range made
    /// a standard uncertainty.
    pub fn point_covariance(&self, point: &Vector3<f64>, tracker: &Vector3<f64>) -> Matrix3<f64> {
        let d = point - tracker;
        let range_m = d.norm() / 1000.0;
        let sr = self.distribution.standard(self.distance_um + self.distance_um_per_m * range_m) / 1000.0;
        let st = self.distribution.standard(self.transverse_um + self.transverse_um_per_m * range_m) / 1000.0;
        let r = if d.norm() > 0.0 { d / d.norm() } else { Vector3::z() };
        let along = r * r.transpose();
        along * (sr * sr) + (Matrix3::identity() - along) * (st * st)
    }
}

/// The refractive index of air (NIST's shop-floor formula, Engineering Metrology
/// Toolbox): pressure in kPa, temperature in °C, relative humidity in %.
pub fn air_index(pressure_kpa: f64, temperature_c: f64, humidity_pct: f64) -> f64 {
    1.0 + 7.86e-4 * pressure_kpa / (273.0 + temperature_c) - 1.5e-11 * humidity_pct * (temperature_c.powi(2) + 160.0)
}

/// The thermal correction of a length to 20 °C and its standard uncertainty (both in
/// the length's unit): the correction is `-L α (T - 20)`; its uncertainty combines
/// the temperature's (`u_t`, K) and the coefficient's (`u_alpha`, 1/K).
pub fn thermal(length: f64, alpha: f64, u_alpha: f64, temperature_c: f64, u_t: f64) -> (f64, f64) {
    let dt = temperature_c - 20.0;
    let correction = -length * alpha * dt;
    let u = ((length * alpha * u_t).powi(2) + (length * dt * u_alpha).powi(2)).sqrt();
    (correction, u)
}

/// The combined standard uncertainty of uncorrelated contributions `c_i u(x_i)`.
pub fn combined(contributions: &[f64]) -> f64 {
    contributions.iter().map(|c| c * c).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_points_covariance_is_the_distance_terms_along_the_beam_and_the_transverse_across() {
        // Leica AT500 (ISO 10360-10 Annex D): ±10 µm + 0.3 µm/m, ±15 µm + 6 µm/m
        let mpe = TrackerMpe {
            distance_um: 10.0,
            distance_um_per_m: 0.3,
            transverse_um: 15.0,
            transverse_um_per_m: 6.0,
            distribution: Distribution::Rectangular,
        };
        let tracker = Vector3::new(100.0, -200.0, 50.0);
        let beam = Vector3::new(3.0, 4.0, 12.0) / 13.0;
        let point = tracker + beam * 5000.0; // 5 m away
        let c = mpe.point_covariance(&point, &tracker);
        let sr = (10.0 + 0.3 * 5.0) / 3f64.sqrt() / 1000.0;
        let st = (15.0 + 6.0 * 5.0) / 3f64.sqrt() / 1000.0;
        assert!(((beam.transpose() * c * beam)[0] - sr * sr).abs() < 1e-15);
        let across = beam.cross(&Vector3::x()).normalize();
        assert!(((across.transpose() * c * across)[0] - st * st).abs() < 1e-15);
        assert!((c.trace() - (sr * sr + 2.0 * st * st)).abs() < 1e-15);
        assert!((c - c.transpose()).abs().max() < 1e-18);
    }

    #[test]
    fn the_air_index_has_the_shop_floor_sensitivities() {
        // n - 1 about 2.71e-4 in standard air; -0.93 ppm/K, +0.27 ppm/hPa,
        // -0.008 ppm/%RH (the reference's figures)
        let n = air_index(101.325, 20.0, 50.0);
        assert!((n - 1.0 - 2.714e-4).abs() < 1e-6, "{n}");
        // the temperature's in dry air (humidity adds -0.03 ppm/K at 50 %)
        let per_k = (air_index(101.325, 20.5, 0.0) - air_index(101.325, 19.5, 0.0)) * 1e6;
        let per_hpa = (air_index(101.375, 20.0, 50.0) - air_index(101.275, 20.0, 50.0)) * 1e6;
        let per_rh = (air_index(101.325, 20.0, 51.0) - air_index(101.325, 20.0, 49.0)) / 2.0 * 1e6;
        assert!((per_k + 0.93).abs() < 0.02, "{per_k}");
        assert!((per_hpa - 0.27).abs() < 0.01, "{per_hpa}");
        assert!((per_rh + 0.008).abs() < 0.001, "{per_rh}");
    }

    #[test]
    fn thermal_correction_and_its_uncertainty_are_the_closed_forms() {
        // 1 m of steel (11.5e-6/K, ±10 % rectangular) at 23 °C read to 0.2 K
        let u_alpha = Distribution::Rectangular.standard(1.15e-6);
        let (c, u) = thermal(1000.0, 11.5e-6, u_alpha, 23.0, 0.2);
        assert!((c + 0.0345).abs() < 1e-12);
        let expect = ((1000.0 * 11.5e-6 * 0.2f64).powi(2) + (1000.0 * 3.0 * u_alpha).powi(2)).sqrt();
        assert!((u - expect).abs() < 1e-15);
        assert_eq!(combined(&[3.0, 4.0]), 5.0);
        assert_eq!(Distribution::Normal { k: 2.0 }.standard(5.0), 2.5);
        assert!((Distribution::Triangular.standard(6f64.sqrt()) - 1.0).abs() < 1e-15);
    }
}
