//! The report of a plan (`meta report <plan folder>`): the predicted std per parameter,
//! planned against random poses, and the curve that answers "how many poses?" (the
//! largest predicted std over its target against the number of poses), with a page
//! of the plan's figures (plan.md, plan.html).

use super::page::{self, Block};
use super::plot as figures;
use crate::error::DataError;
use crate::plan::output::PlanJson;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type DrawResult = Result<(), Box<dyn std::error::Error>>;

pub const PLAN_JSON: &str = "plan.json";

/// What the report reads of plan.json.
struct Read {
    machine: String,
    target: String,
    poses: usize,
    names: Vec<String>,
    /// Per parameter: planned and random std over the target.
    planned: Vec<f64>,
    random: Vec<f64>,
    /// (poses, planned, random) of the curve; (poses, largest ratio) of the search.
    curve: Vec<(f64, f64, f64)>,
    search: Vec<(f64, f64)>,
    planned_max: f64,
}

/// The report's view of plan.json: the stds over their targets, the curve, the search.
fn read(j: &PlanJson, path: &Path) -> anyhow::Result<Read> {
    let over = |v: &[f64]| -> Vec<f64> { v.iter().zip(&j.target_std).map(|(a, t)| a / t).collect() };
    let planned = over(&j.planned_std);
    let random = j.random_std.as_deref().map(over).unwrap_or_default();
    if planned.len() != j.parameters.len() || j.target_std.len() != j.parameters.len() {
        return Err(DataError(format!(
            "{}: {} planned and {} target stds for {} parameters: the file is damaged; plan again",
            path.display(),
            j.planned_std.len(),
            j.target_std.len(),
            j.parameters.len()
        ))
        .into());
    }
    Ok(Read {
        machine: j.machine.clone(),
        target: j.target.clone(),
        poses: j.poses,
        names: j.parameters.clone(),
        planned,
        random,
        curve: j.curve.iter().map(|p| (p.poses as f64, p.planned, p.random)).collect(),
        search: j.search.iter().map(|s| (s.poses as f64, s.max_ratio)).collect(),
        planned_max: j.planned_max_ratio,
    })
}

/// Planned and random std over the target, per parameter, with the target at 1.
fn per_parameter<DB: DrawingBackend>(a: &DrawingArea<DB, Shift>, r: &Read) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let n = r.names.len();
    let top = r.planned.iter().chain(&r.random).copied().filter(|v| v.is_finite()).fold(1.0f64, f64::max) * 1.4;
    let mut c = ChartBuilder::on(a)
        .margin(10)
        .x_label_area_size(60)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5).max(0.5), 0.0..top)?;
    c.configure_mesh()
        .x_labels(n.max(1))
        .x_label_formatter(&|x| figures::category_label(&r.names, *x))
        .y_desc("predicted std / target")
        .label_style((figures::FONT, 12))
        .draw()?;
    let bars = |values: &[f64], shift: f64, color: RGBColor| {
        values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(move |(i, v)| {
                let x = i as f64 + shift;
                Rectangle::new([(x - 0.18, 0.0), (x + 0.18, *v)], color.filled())
            })
            .collect::<Vec<_>>()
    };
    c.draw_series(bars(&r.random, 0.2, figures::BOOT))?
        .label(format!("{} random poses", r.poses))
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], figures::BOOT.filled()));
    c.draw_series(bars(&r.planned, -0.2, figures::AFTER))?
        .label(format!("{} planned poses", r.poses))
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], figures::AFTER.filled()));
    c.draw_series(std::iter::once(PathElement::new(vec![(-0.5, 1.0), (n as f64 - 0.5, 1.0)], RED.stroke_width(2))))?
        .label("target")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED.stroke_width(2)));
    figures::legend(&mut c)
}

/// The largest std over its target against the number of poses (log scale).
fn curve<DB: DrawingBackend>(a: &DrawingArea<DB, Shift>, r: &Read) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let finite = |v: f64| v.is_finite() && v > 0.0;
    let xs = r.curve.iter().map(|p| p.0).chain(r.search.iter().map(|p| p.0)).chain([r.poses as f64]);
    let right = xs.fold(1.0f64, f64::max) * 1.05;
    let ys: Vec<f64> = r
        .curve
        .iter()
        .flat_map(|p| [p.1, p.2])
        .chain(r.search.iter().map(|p| p.1))
        .chain([r.planned_max, 1.0])
        .filter(|v| finite(*v))
        .collect();
    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min).min(1.0) * 0.8;
    let hi = ys.iter().copied().fold(0.0f64, f64::max).clamp(1.2, 1e3) * 1.2;
    let mut c = ChartBuilder::on(a)
        .margin(10)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..right, (lo..hi).log_scale())?;
    c.configure_mesh()
        .x_desc("poses")
        .y_desc("largest predicted std / target")
        .label_style((figures::FONT, 12))
        .draw()?;
    let line = |pick: fn(&(f64, f64, f64)) -> f64| -> Vec<(f64, f64)> {
        r.curve.iter().map(|p| (p.0, pick(p))).filter(|p| finite(p.1)).collect()
    };
    c.draw_series(LineSeries::new(line(|p| p.2), figures::BOOT.stroke_width(2)))?
        .label("random poses")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], figures::BOOT.stroke_width(2)));
    c.draw_series(LineSeries::new(line(|p| p.1), figures::AFTER.stroke_width(2)))?
        .label("greedy D-optimal sequence")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], figures::AFTER.stroke_width(2)));
    c.draw_series(r.search.iter().filter(|p| finite(p.1)).map(|p| Circle::new(*p, 4, BLACK.filled())))?
        .label("plans tried for the target")
        .legend(|(x, y)| Circle::new((x, y), 4, BLACK.filled()));
    if finite(r.planned_max) {
        c.draw_series(std::iter::once(Circle::new((r.poses as f64, r.planned_max), 8, RED.stroke_width(3))))?
            .label(format!("this plan ({} poses, exchanged)", r.poses))
            .legend(|(x, y)| Circle::new((x, y), 6, RED.stroke_width(2)));
    }
    c.draw_series(std::iter::once(PathElement::new(vec![(0.0, 1.0), (right, 1.0)], RED.stroke_width(1))))?
        .label("target")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED.stroke_width(1)));
    figures::legend(&mut c)
}

/// A plan's report folder.
pub const KIND: crate::atomic::Kind =
    crate::atomic::Kind { what: "plan report", owned: &["plan.md", "plan.html", "figures"], proof: &["plan.md"] };

/// Writes the report of the plan in `plan_dir` into `out` (replaced whole).
pub fn write(plan_dir: &Path, out: &Path) -> anyhow::Result<()> {
    super::register_font()?;
    let path = plan_dir.join(PLAN_JSON);
    let json = PlanJson::read(&path)?;
    let r = read(&json, &path)?;
    let f = |x: f64| {
        if !x.is_finite() {
            "-".to_string()
        } else if x != 0.0 && x.abs() < 0.01 {
            format!("{x:.3e}")
        } else {
            format!("{x:.3}")
        }
    };
    let g = |x: Option<f64>| x.map_or("-".to_string(), f);
    let (pi, ri) = (&json.planned_indices, &json.random_indices);
    let mut b = vec![
        Block::Heading(1, format!("Plan: {}, {} poses", r.machine, r.poses)),
        Block::List(vec![
            format!("criterion: {}; target: {}", json.criterion.as_str(), r.target),
            format!(
                "largest predicted std over its target: {} planned, {} for {} random poses",
                f(json.planned_max_ratio),
                g(json.random_max_ratio),
                r.poses
            ),
            format!(
                "with the tips' noise (P and P' measured; what the fitted values scatter by): {} planned, {} random",
                g(json.scatter.planned_max_ratio),
                g(json.scatter.random_max_ratio)
            ),
            format!(
                "condition number {} planned, {} random; O1 {} / {}, O3 {} / {}, O4 {} / {}",
                f(pi.condition_number),
                f(ri.condition_number),
                f(pi.o1),
                f(ri.o1),
                f(pi.o3),
                f(ri.o3),
                f(pi.o4),
                f(ri.o4)
            ),
            format!(
                "axis travel {} s sequenced, {} s in the order chosen",
                f(json.travel_time_s),
                f(json.travel_time_unsequenced_s)
            ),
        ]),
        Block::Figure("plan_std".into(), "Predicted std per parameter over its target: planned and random".into()),
        Block::Figure("plan_curve".into(), "How many poses: the largest predicted std over its target".into()),
    ];
    let (t, p) = (&json.target_std, &json.planned_std);
    let q = json.random_std.clone().unwrap_or_default();
    let cell = |v: &[f64], i: usize| v.get(i).filter(|x| x.is_finite()).map_or("-".to_string(), |x| format!("{x:.5}"));
    b.push(Block::Table(
        ["parameter", "target std", "planned std", "random std"].map(String::from).to_vec(),
        r.names.iter().enumerate().map(|(i, n)| vec![n.clone(), cell(t, i), cell(p, i), cell(&q, i)]).collect(),
    ));
    crate::atomic::replace_dir(out, KIND, |dir| -> anyhow::Result<()> {
        let figs = dir.join("figures");
        std::fs::create_dir_all(&figs)?;
        figures::render(&figs, "plan_std", (1100, 480), None, &|a| per_parameter(a, &r), &|a| per_parameter(a, &r))?;
        figures::render(&figs, "plan_curve", (900, 520), None, &|a| curve(a, &r), &|a| curve(a, &r))?;
        crate::atomic::write(&dir.join("plan.md"), page::markdown(&b).as_bytes())?;
        let svg_of = |stem: &str| std::fs::read_to_string(figs.join(format!("{stem}.svg"))).ok();
        crate::atomic::write(
            &dir.join("plan.html"),
            page::html(&format!("Plan: {}", r.machine), &b, &svg_of).as_bytes(),
        )?;
        Ok(())
    })
}
