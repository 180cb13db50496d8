//! The report's uncertainty statement: the first page's lines (the TCP's largest U
//! and where, the tolerance's decision) and the sections of the budget and of the
//! conformity (ISO 14253-1).

use super::data::Dataset;
use super::num;
use super::page::Block;

/// The first page's lines.
pub fn summary(d: &Dataset) -> Vec<String> {
    let Some(u) = &d.uncertainty else { return Vec::new() };
    let q: Vec<String> = u.tcp.max_at_joints.iter().map(|v| num(*v, 3)).collect();
    // where Monte Carlo and GUM differ by more than 10 %, Monte Carlo's figure stands
    let (max_u, by) = match &u.monte_carlo {
        Some(mc) if monte_carlo_stands(mc) => (
            mc.tcp_max_u_mm,
            format!(
                " by Monte Carlo ({} draws; GUM's {} mm differs by more than 10 %)",
                mc.draws,
                num(mc.tcp_max_u_gum_mm, 4)
            ),
        ),
        Some(mc) => (u.tcp.max_u_mm, format!(" (Monte Carlo of {} draws: {} mm)", mc.draws, num(mc.tcp_max_u_mm, 4))),
        None => (u.tcp.max_u_mm, String::new()),
    };
    let mut lines = vec![format!(
        "TCP uncertainty of the corrected model: U (k = 2) up to {} mm{by} over the workspace ({}), at joints ({}), TCP ({}) mm; {} mm at most at the measured poses; over the workspace the median is {} mm.",
        num(max_u, 4),
        u.tcp.sampling,
        q.join(", "),
        u.tcp.max_at_mm.map(|v| num(v, 1)).join(", "),
        num(u.tcp.max_u_at_measured_mm, 4),
        num(u.tcp.median_u_mm, 4)
    )];
    if let Some(c) = &u.conformity {
        let figs: Vec<String> = c
            .figures
            .iter()
            .map(|f| {
                format!(
                    "{} {} mm (U {} mm) against {} mm",
                    f.figure,
                    num(f.value_mm, 4),
                    num(f.expanded_mm, 4),
                    f.limit_mm
                )
            })
            .collect();
        lines.push(format!("Tolerance (ISO 14253-1): {}. {}.", c.decision.as_str().to_uppercase(), figs.join("; ")));
    }
    lines
}

/// The budget and the conformity sections.
pub fn section(d: &Dataset, b: &mut Vec<Block>) {
    let Some(u) = &d.uncertainty else { return };
    b.push(Block::Heading(2, "Uncertainty (GUM)".into()));
    b.push(Block::Para(format!(
        "{}. Coverage factor k = {}. Written to uncertainty.json; the map to tcp_map.parquet.",
        u.method, u.coverage_factor
    )));
    let rows = u
        .entries
        .iter()
        .map(|e| {
            vec![e.name.clone(), e.kind.clone(), if e.included { "yes".into() } else { "no".into() }, e.basis.clone()]
        })
        .collect();
    b.push(Block::Table(["entry", "type", "included", "basis"].map(String::from).to_vec(), rows));
    let included: Vec<String> = u.entries.iter().filter(|e| e.included).map(|e| e.name.clone()).collect();
    let mut head: Vec<String> = ["parameter", "unit", "value", "u_c", "U (k = 2)"].map(String::from).to_vec();
    head.extend(included.iter().map(|n| format!("u: {n}")));
    let rows = u
        .parameters
        .iter()
        .map(|p| {
            let mut r = vec![p.name.clone(), p.unit.clone(), num(p.value, 5), num(p.u_c, 5), num(p.expanded, 5)];
            r.extend(included.iter().map(|n| p.contributions.get(n).map_or_else(String::new, |v| num(*v, 5))));
            r
        })
        .collect();
    b.push(Block::Table(head, rows));
    if let Some(t) = u.temperature_c {
        b.push(Block::Para(format!(
            "The parameters are the machine's at {} °C, as measured. uncertainty.json gives each one's change to 20 °C (correction_to_20c); it is not applied.",
            num(t, 2)
        )));
    }
    monte_carlo_section(u, b);
    let Some(c) = &u.conformity else { return };
    b.push(Block::Heading(2, "Conformity (ISO 14253-1)".into()));
    b.push(Block::Para(format!("{}. Decision: {}.", c.rule, c.decision.as_str().to_uppercase())));
    let rows = c
        .figures
        .iter()
        .map(|f| {
            vec![
                f.figure.clone(),
                format!("{}", f.limit_mm),
                num(f.value_mm, 4),
                num(f.expanded_mm, 4),
                f.pose.clone(),
                format!("{} / {} / {}", f.poses[0], f.poses[1], f.poses[2]),
                f.decision.as_str().into(),
            ]
        })
        .collect();
    let head = [
        "figure",
        "limit (mm)",
        "largest error (mm)",
        "U at the deciding pose (mm)",
        "deciding pose",
        "poses conform / not proven / not",
        "decision",
    ];
    b.push(Block::Table(head.map(String::from).to_vec(), rows));
}

/// GUM and Monte Carlo side by side (JCGM 101 8.2), where `meta uncertainty` ran.
fn monte_carlo_section(u: &crate::dataset::uncertainty_json::UncertaintyJson, b: &mut Vec<Block>) {
    let Some(mc) = &u.monte_carlo else {
        b.push(Block::Para(
            "Monte Carlo (JCGM 101) has not been run on this fit: `meta uncertainty <dataset> --monte-carlo 10000` checks the budget above.".into(),
        ));
        return;
    };
    b.push(Block::Heading(2, "GUM and Monte Carlo (JCGM 101)".into()));
    b.push(Block::Para(format!(
        "{} draws of the budget's inputs (seed {}), the identification solved again for each: intervals of 95.45 % coverage (GUM's k = 2 for a normal distribution), probabilistically symmetric. {}. Agreement: both interval ends within δ of GUM's, {}. Where the two differ by more than 10 %, the stated U is Monte Carlo's.",
        mc.draws, mc.seed, mc.statement, mc.tolerance_rule
    )));
    let rows = u
        .parameters
        .iter()
        .zip(&mc.parameters)
        .map(|(g, m)| {
            let stated =
                if monte_carlo_stands(mc) && !(0.9..=1.1).contains(&m.ratio) { m.expanded } else { g.expanded };
            vec![
                g.name.clone(),
                g.unit.clone(),
                format!("{} .. {}", num(g.value - g.expanded, 5), num(g.value + g.expanded, 5)),
                format!("{} .. {}", num(m.low, 5), num(m.high, 5)),
                num(m.ratio, 3),
                if m.agrees { "yes".into() } else { "no".into() },
                num(stated, 5),
            ]
        })
        .collect();
    let head =
        ["parameter", "unit", "GUM interval", "Monte Carlo interval", "MC U / GUM U", "ends within δ", "stated U"];
    b.push(Block::Table(head.map(String::from).to_vec(), rows));
}

/// Whether Monte Carlo's figures stand in for GUM's: they differ by more than 10 %
/// and enough draws converged to say so.
fn monte_carlo_stands(mc: &crate::dataset::uncertainty_json::MonteCarloJson) -> bool {
    !mc.within_10_pct && mc.converged >= crate::fit::monte_carlo::MIN_DRAWS
}
