//! Every figure of the calibration report at 1, 10, 100 and 1000 verify poses, drawn on
//! the layout recorder: no two texts overprint each other, and none leaves the canvas.

use super::{data, figures};
use crate::ingest::frame::Construction;
use crate::machine::Machine;
use std::path::Path;

/// A simulated session of the Table 3 machine, ingested with `frame`, fitted and read
/// back as the report reads it.
fn dataset(dir: &Path, n_verify: usize, frame: Construction) -> data::Dataset {
    let m = Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml"))
        .unwrap();
    let truth =
        crate::simulate::TruthFile::parse(include_str!("../../pipelines/table3-truth.toml"), Path::new("t")).unwrap();
    let spec =
        crate::simulate::SimSpec::paper(&m, m.values_from(&truth.parameters).unwrap(), n_verify.max(40), n_verify, 3);
    let session = crate::simulate::simulate(&m, &spec);
    let files = crate::simulate::output::files(&m, &session, &spec, &Default::default(), None).unwrap();
    let (raw, processed) = (dir.join("raw"), dir.join("processed"));
    crate::simulate::output::write(&raw, &files).unwrap();
    let opts = crate::ingest::session::IngestOptions { construction: frame, ..Default::default() };
    crate::ingest::ingest_folder(&raw, &processed, &m, &opts, &crate::progress::Silent).unwrap();
    let request = crate::fit::Request { folds: 3, bootstrap: 30, seed: 1, ..Default::default() };
    crate::fit::fit_dataset(&processed, None, &request, &crate::progress::Silent).unwrap();
    data::load(&processed, None).unwrap()
}

/// A model selection of `n` candidates (1 .. n parameters), the scores falling then
/// rising, as the CV curve of a real selection does.
fn selection(n: usize) -> crate::dataset::fit_json::ModelSelection {
    let candidates = (1..=n)
        .map(|size| {
            let x = size as f64 / n as f64;
            crate::dataset::fit_json::Candidate {
                size,
                added: (size > 1).then(|| format!("p{size}")),
                score: 1.0 + 30.0 * (x - 0.6).powi(2),
                se: 0.3,
                se_to_best: 0.2,
                position_rms: 0.1 + 0.5 * (x - 0.6).powi(2),
            }
        })
        .collect();
    let best = (0.6 * n as f64).round().max(1.0) as usize;
    crate::dataset::fit_json::ModelSelection {
        folds: 5,
        order: (1..=n).map(|i| format!("p{i}")).collect(),
        candidates,
        chosen: best.saturating_sub(2).max(1),
        best,
        held_structural: vec!["tool_rz".into()],
        held_by_prediction: (best.saturating_sub(2).max(1) + 1..=n).map(|i| format!("p{i}")).collect(),
    }
}

#[test]
fn calibration_figures_stay_readable_from_one_pose_to_a_thousand() {
    super::register_font().unwrap();
    for (n, frame) in [
        (1, Construction::FirstJoint),
        (10, Construction::Fit),
        (100, Construction::FirstJoint),
        (1000, Construction::Fit),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let mut d = dataset(dir.path(), n, frame);
        d.fit.model_selection = Some(selection(n.min(120)));
        let mut problems = Vec::new();
        for fig in figures::of(&d) {
            let found = super::layout::problems(fig.size_for(&d), Some(fig.title), &|a| figures::draw(fig.kind, a, &d))
                .unwrap();
            problems.extend(found.into_iter().map(|p| format!("{} ({n} verify poses): {p}", fig.stem)));
        }
        assert!(problems.is_empty(), "{}", problems.join("\n"));
    }
}

#[test]
fn the_base_frame_is_drawn_apart_from_the_chain() {
    let dir = tempfile::tempdir().unwrap();
    let d = dataset(dir.path(), 10, Construction::Fit);
    let groups = super::parameter_figures::parameter_groups(&d);
    let names: Vec<(String, Vec<String>)> =
        groups.iter().map(|(g, ps)| (g.clone(), ps.iter().map(|p| p.name.clone()).collect())).collect();
    let frame: Vec<&String> = names.iter().filter(|(g, _)| g.starts_with("base")).flat_map(|(_, n)| n).collect();
    assert_eq!(frame.len(), 6, "the six base_* parameters in their own panels: {names:?}");
    assert!(frame.iter().all(|n| n.starts_with("base_")), "{names:?}");
    assert!(
        names.iter().filter(|(g, _)| g.starts_with("chain")).flat_map(|(_, n)| n).all(|n| !n.starts_with("base_")),
        "{names:?}"
    );
}
