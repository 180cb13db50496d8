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

    /// A draw of the error the bound `a` stands for (Monte Carlo, JCGM 101 6.4): of
    /// mean 0 and standard deviation `standard(a)`.
    pub fn sample(self, a: f64, rng: &mut impl rand::Rng) -> f64 {
        match self {
            Distribution::Rectangular => a * rng.random_range(-1.0..=1.0),
            Distribution::Triangular => a * (rng.random::<f64>() - rng.random::<f64>()),
            Distribution::Normal { k } => a / k * rng.sample::<f64, _>(rand_distr::StandardNormal),
        }
    }

    /// How the bound is read, as the budget states it.
    pub fn describe(self) -> String {
        match self {
            Distribution::Rectangular => "rectangular (u = MPE / √3)".into(),
            Distribution::Triangular => "triangular (u = MPE / √6)".into(),
            Distribution::Normal { k } => format!("normal (u = U / {k})"),
        }
    }
}

/// A tracker's MPE, A + B L per ASME B89.4.19 / ISO 10360-10: along the beam (the
/// distance meter) and across it (the angle encoders), in µm and µm per m of range.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerMpe {
    pub distance_um: f64,
    pub distance_um_per_m: f64,
    pub transverse_um: f64,
    pub transverse_um_per_m: f64,
    /// How the MPE becomes a standard uncertainty (default: rectangular, MPE / √3).
    #[serde(default = "rectangular")]
    pub distribution: Distribution,
}

fn rectangular() -> Distribution {
    Distribution::Rectangular
}

impl TrackerMpe {
    /// Terms that can be right: each finite and at least 0, and one of the two
    /// constant terms above 0 (a covariance of zero weighs a point infinitely).
    pub fn check(&self) -> Result<(), String> {
        let terms = [self.distance_um, self.distance_um_per_m, self.transverse_um, self.transverse_um_per_m];
        if terms.iter().any(|t| !(t.is_finite() && *t >= 0.0)) || !(self.distance_um > 0.0 && self.transverse_um > 0.0)
        {
            return Err(format!(
                "mpe terms {terms:?}: each must be a number of µm (or µm/m) >= 0, and distance_um and transverse_um > 0"
            ));
        }
        if let Distribution::Normal { k } = self.distribution
            && !(k > 0.0 && k.is_finite())
        {
            return Err(format!("mpe distribution normal k = {k}: the coverage factor must be > 0"));
        }
        Ok(())
    }
}

/// The laser tracker of a session: its MPE, where it stood and the SMR's centring,
/// in the measurement's own coordinates and in the machine's base frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Instrument {
    pub mpe: TrackerMpe,
    /// The tracker's position in the measurement's coordinates (mm; its own origin
    /// unless the `[tracker]` table gives `position_mm`).
    pub position_tracker_mm: [f64; 3],
    /// The same in the base frame (mm), where the points' covariances are formed.
    pub position_base_mm: [f64; 3],
    /// The SMR's centring error bound (µm, same distribution as the MPE); None: not
    /// given, and the budget says so.
    pub smr_centring_um: Option<f64>,
}

/// The Type B entries' settings of the uncertainty budget (`[uncertainty]` in a
/// pipeline or a session's `dataset.toml`). The defaults are documented in
/// docs/uncertainty.md; each is a standard uncertainty unless named a bound.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BudgetSettings {
    /// The machine's expansion coefficient (1/K; steel 11.5e-6).
    pub alpha_per_k: f64,
    /// Its bound relative to itself (rectangular; ±10 %).
    pub alpha_bound_rel: f64,
    /// The machine temperature's standard uncertainty (K): the sensor, and the air
    /// temperature the log records standing for the machine's.
    pub temperature_u_k: f64,
    /// The machine's temperature (°C) where the session records none.
    pub temperature_c: Option<f64>,
    /// The weather station's standard uncertainties behind the tracker's refraction
    /// compensation: air temperature (K), pressure (hPa), humidity (%).
    pub air_temperature_u_k: f64,
    pub pressure_u_hpa: f64,
    pub humidity_u_pct: f64,
}

impl Default for BudgetSettings {
    fn default() -> Self {
        BudgetSettings {
            alpha_per_k: 11.5e-6,
            alpha_bound_rel: 0.1,
            temperature_u_k: 0.5,
            temperature_c: None,
            air_temperature_u_k: 0.2,
            pressure_u_hpa: 1.0,
            humidity_u_pct: 5.0,
        }
    }
}

impl BudgetSettings {
    pub fn check(&self) -> Result<(), String> {
        let v = [
            self.alpha_per_k,
            self.alpha_bound_rel,
            self.temperature_u_k,
            self.air_temperature_u_k,
            self.pressure_u_hpa,
            self.humidity_u_pct,
        ];
        if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(format!("{v:?}: every [uncertainty] value must be a number >= 0"));
        }
        if let Some(t) = self.temperature_c
            && !(-50.0..=100.0).contains(&t)
        {
            return Err(format!("temperature_c = {t}: a machine's temperature in °C, from -50 to 100"));
        }
        Ok(())
    }

    /// The standard uncertainty of the machine's relative expansion to 20 °C at
    /// `temperature_c`: the temperature's and the coefficient's (GUM, uncorrelated).
    pub fn expansion_u(&self, temperature_c: f64) -> f64 {
        let u_alpha = Distribution::Rectangular.standard(self.alpha_bound_rel * self.alpha_per_k);
        thermal(1.0, self.alpha_per_k, u_alpha, temperature_c, self.temperature_u_k).1
    }

    /// The standard uncertainty of the air's refractive index at the recorded weather
    /// (pressure hPa, temperature °C, humidity %), from the station's uncertainties:
    /// the relative error of every range the tracker measures.
    pub fn refraction_u(&self, pressure_hpa: f64, temperature_c: f64, humidity_pct: f64) -> f64 {
        let n = |p: f64, t: f64, h: f64| air_index(p / 10.0, t, h);
        let d = |f: &dyn Fn(f64) -> f64, x: f64, h: f64| (f(x + h) - f(x - h)) / (2.0 * h);
        let dt = d(&|t| n(pressure_hpa, t, humidity_pct), temperature_c, 0.1);
        let dp = d(&|p| n(p, temperature_c, humidity_pct), pressure_hpa, 0.1);
        let dh = d(&|h| n(pressure_hpa, temperature_c, h), humidity_pct, 0.1);
        combined(&[dt * self.air_temperature_u_k, dp * self.pressure_u_hpa, dh * self.humidity_u_pct])
    }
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

    /// A draw of the tracker's error at `point` (mm): along the beam from the distance
    /// term, across it from the transverse term in two perpendicular directions, each
    /// from the MPE's distribution; its covariance is [`Self::point_covariance`].
    pub fn sample_error(&self, point: &Vector3<f64>, tracker: &Vector3<f64>, rng: &mut impl rand::Rng) -> Vector3<f64> {
        let d = point - tracker;
        let range_m = d.norm() / 1000.0;
        let r = if d.norm() > 0.0 { d / d.norm() } else { Vector3::z() };
        // any vector not along the beam gives the two across it
        let other = if r.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let a = r.cross(&other).normalize();
        let b = r.cross(&a);
        let along = self.distribution.sample(self.distance_um + self.distance_um_per_m * range_m, rng);
        let across = self.transverse_um + self.transverse_um_per_m * range_m;
        let (ta, tb) = (self.distribution.sample(across, rng), self.distribution.sample(across, rng));
        (r * along + a * ta + b * tb) / 1000.0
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
    fn a_drawn_tracker_error_has_the_covariance_the_budget_states() {
        use rand::SeedableRng;
        let point = Vector3::new(1200.0, -400.0, 300.0);
        let tracker = Vector3::new(-500.0, 800.0, 0.0);
        for distribution in [Distribution::Rectangular, Distribution::Triangular, Distribution::Normal { k: 2.0 }] {
            let mpe = TrackerMpe {
                distance_um: 15.0,
                distance_um_per_m: 6.0,
                transverse_um: 25.0,
                transverse_um_per_m: 8.0,
                distribution,
            };
            let expected = mpe.point_covariance(&point, &tracker);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
            let n = 200_000;
            let mut cov = Matrix3::zeros();
            for _ in 0..n {
                let e = mpe.sample_error(&point, &tracker, &mut rng);
                cov += e * e.transpose();
            }
            cov /= n as f64;
            // the sample covariance's error is about sqrt(2 / n) = 0.3 % of the scale
            let scale = expected.trace();
            assert!((cov - expected).abs().max() < 0.02 * scale, "{distribution:?}: {cov} against {expected}");
        }
    }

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
    fn the_budgets_scale_uncertainties_are_the_closed_forms() {
        let b = BudgetSettings::default();
        // at 20 °C only the temperature's: alpha u_T
        assert!((b.expansion_u(20.0) - 11.5e-6 * 0.5).abs() < 1e-18);
        // 5 K off: the coefficient's 10 % / √3 of alpha, times 5 K, adds
        let u_alpha = 0.1 * 11.5e-6 / 3f64.sqrt();
        let want = ((11.5e-6 * 0.5f64).powi(2) + (5.0 * u_alpha).powi(2)).sqrt();
        assert!((b.expansion_u(25.0) - want).abs() < 1e-18);
        // refraction: 0.93 ppm/K x 0.2, 0.27 ppm/hPa x 1, 0.008 ppm/% x 5
        let u = b.refraction_u(1013.25, 20.0, 50.0) * 1e6;
        let want = ((0.93f64 * 0.2).powi(2) + 0.27f64.powi(2) + (0.0085f64 * 5.0).powi(2)).sqrt();
        assert!((u - want).abs() < 0.01, "{u} ppm against {want}");
        let bad = TrackerMpe { distance_um: 0.0, ..leica() };
        assert!(bad.check().is_err() && leica().check().is_ok());
    }

    fn leica() -> TrackerMpe {
        TrackerMpe {
            distance_um: 10.0,
            distance_um_per_m: 0.3,
            transverse_um: 15.0,
            transverse_um_per_m: 6.0,
            distribution: Distribution::Rectangular,
        }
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
