use super::*;
use crate::identify::synthetic::model_frame_observations;
use crate::uncertainty::{Distribution, TrackerMpe};

fn session(seed: u64) -> (Machine, Vec<Observation>, Vec<f64>) {
    let m = crate::machine::builtin::builtin("compound5").unwrap().unwrap();
    let qs = crate::stats::halton(&m.joints.iter().map(|j| j.measure).collect::<Vec<_>>(), 60, seed as usize);
    let obs = model_frame_observations(&m, &m.nominal(), &qs, Some(&m.sigma), &mut crate::rng::stream(seed, 1));
    (m.clone(), obs, m.nominal())
}

fn instrument() -> Instrument {
    Instrument {
        mpe: TrackerMpe {
            distance_um: 10.0,
            distance_um_per_m: 0.3,
            transverse_um: 15.0,
            transverse_um_per_m: 6.0,
            distribution: Distribution::Rectangular,
        },
        position_tracker_mm: [2000.0, -1500.0, 800.0],
        position_base_mm: [2000.0, -1500.0, 800.0],
        smr_centring_um: Some(2.5),
    }
}

fn fit_of(m: &Machine, obs: &[Observation]) -> FitOutcome {
    let p = Problem::new(m, obs, m.identified(), m.sigma).unwrap();
    crate::identify::solve(&p, &m.nominal(), &Default::default())
}

#[test]
fn the_random_entries_add_up_to_the_fits_covariance() {
    // the fit weighs each pose by the inverse of the inputs' sum, so their shares are
    // exactly (J'WJ)^-1, with and without a tracker model
    let (m, mut obs, _) = session(3);
    let ins = instrument();
    for with_tracker in [false, true] {
        if with_tracker {
            for o in obs.iter_mut() {
                let c = crate::fit::assess::point_covariance(&ins, o);
                o.cov = Some(c);
            }
        }
        let fit = fit_of(&m, &obs);
        let env = vec![None; obs.len()];
        let inp = Inputs {
            machine: &m,
            obs: &obs,
            env: &env,
            fit: &fit,
            sigma: m.sigma,
            instrument: with_tracker.then_some(&ins),
            settings: BudgetSettings::default(),
            cluster: None,
            frame: FrameShare::Unknown,
            loss: Default::default(),
        };
        let b = budget(&inp).unwrap();
        let scale = fit.covariance.diagonal().max();
        assert!((&b.total - &fit.covariance).abs().max() < 1e-9 * scale, "tracker {with_tracker}");
        let names: Vec<&str> = b.entries.iter().filter(|e| e.covariance.is_some()).map(|e| e.name).collect();
        let want: &[&str] = if with_tracker {
            &["tracker", "smr_centring", "tool_axis_sigma"]
        } else {
            &["points_sigma", "tool_axis_sigma"]
        };
        assert_eq!(names, want);
        // what has no data is listed, not zero
        assert!(b.entries.iter().any(|e| e.name == "temperature" && e.covariance.is_none()));
    }
}

#[test]
fn a_scale_entry_is_the_response_a_refit_of_scaled_points_gives() {
    // the expansion entry's sensitivity, against re-identifying every point scaled by
    // 1 + eps about the base origin (a numeric derivative of the whole fit)
    let (m, obs, _) = session(5);
    let fit = fit_of(&m, &obs);
    let env = vec![Some([25.0, f64::NAN, f64::NAN]); obs.len()];
    let settings = BudgetSettings::default();
    let inp = Inputs {
        machine: &m,
        obs: &obs,
        env: &env,
        fit: &fit,
        sigma: m.sigma,
        instrument: None,
        settings,
        cluster: None,
        frame: FrameShare::Unknown,
        loss: Default::default(),
    };
    let b = budget(&inp).unwrap();
    let e = b.entries.iter().find(|e| e.name == "temperature").unwrap();
    let u = settings.expansion_u(25.0);
    assert!((e.input_u.unwrap().0 - u).abs() < 1e-18);
    let eps = 1e-5;
    let scaled: Vec<Observation> = obs
        .iter()
        .map(|o| {
            let mut s = o.clone();
            (0..3).for_each(|k| s.y[k] *= 1.0 + eps);
            s
        })
        .collect();
    let refit = fit_of(&m, &scaled);
    let g: Vec<f64> = (0..fit.free.len()).map(|c| (refit.identified[c] - fit.identified[c]) / eps).collect();
    let cov = e.covariance.as_ref().unwrap();
    for c in 0..g.len() {
        let want = (g[c] * u).abs();
        let got = cov[(c, c)].sqrt();
        assert!((got - want).abs() <= 1e-3 * want + 1e-12, "{}: {got} against a refit's {want}", fit.names[c]);
    }
    // the correction to 20 °C is the response to -alpha 5 K
    let corr = b.correction_to_20c.unwrap();
    for c in 0..g.len() {
        let want = -g[c] * settings.alpha_per_k * 5.0;
        assert!((corr[c] - want).abs() <= 1e-3 * want.abs() + 1e-12);
    }
}
