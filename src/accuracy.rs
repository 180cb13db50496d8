//! The standards' accuracy figures and the ISO 14253-1 decision, as plain numbers
//! (no machine, no files): ISO 230-2 positioning figures of an NC axis from
//! bidirectional runs, ISO 9283 pose accuracy and repeatability of a robot from its
//! cycles at a pose, and the conformity decision of a measured value with its expanded
//! uncertainty against a limit. Formulas: `../shared/reference/controllers-and-
//! uncertainty.md` section 3 (ISO 230-2 as commonly implemented, ISO 9283's AP and
//! RP) and section 2 (ISO 14253-1: the uncertainty counts against whoever claims).

/// ISO 230-2's figures of one axis (units of the deviations: mm or deg).
#[derive(Debug, Clone, PartialEq)]
pub struct Positioning {
    /// Per target: mean deviation approaching up and down, their standard deviations,
    /// the reversal value B_i and the bidirectional repeatability R_i.
    pub mean_up: Vec<f64>,
    pub mean_down: Vec<f64>,
    pub s_up: Vec<f64>,
    pub s_down: Vec<f64>,
    pub reversal: Vec<f64>,
    pub repeatability: Vec<f64>,
    pub figures: PositioningFigures,
}

/// ISO 230-2's figures of an axis, over its targets.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PositioningFigures {
    /// A: bidirectional accuracy; A↑, A↓ unidirectional.
    pub a: f64,
    pub a_up: f64,
    pub a_down: f64,
    /// E: bidirectional systematic positioning error; E↑, E↓.
    pub e: f64,
    pub e_up: f64,
    pub e_down: f64,
    /// R: bidirectional repeatability (the largest R_i); R↑ = max 4 s↑, R↓.
    pub r: f64,
    pub r_up: f64,
    pub r_down: f64,
    /// M: mean bidirectional positioning error (range of the targets' means).
    pub m: f64,
    /// B: the largest |B_i|; B̄ its mean.
    pub b: f64,
    pub b_mean: f64,
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn sample_std(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

fn range(lo: impl Iterator<Item = f64>, hi: impl Iterator<Item = f64>) -> f64 {
    hi.fold(f64::NEG_INFINITY, f64::max) - lo.fold(f64::INFINITY, f64::min)
}

/// ISO 230-2 from the deviations `up[i][j]` and `down[i][j]` (actual minus target
/// position, run j at target i, approaching in the positive and the negative sense).
/// Every target needs at least two runs each way.
pub fn positioning(up: &[Vec<f64>], down: &[Vec<f64>]) -> Result<Positioning, String> {
    if up.is_empty() || up.len() != down.len() {
        return Err("ISO 230-2 needs the same targets approached up and down".into());
    }
    if up.iter().chain(down).any(|r| r.len() < 2) {
        return Err("ISO 230-2 needs at least two runs each way at every target (the standard: five)".into());
    }
    let mean_up: Vec<f64> = up.iter().map(|r| mean(r)).collect();
    let mean_down: Vec<f64> = down.iter().map(|r| mean(r)).collect();
    let s_up: Vec<f64> = up.iter().map(|r| sample_std(r)).collect();
    let s_down: Vec<f64> = down.iter().map(|r| sample_std(r)).collect();
    let n = mean_up.len();
    let reversal: Vec<f64> = (0..n).map(|i| mean_up[i] - mean_down[i]).collect();
    let repeatability: Vec<f64> = (0..n)
        .map(|i| (2.0 * s_up[i] + 2.0 * s_down[i] + reversal[i].abs()).max(4.0 * s_up[i]).max(4.0 * s_down[i]))
        .collect();
    let idx = || 0..n;
    let bi: Vec<f64> = idx().map(|i| 0.5 * (mean_up[i] + mean_down[i])).collect();
    let figures = PositioningFigures {
        a: range(
            idx().flat_map(|i| [mean_up[i] - 2.0 * s_up[i], mean_down[i] - 2.0 * s_down[i]]),
            idx().flat_map(|i| [mean_up[i] + 2.0 * s_up[i], mean_down[i] + 2.0 * s_down[i]]),
        ),
        a_up: range(idx().map(|i| mean_up[i] - 2.0 * s_up[i]), idx().map(|i| mean_up[i] + 2.0 * s_up[i])),
        a_down: range(idx().map(|i| mean_down[i] - 2.0 * s_down[i]), idx().map(|i| mean_down[i] + 2.0 * s_down[i])),
        e: range(mean_up.iter().chain(&mean_down).copied(), mean_up.iter().chain(&mean_down).copied()),
        e_up: range(mean_up.iter().copied(), mean_up.iter().copied()),
        e_down: range(mean_down.iter().copied(), mean_down.iter().copied()),
        r: repeatability.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        r_up: s_up.iter().map(|s| 4.0 * s).fold(f64::NEG_INFINITY, f64::max),
        r_down: s_down.iter().map(|s| 4.0 * s).fold(f64::NEG_INFINITY, f64::max),
        m: range(bi.iter().copied(), bi.iter().copied()),
        b: reversal.iter().map(|b| b.abs()).fold(f64::NEG_INFINITY, f64::max),
        b_mean: mean(&reversal),
    };
    Ok(Positioning { figures, mean_up, mean_down, s_up, s_down, reversal, repeatability })
}

/// ISO 9283's position figures of one commanded pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFigures {
    /// AP_P: the distance from the commanded position to the attained barycentre.
    pub ap: f64,
    /// AP_x, AP_y, AP_z: the barycentre minus the commanded position.
    pub ap_xyz: [f64; 3],
    /// RP_l = l̄ + 3 S_l: the radius of the sphere about the barycentre.
    pub rp: f64,
}

/// ISO 9283 from the positions attained in `cycles` (n >= 2) at the commanded
/// position `commanded`.
pub fn pose(commanded: [f64; 3], cycles: &[[f64; 3]]) -> Result<PoseFigures, String> {
    if cycles.len() < 2 {
        return Err("ISO 9283 needs at least two cycles at a pose (the standard: 30)".into());
    }
    let bary: [f64; 3] = std::array::from_fn(|k| cycles.iter().map(|c| c[k]).sum::<f64>() / cycles.len() as f64);
    let ap_xyz: [f64; 3] = std::array::from_fn(|k| bary[k] - commanded[k]);
    let ap = ap_xyz.iter().map(|v| v * v).sum::<f64>().sqrt();
    let l: Vec<f64> = cycles.iter().map(|c| (0..3).map(|k| (c[k] - bary[k]).powi(2)).sum::<f64>().sqrt()).collect();
    Ok(PoseFigures { ap, ap_xyz, rp: mean(&l) + 3.0 * sample_std(&l) })
}

/// A pose of a standard's test, known by its name (the axis log's `pose` column):
/// `P1-c01` .. `P5-c30` (ISO 9283: pose P1-P5, cycle), `X-t03-up-r2` (ISO 230-2:
/// axis X, target 3, approached in the positive sense, run 2; `down` the negative).
/// Such poses are held for verification and judged by their standard.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TestPose {
    Iso9283 { pose: u8, cycle: u32 },
    Iso230 { axis: String, target: u32, up: bool, run: u32 },
}

impl TestPose {
    pub fn parse(name: &str) -> Option<TestPose> {
        let number = |s: &str, prefix: char| -> Option<u32> {
            let d = s.strip_prefix(prefix)?;
            (!d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())).then(|| d.parse().ok()).flatten()
        };
        let parts: Vec<&str> = name.split('-').collect();
        match parts.as_slice() {
            [p, c] => {
                let pose = number(p, 'P')?;
                ((1..=5).contains(&pose)).then_some(())?;
                Some(TestPose::Iso9283 { pose: pose as u8, cycle: number(c, 'c')? })
            }
            [axis, t, sense, r] if !axis.is_empty() => Some(TestPose::Iso230 {
                axis: axis.to_string(),
                target: number(t, 't')?,
                up: match *sense {
                    "up" => true,
                    "down" => false,
                    _ => return None,
                },
                run: number(r, 'r')?,
            }),
            _ => None,
        }
    }

    /// The name the pose is written with.
    pub fn name(&self) -> String {
        match self {
            TestPose::Iso9283 { pose, cycle } => format!("P{pose}-c{cycle:02}"),
            TestPose::Iso230 { axis, target, up, run } => {
                format!("{axis}-t{target:02}-{}-r{run}", if *up { "up" } else { "down" })
            }
        }
    }
}

/// An ISO 14253-1 decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// The value plus U is inside the limit: conformity proven.
    Conforms,
    /// The value minus U is outside the limit: non-conformity proven.
    DoesNotConform,
    /// In between: neither is proven.
    NotProven,
}

impl Decision {
    pub fn as_str(self) -> &'static str {
        match self {
            Decision::Conforms => "conforms",
            Decision::DoesNotConform => "does not conform",
            Decision::NotProven => "not proven",
        }
    }
}

/// The decision for a measured `value` with expanded uncertainty `u` (k = 2) against
/// an upper `limit` (an error, a figure: smaller is better).
pub fn decide(value: f64, u: f64, limit: f64) -> Decision {
    if value + u <= limit {
        Decision::Conforms
    } else if value - u > limit {
        Decision::DoesNotConform
    } else {
        Decision::NotProven
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tolerance_flag_names_each_limit_once() {
        assert_eq!(Tolerance::parse("0.05").unwrap().volumetric_mm, Some(0.05));
        let t = Tolerance::parse("volumetric=0.05, axis=0.03,iso9283_ap=0.1").unwrap();
        assert_eq!((t.volumetric_mm, t.axis_mm, t.iso9283_ap_mm), (Some(0.05), Some(0.03), Some(0.1)));
        for bad in ["0.05,0.03", "axis=0.03,axis=0.02", "0", "-1", "nan", "inf", "axes=0.1", "volumetric=", ""] {
            assert!(Tolerance::parse(bad).is_err(), "{bad}");
        }
        // a pipeline's table is checked the same way
        assert!(Tolerance { volumetric_mm: Some(-0.4), ..Default::default() }.check().is_err());
        assert!(Tolerance::default().check().is_err());
    }

    #[test]
    fn test_poses_are_known_by_their_names_and_nothing_else_is() {
        for name in ["P1-c01", "P5-c30", "X-t03-up-r2", "Z-t11-down-r5", "A1-t01-up-r1"] {
            let p = TestPose::parse(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!(p.name(), name);
        }
        assert_eq!(TestPose::parse("P3-c07"), Some(TestPose::Iso9283 { pose: 3, cycle: 7 }));
        for name in
            ["P6-c01", "P1-c", "P1-01", "P1", "001", "LX01", "X-t03-side-r2", "X-t-up-r1", "-t01-up-r1", "P1-c1x", "O"]
        {
            assert_eq!(TestPose::parse(name), None, "{name}");
        }
    }
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn the_reference_examples_decide_as_stated() {
        // ../shared/reference section 2: limit 20 µm, U = 2.9 µm
        assert_eq!(decide(16.8, 2.9, 20.0), Decision::Conforms);
        assert_eq!(decide(17.6, 2.9, 20.0), Decision::NotProven);
        assert_eq!(decide(22.9, 2.9, 20.0), Decision::NotProven);
        assert_eq!(decide(23.0, 2.9, 20.0), Decision::DoesNotConform);
    }

    #[test]
    fn a_failing_machine_is_accepted_at_most_2_5_percent_of_the_time() {
        // truth at and just beyond the limit; measured = truth + N(0, u); U = 2u.
        // "conforms" needs measured <= limit - 2u: P <= P(N < -2) = 2.28 %
        let (limit, u) = (20.0, 1.5);
        let noise = Normal::new(0.0, u).unwrap();
        for truth in [limit, limit + 0.1, limit + 1.0] {
            let n = 200_000;
            let mut accepted = 0;
            for seed in 0..n {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let measured = truth + noise.sample(&mut rng);
                accepted += (decide(measured, 2.0 * u, limit) == Decision::Conforms) as usize;
            }
            let rate = accepted as f64 / n as f64;
            println!("truth {truth} against the limit {limit} (u = {u}): accepted {rate:.4} of {n}");
            // the binomial's 4-sigma band about the 2.28 % bound at the limit
            assert!(rate <= 0.0228 + 4.0 * (0.0228 * 0.9772 / n as f64).sqrt(), "truth {truth}: {rate}");
        }
    }

    #[test]
    fn iso_230_2_figures_of_a_hand_computed_axis() {
        // two targets, three runs each way; deviations in µm
        let up = vec![vec![1.0, 2.0, 3.0], vec![4.0, 4.0, 4.0]];
        let down = vec![vec![-1.0, 0.0, 1.0], vec![2.0, 3.0, 4.0]];
        let p = positioning(&up, &down).unwrap();
        assert_eq!(p.mean_up, vec![2.0, 4.0]);
        assert_eq!(p.mean_down, vec![0.0, 3.0]);
        assert_eq!((p.s_up[0], p.s_up[1], p.s_down[0], p.s_down[1]), (1.0, 0.0, 1.0, 1.0));
        assert_eq!(p.reversal, vec![2.0, 1.0]);
        // R_i = max(2 s↑ + 2 s↓ + |B_i|, 4 s↑, 4 s↓)
        assert_eq!(p.repeatability, vec![6.0, 4.0]);
        assert_eq!((p.figures.r, p.figures.r_up, p.figures.r_down), (6.0, 4.0, 4.0));
        // A = max(x̄ + 2s) - min(x̄ - 2s) over both senses: max(4, 5) - min(0, -2) = 7
        assert_eq!((p.figures.a, p.figures.a_up, p.figures.a_down), (7.0, 4.0, 7.0));
        assert_eq!((p.figures.e, p.figures.e_up, p.figures.e_down), (4.0, 2.0, 3.0));
        // M over the targets' bidirectional means 1.0 and 3.5
        assert_eq!((p.figures.m, p.figures.b, p.figures.b_mean), (2.5, 2.0, 1.5));
        assert!(positioning(&up, &down[..1]).is_err());
        assert!(positioning(&[vec![1.0]], &[vec![1.0]]).is_err());
    }

    #[test]
    fn iso_9283_of_a_hand_computed_pose() {
        // four cycles on a square of side 2 about (1, 1, 0); commanded at the origin
        let c = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [2.0, 2.0, 0.0]];
        let f = pose([0.0; 3], &c).unwrap();
        assert_eq!(f.ap_xyz, [1.0, 1.0, 0.0]);
        assert!((f.ap - 2f64.sqrt()).abs() < 1e-15);
        // every l_j is sqrt 2: S_l = 0, RP = sqrt 2
        assert!((f.rp - 2f64.sqrt()).abs() < 1e-12);
        assert!(pose([0.0; 3], &c[..1]).is_err());
    }
}

/// Tolerances a calibrated machine is judged against (`[tolerance]` of a pipeline,
/// `--tolerance`): the corrected model's position error at the verify poses, as a
/// 3-D distance (`volumetric_mm`) or in each base axis (`axis_mm`); and the
/// standards' figures after calibration where the session has their test poses:
/// ISO 9283's AP and RP (the largest over P1-P5), ISO 230-2's A (every axis run).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volumetric_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iso9283_ap_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iso9283_rp_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iso230_a_mm: Option<f64>,
}

impl Tolerance {
    /// `0.05` (volumetric) or `volumetric=0.05,axis=0.03`, in mm.
    pub fn parse(s: &str) -> Result<Tolerance, String> {
        let mut t = Tolerance::default();
        let mut seen: Vec<String> = Vec::new();
        for (k, part) in s.split(',').map(str::trim).enumerate() {
            let (key, value) = match part.split_once('=') {
                Some(kv) => kv,
                // a bare number is the volumetric limit, and only as the whole flag
                None if k == 0 && !s.contains(',') => ("volumetric", part),
                None => {
                    return Err(format!(
                        "tolerance `{part}`: name each limit when there are several (e.g. volumetric=0.05,axis=0.03)"
                    ));
                }
            };
            if seen.iter().any(|x| x == key.trim()) {
                return Err(format!("tolerance `{}` given twice: give each limit once", key.trim()));
            }
            seen.push(key.trim().to_string());
            let v: f64 = value
                .trim()
                .parse()
                .ok()
                .filter(|v: &f64| *v > 0.0 && v.is_finite())
                .ok_or_else(|| format!("tolerance `{part}`: the limit must be a positive number of mm"))?;
            match key.trim() {
                "volumetric" => t.volumetric_mm = Some(v),
                "axis" => t.axis_mm = Some(v),
                "iso9283_ap" => t.iso9283_ap_mm = Some(v),
                "iso9283_rp" => t.iso9283_rp_mm = Some(v),
                "iso230_a" => t.iso230_a_mm = Some(v),
                k => {
                    return Err(format!(
                        "tolerance `{k}`: the figures are volumetric, axis, iso9283_ap, iso9283_rp and iso230_a (e.g. volumetric=0.05,axis=0.03)"
                    ));
                }
            }
        }
        t.check()?;
        Ok(t)
    }

    fn limits(&self) -> [Option<f64>; 5] {
        [self.volumetric_mm, self.axis_mm, self.iso9283_ap_mm, self.iso9283_rp_mm, self.iso230_a_mm]
    }

    /// Whether a standard's figure is toleranced.
    pub fn on_standards(&self) -> bool {
        self.iso9283_ap_mm.is_some() || self.iso9283_rp_mm.is_some() || self.iso230_a_mm.is_some()
    }

    pub fn check(&self) -> Result<(), String> {
        let all = self.limits();
        for v in all.iter().flatten() {
            if !(*v > 0.0 && v.is_finite()) {
                return Err(format!("tolerance {v}: a limit must be a positive number of mm"));
            }
        }
        if all.iter().all(Option::is_none) {
            return Err(
                "[tolerance] gives no limit: set volumetric_mm, axis_mm, iso9283_ap_mm, iso9283_rp_mm or iso230_a_mm"
                    .into(),
            );
        }
        Ok(())
    }
}
