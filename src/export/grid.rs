//! The positions a compensation table is written at: per axis its travel (or
//! `--range`), stepped by `--step` (or as finely as the format allows, up to
//! [`DEFAULT_POINTS`]), checked against the format's point limit with a message that
//! says what fits.

use crate::machine::{Joint, JointKind};

/// Points per axis when no `--step` is given (fewer when the format allows fewer).
pub const DEFAULT_POINTS: usize = 51;

/// What the user asked for: `--axis`, `--step`, `--range`, `--points-max`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GridRequest {
    pub axis: Option<String>,
    pub step: Option<f64>,
    pub range: Option<(f64, f64)>,
    pub points_max: Option<usize>,
}

/// One axis' table positions.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisGrid {
    pub joint: usize,
    /// Equidistant, increasing: `start + k step`.
    pub positions: Vec<f64>,
    pub step: f64,
    /// Whether the positions cover the axis' whole travel (else the ends are held
    /// beyond them by every controller: a format writes zeros there).
    pub covers_travel: bool,
}

/// Parse `LO:HI`.
pub fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let (lo, hi) = s.split_once(':').ok_or_else(|| format!("--range {s}: give LO:HI, e.g. --range -500:0"))?;
    let lo: f64 = lo.trim().parse().map_err(|_| format!("--range {s}: `{lo}` is not a number"))?;
    let hi: f64 = hi.trim().parse().map_err(|_| format!("--range {s}: `{hi}` is not a number"))?;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(format!("--range {s}: give LO < HI"));
    }
    Ok((lo, hi))
}

/// `step` rounded up to `digits` significant digits.
fn round_up(step: f64, digits: i32) -> f64 {
    let e = 10f64.powf(step.log10().floor() - f64::from(digits - 1));
    let r = (step / e - 1e-9).ceil() * e;
    // printed as it is meant: 6.44, not 6.4399999999999995
    format!("{r:.prec$}", prec = (-(e.log10().round()) as i64).max(0) as usize).parse().unwrap_or(r)
}

fn unit(j: &Joint) -> &'static str {
    if j.kind == JointKind::Prismatic { "mm" } else { "deg" }
}

/// The grids of the axes `joints` (all that the format carries; one when `--axis`
/// names it) under `format`'s limit of `limit` points per table. Without `--step`,
/// the travel is divided into `--points-max` points, or `default` (at most the limit).
pub fn grids(
    joints: &[Joint],
    carried: &[usize],
    req: &GridRequest,
    format: &str,
    limit: usize,
    default: usize,
) -> Result<Vec<AxisGrid>, String> {
    let points = req.points_max.unwrap_or(default.min(limit));
    let limit = match req.points_max {
        Some(0 | 1) => return Err("--points-max must be at least 2".into()),
        Some(n) if n > limit => {
            return Err(format!("--points-max {n}: {format} allows at most {limit} points per table"));
        }
        Some(n) => n,
        None => limit,
    };
    let chosen: Vec<usize> = match &req.axis {
        None => carried.to_vec(),
        Some(name) => {
            let j = joints.iter().position(|j| &j.name == name).ok_or_else(|| {
                let names: Vec<&str> = carried.iter().map(|&j| joints[j].name.as_str()).collect();
                format!("--axis {name}: the machine has no such axis; {format} tables are for {}", names.join(", "))
            })?;
            if !carried.contains(&j) {
                let names: Vec<&str> = carried.iter().map(|&j| joints[j].name.as_str()).collect();
                return Err(format!(
                    "--axis {name}: {format} carries no table for this axis; its tables are for {}",
                    names.join(", ")
                ));
            }
            vec![j]
        }
    };
    if req.range.is_some() && req.axis.is_none() {
        return Err("--range applies to one axis: add --axis NAME".into());
    }
    chosen.iter().map(|&j| grid(&joints[j], j, req, format, limit, points)).collect()
}

fn grid(
    joint: &Joint,
    j: usize,
    req: &GridRequest,
    format: &str,
    limit: usize,
    points: usize,
) -> Result<AxisGrid, String> {
    let (lo, hi) = req.range.unwrap_or(joint.range);
    let u = unit(joint);
    if lo < joint.range.0 - 1e-9 || hi > joint.range.1 + 1e-9 {
        return Err(format!(
            "--range {lo}:{hi} {u} leaves the travel of {} ({}..{} {u})",
            joint.name, joint.range.0, joint.range.1
        ));
    }
    let step = match req.step {
        Some(s) if !(s.is_finite() && s > 0.0) => return Err(format!("--step {s}: give a positive step")),
        Some(s) => s,
        // a step of three digits, which a file holds exactly: the control's MIN + N STEP
        // is then meta's position
        None => round_up((hi - lo) / (points.max(2) - 1) as f64, 3),
    };
    // a whole number of steps, or one more point to reach past hi (a table point
    // beyond the travel is never commanded)
    let spans = ((hi - lo) / step - 1e-9).ceil().max(1.0);
    let points = spans as usize + 1;
    if points > limit {
        let fits = round_up((hi - lo) / (limit - 1) as f64, 2);
        return Err(format!(
            "--step {step} gives {points} points on {} ({lo}..{hi} {u}); {format} allows {limit}: use --step {fits} \
             or a narrower --range",
            joint.name
        ));
    }
    // rounded to 1e-9: -12.88, not -12.879999999999999
    let positions: Vec<f64> = (0..points).map(|k| ((lo + k as f64 * step) * 1e9).round() / 1e9 + 0.0).collect();
    let last = positions[points - 1];
    let covers_travel = lo <= joint.range.0 + 1e-9 && last >= joint.range.1 - 1e-9;
    Ok(AxisGrid { joint: j, positions, step, covers_travel })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x(range: (f64, f64)) -> Joint {
        Joint { name: "X".into(), kind: JointKind::Prismatic, range, measure: range }
    }

    #[test]
    fn a_step_beyond_the_limit_says_what_fits() {
        let req = GridRequest { step: Some(10.0), ..Default::default() };
        let e = grids(&[x((0.0, 3000.0))], &[0], &req, "linuxcnc", 256, DEFAULT_POINTS).unwrap_err();
        assert!(e.contains("--step 10 gives 301 points") && e.contains("allows 256: use --step 12"), "{e}");
        let ok = GridRequest { step: Some(12.0), ..Default::default() };
        let g = &grids(&[x((0.0, 3000.0))], &[0], &ok, "linuxcnc", 256, DEFAULT_POINTS).unwrap()[0];
        assert_eq!(g.positions.len(), 251);
        assert!(g.covers_travel);
    }

    #[test]
    fn the_default_fits_the_travel_and_the_limit() {
        let g = &grids(&[x((-560.0, 0.0))], &[0], &GridRequest::default(), "f", 256, DEFAULT_POINTS).unwrap()[0];
        assert_eq!(g.positions.len(), DEFAULT_POINTS);
        assert!((g.positions[DEFAULT_POINTS - 1]).abs() < 1e-9 && g.covers_travel);
        let g = &grids(&[x((-560.0, 0.0))], &[0], &GridRequest::default(), "f", 8, DEFAULT_POINTS).unwrap()[0];
        assert_eq!(g.positions.len(), 8);
        // 1280 mm in 200 points: a step of 6.44 mm (three digits, held exactly by a
        // file), the last point 1.56 mm past the travel
        let g = &grids(&[x((-1280.0, 0.0))], &[0], &GridRequest::default(), "f", 5000, 200).unwrap()[0];
        assert_eq!((g.step, g.positions.len()), (6.44, 200));
        assert!(g.covers_travel && g.positions[199] > 0.0 && g.positions[199] < 6.44);
    }

    #[test]
    fn range_and_axis_are_checked() {
        let req = GridRequest { range: Some((-100.0, 0.0)), ..Default::default() };
        assert!(grids(&[x((-560.0, 0.0))], &[0], &req, "f", 256, DEFAULT_POINTS).unwrap_err().contains("--axis"));
        let req = GridRequest { axis: Some("X".into()), range: Some((-100.0, 0.0)), ..Default::default() };
        let g = &grids(&[x((-560.0, 0.0))], &[0], &req, "f", 256, DEFAULT_POINTS).unwrap()[0];
        assert!(!g.covers_travel);
        let req = GridRequest { axis: Some("Q".into()), ..Default::default() };
        assert!(grids(&[x((-560.0, 0.0))], &[0], &req, "f", 256, DEFAULT_POINTS).unwrap_err().contains("no such axis"));
        let req = GridRequest { axis: Some("X".into()), range: Some((-600.0, 0.0)), ..Default::default() };
        assert!(
            grids(&[x((-560.0, 0.0))], &[0], &req, "f", 256, DEFAULT_POINTS).unwrap_err().contains("leaves the travel")
        );
        assert!(parse_range("5:1").is_err() && parse_range("a:1").is_err() && parse_range("-5:1").is_ok());
    }
}
