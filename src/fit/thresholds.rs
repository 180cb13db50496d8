//! The limits past which a fit is flagged, in one place: the fit's warnings, the
//! bootstrap summary and the report all use these.

/// A reduced chi2 outside this range says the sigmas do not describe the noise (or
/// the model misses an error).
pub const CHI2_RANGE: (f64, f64) = (0.5, 2.0);

/// Held-out error this much above the in-sample one is flagged as overfitting. With
/// 16 parameters and 100 poses the expected ratio is about 1.03.
pub const OVERFIT_RATIO: f64 = 1.25;

/// Bootstrap std / covariance std outside this range: the linearised uncertainty is
/// not reliable for that parameter.
pub const BOOT_RATIO_RANGE: (f64, f64) = (0.67, 1.5);

/// |rho| above this: two parameters trade off; only their combination is determined.
pub const CORRELATION_LIMIT: f64 = 0.9;

/// A pose this close to an axis' range end (share of the range) is flagged: the axes
/// may behave differently there.
pub const RANGE_END_SHARE: f64 = 0.01;
