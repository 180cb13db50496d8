//! A simulated unattended session: the tracker's time-stamped log and the timed axis
//! log (docs/formats.md, last section). Each measured point is a dwell: the machine
//! arrives, settles (a decaying motion at the start of the dwell), holds, leaves; the
//! tracker samples all the time at its rate, on its own clock (offset from the
//! machine's), and the beam breaks now and then.

use super::{Role, Session};
use crate::machine::Machine;
use crate::time::format_stamp as format_time;
use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use std::fmt::Write;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TrackerLogSpec {
    pub rate_hz: f64,
    pub dwell_s: f64,
    /// Travel between poses (the tracker logs the motion too).
    pub travel_s: f64,
    /// Amplitude (mm) and time constant (s) of the settle motion at each arrival.
    pub settle_mm: f64,
    pub settle_tau_s: f64,
    /// Tracker clock minus machine clock (s).
    pub clock_offset_s: f64,
    /// Share of dwells whose beam breaks (most samples lost).
    pub beam_breaks: f64,
    /// Share of dwells where the machine creeps the whole dwell (never settles).
    pub unsettled: f64,
    /// Noise of one tracker sample (mm) about the point.
    pub sample_noise_mm: f64,
    /// Machine time of the first arrival, ms since the epoch.
    pub start_ms: i64,
    /// Zone of the axis log's stamps (minutes east of UTC); the tracker writes UTC.
    pub axes_zone_min: i64,
}

impl Default for TrackerLogSpec {
    fn default() -> Self {
        TrackerLogSpec {
            rate_hz: 50.0,
            dwell_s: 3.0,
            travel_s: 1.0,
            settle_mm: 0.3,
            settle_tau_s: 0.12,
            clock_offset_s: 0.25,
            beam_breaks: 0.0,
            unsettled: 0.0,
            sample_noise_mm: 0.002,
            start_ms: 1_797_199_200_000, // 2026-12-13T22:00:00Z
            axes_zone_min: 60,
        }
    }
}

/// The dwells that the simulation spoiled, for tests: (point name, why).
pub type Spoiled = Vec<(String, &'static str)>;

/// `tracker.log.csv` and `axes.log.csv` of `session`.
pub fn render(
    machine: &Machine,
    session: &Session,
    spec: &TrackerLogSpec,
    seed: u64,
) -> (Vec<(String, Vec<u8>)>, Spoiled) {
    let mut rng = crate::rng::stream(seed, crate::rng::streams::TRACKER);
    let noise = Normal::new(0.0, spec.sample_noise_mm.max(0.0)).unwrap_or(Normal::new(0.0, 0.0).expect("zero sd"));
    let order = machine.axis_column_order();
    let mut axes = String::from("time,pose,event");
    for &j in &order {
        let jt = &machine.joints[j];
        let _ = write!(axes, ",{}[{}]", jt.name, jt.kind.unit().as_str());
    }
    axes.push('\n');
    let mut log = String::from("time,x[mm],y[mm],z[mm],ux[mm],uy[mm],uz[mm],temp[C],pressure[hPa],humidity[%]\n");
    let dt = 1000.0 / spec.rate_hz;
    let offset_ms = spec.clock_offset_s * 1000.0;
    let mut spoiled = Vec::new();
    let mut t = spec.start_ms as f64;
    let mut last: Option<Vector3<f64>> = None;
    let sample = |log: &mut String, t_machine: f64, p: Vector3<f64>, rng: &mut rand_chacha::ChaCha8Rng| {
        let hours = (t_machine - spec.start_ms as f64) / 3.6e6;
        let temp = 20.0 + 0.4 * (hours * std::f64::consts::TAU / 8.0).sin();
        let _ = writeln!(
            log,
            "{},{:.4},{:.4},{:.4},0.004,0.004,0.006,{:.2},1013.2,41",
            format_time((t_machine + offset_ms).round() as i64, 0),
            p.x + noise.sample(rng),
            p.y + noise.sample(rng),
            p.z + noise.sample(rng),
            temp
        );
    };
    for p in &session.points {
        let name = if p.role == Role::Retracted { format!("{}'", p.id) } else { p.id.clone() };
        let Some(row) = session.axes.iter().find(|r| r.id == p.id) else { continue };
        // travel from the last point, sampled as the tracker follows the SMR
        if let Some(from) = last {
            let steps = (spec.travel_s * spec.rate_hz) as usize;
            for s in 0..steps {
                let f = s as f64 / steps as f64;
                sample(&mut log, t, from + (p.tracker - from) * f, &mut rng);
                t += dt;
            }
        }
        let values: Vec<String> = order.iter().map(|&j| format!("{:.4}", row.q[j])).collect();
        let stamp = |t: f64| format_time(t.round() as i64, spec.axes_zone_min);
        let _ = writeln!(axes, "{},{name},arrive,{}", stamp(t), values.join(","));
        let broken = rng.random::<f64>() < spec.beam_breaks;
        let creeping = !broken && rng.random::<f64>() < spec.unsettled;
        if broken {
            spoiled.push((name.clone(), "beam break"));
        }
        if creeping {
            spoiled.push((name.clone(), "unsettled"));
        }
        let dir =
            Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5).normalize();
        let n = (spec.dwell_s * spec.rate_hz) as usize;
        for s in 0..n {
            let tau = s as f64 / spec.rate_hz;
            // a broken beam logs nothing after the first half second
            if broken && tau > 0.5 {
                t += dt;
                continue;
            }
            let settle = spec.settle_mm * (-tau / spec.settle_tau_s).exp();
            let creep = if creeping { 0.1 * tau } else { 0.0 };
            sample(&mut log, t, p.tracker + dir * (settle + creep), &mut rng);
            t += dt;
        }
        let _ = writeln!(axes, "{},{name},leave,{}", stamp(t), values.join(","));
        last = Some(p.tracker);
    }
    (vec![("tracker.log.csv".into(), log.into_bytes()), ("axes.log.csv".into(), axes.into_bytes())], spoiled)
}
