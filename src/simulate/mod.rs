//! Simulated calibration sessions: a true machine (the machine file with true
//! parameter values), a laser tracker placed somewhere, noisy point measurements,
//! written exactly as a real session arrives (SA export(s) + axes.csv), plus a truth
//! file beside them.
//!
//! The points are what the tracker sees: the origin O (TCP at the zero pose), the
//! trajectories of the first two prismatic joints moving alone (the base-frame lines),
//! and per pose the tip P and the retracted tip P' = P + r z7 (the spindle retracts
//! along the tool axis, which points into the spindle). Noise is added in the model
//! frame, per base axis, before the tracker transform.

pub mod output;
pub mod sa_writer;
pub mod tracker_writer;

use crate::dataset::Set;
use crate::identify::Observation;
use crate::kinematics::{self, Pose};
use crate::machine::Machine;
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub use sa_writer::{Dialect, LengthUnit, LineEnding, NameFormat, Separator};

/// Where the tracker stands: a point p in the model frame is seen at R p + t.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Placement {
    /// Rotation as angles about x, y, z (deg), applied as Rz Ry Rx.
    pub rotation_deg: [f64; 3],
    /// Translation (mm).
    pub translation_mm: [f64; 3],
}

impl Default for Placement {
    /// An arbitrary, far from axis-aligned placement a few metres away.
    fn default() -> Self {
        Placement { rotation_deg: [3.5, -2.0, 137.0], translation_mm: [1177.6, -1244.9, -2191.0] }
    }
}

impl Placement {
    pub fn rotation(&self) -> Matrix3<f64> {
        let r = self.rotation_deg.map(f64::to_radians);
        *Rotation3::from_euler_angles(r[0], r[1], r[2]).matrix()
    }

    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation() * p + Vector3::from(self.translation_mm)
    }
}

/// The role a simulated point plays in the session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Origin,
    /// Line of the joint with this index.
    Line(usize),
    Tip,
    Retracted,
}

/// One point as the tracker measured it, and the axis values it was taken at.
#[derive(Debug, Clone)]
pub struct SimPoint {
    /// Pose id or point name (`O`, `LX01`, `017`).
    pub id: String,
    pub role: Role,
    /// Group name for the role (`O`, `LX`, `P`, `P'`).
    pub group: String,
    /// Tracker frame, mm.
    pub tracker: Vector3<f64>,
}

/// One row of the axis log.
#[derive(Debug, Clone)]
pub struct AxisRow {
    pub id: String,
    /// Joint values in chain order, mm and deg.
    pub q: Vec<f64>,
    pub retract: Option<f64>,
    pub set: Option<Set>,
}

/// A simulated pose in the model frame (truth, without noise).
#[derive(Debug, Clone)]
pub struct TruePose {
    pub id: String,
    pub set: Set,
    pub q: Vec<f64>,
    pub pose: Pose,
}

#[derive(Debug, Clone)]
pub struct SimSpec {
    /// True values of all parameters (full vector).
    pub truth: Vec<f64>,
    pub placement: Placement,
    /// Point noise (1 sigma) along the base axes x, y, z (mm).
    pub noise_mm: [f64; 3],
    pub retract_mm: f64,
    pub n_identify: usize,
    pub n_verify: usize,
    /// Strokes the poses are drawn from, per joint (default: the machine's `measure`).
    pub strokes: Vec<(f64, f64)>,
    pub line_points: usize,
    pub seed: u64,
    /// Poses given (a plan: id, joint values, identify or not) in place of random
    /// ones; `n_identify` and `n_verify` are then ignored.
    pub given: Vec<(String, Vec<f64>, bool)>,
    /// A standard's test poses measured after the others.
    pub tests: TestRuns,
}

/// Test poses of ISO 9283 or ISO 230-2 (named as [`crate::accuracy::TestPose`]
/// knows them), measured as verify poses after the session's others, and how the
/// machine repeats: each attained position scattered by `repeatability_mm` (1 sigma,
/// every direction), and a linear axis' lost motion on reversal: an ISO 230-2 run
/// approaching down stops `reversal_mm` short of one approaching up, along the axis.
#[derive(Debug, Clone, Default)]
pub struct TestRuns {
    pub poses: Vec<(String, Vec<f64>)>,
    pub repeatability_mm: f64,
    pub reversal_mm: f64,
}

impl SimSpec {
    /// The paper's set-up: `truth` as the true machine, the tracker in its default
    /// placement, point noise 0.03 / 0.07 / 0.05 mm, 150 mm retraction, poses drawn in
    /// the machine's `measure` strokes, 10 points per axis line.
    pub fn paper(machine: &Machine, truth: Vec<f64>, n_identify: usize, n_verify: usize, seed: u64) -> SimSpec {
        SimSpec {
            truth,
            placement: Placement::default(),
            noise_mm: [0.03, 0.07, 0.05],
            retract_mm: 150.0,
            n_identify,
            n_verify,
            strokes: machine.joints.iter().map(|j| j.measure).collect(),
            line_points: 10,
            seed,
            given: Vec::new(),
            tests: Default::default(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Session {
    pub points: Vec<SimPoint>,
    pub axes: Vec<AxisRow>,
    pub poses: Vec<TruePose>,
}

pub use crate::identify::synthetic::{model_frame_observations, random_joints};

fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    let z: f64 = StandardNormal.sample(rng);
    z * sigma
}

/// Simulate a session.
pub fn simulate(machine: &Machine, spec: &SimSpec) -> Session {
    let mut pose_rng = crate::rng::stream(spec.seed, crate::rng::streams::POSES);
    let mut noise_rng = crate::rng::stream(spec.seed, crate::rng::streams::NOISE);
    let nj = machine.joints.len();
    let mut points = Vec::new();
    let mut axes = Vec::new();

    let measure = |p: Vector3<f64>, rng: &mut ChaCha8Rng| -> Vector3<f64> {
        let noisy =
            p + Vector3::new(gauss(rng, spec.noise_mm[0]), gauss(rng, spec.noise_mm[1]), gauss(rng, spec.noise_mm[2]));
        spec.placement.apply(&noisy)
    };
    let chain = kinematics::Chain::new(machine, &spec.truth);
    let tcp = |q: &[f64]| -> (Vector3<f64>, Vector3<f64>) {
        let f = chain.pose(q);
        (Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5]))
    };

    let zero = vec![0.0; nj];
    points.push(SimPoint {
        id: "O".into(),
        role: Role::Origin,
        group: "O".into(),
        tracker: measure(tcp(&zero).0, &mut noise_rng),
    });
    axes.push(AxisRow { id: "O".into(), q: zero.clone(), retract: None, set: None });

    for j in machine.line_joints() {
        let (lo, hi) = spec.strokes[j];
        let group = format!("L{}", machine.joints[j].name);
        let n = spec.line_points.max(2);
        for k in 0..n {
            let mut q = zero.clone();
            q[j] = crate::identify::synthetic::round4(lo + (hi - lo) * k as f64 / (n - 1) as f64);
            let id = format!("{group}{:02}", k + 1);
            points.push(SimPoint {
                id: id.clone(),
                role: Role::Line(j),
                group: group.clone(),
                tracker: measure(tcp(&q).0, &mut noise_rng),
            });
            axes.push(AxisRow { id, q, retract: None, set: None });
        }
    }

    let total = spec.n_identify + spec.n_verify;
    let width = total.to_string().len().max(3);
    let drawn: Vec<(String, Vec<f64>, bool)> = if spec.given.is_empty() {
        random_joints(&spec.strokes, total, &mut pose_rng)
            .into_iter()
            .enumerate()
            .map(|(i, q)| (format!("{:0width$}", i + 1), q, i < spec.n_identify))
            .collect()
    } else {
        spec.given.clone()
    };
    let mut poses = Vec::new();
    for (id, q, identify) in drawn {
        let set = if identify { Set::Identify } else { Set::Verify };
        let (p, z) = tcp(&q);
        let tip = measure(p, &mut noise_rng);
        let retracted = measure(p + z * spec.retract_mm, &mut noise_rng);
        points.push(SimPoint { id: id.clone(), role: Role::Tip, group: "P".into(), tracker: tip });
        points.push(SimPoint { id: id.clone(), role: Role::Retracted, group: "P'".into(), tracker: retracted });
        axes.push(AxisRow { id: id.clone(), q: q.clone(), retract: Some(spec.retract_mm), set: Some(set) });
        poses.push(TruePose { id, set, pose: [p.x, p.y, p.z, z.x, z.y, z.z], q });
    }
    // the test poses last: the other poses' draws are the same with or without them
    let mut repeat_rng = crate::rng::stream(spec.seed, crate::rng::streams::TEST_POSES);
    for (id, q) in &spec.tests.poses {
        let (mut p, z) = tcp(q);
        p += Vector3::from_fn(|_, _| gauss(&mut repeat_rng, spec.tests.repeatability_mm));
        if let Some(crate::accuracy::TestPose::Iso230 { axis, up, .. }) = crate::accuracy::TestPose::parse(id)
            && let Some(j) = machine.joint_index(&axis)
        {
            let sense = if up { 0.5 } else { -0.5 };
            p += kinematics::joint_direction(machine, j) * (sense * spec.tests.reversal_mm);
        }
        let tip = measure(p, &mut noise_rng);
        let retracted = measure(p + z * spec.retract_mm, &mut noise_rng);
        points.push(SimPoint { id: id.clone(), role: Role::Tip, group: "P".into(), tracker: tip });
        points.push(SimPoint { id: id.clone(), role: Role::Retracted, group: "P'".into(), tracker: retracted });
        axes.push(AxisRow { id: id.clone(), q: q.clone(), retract: Some(spec.retract_mm), set: Some(Set::Verify) });
        poses.push(TruePose { id: id.clone(), set: Set::Verify, pose: [p.x, p.y, p.z, z.x, z.y, z.z], q: q.clone() });
    }
    Session { points, axes, poses }
}

/// The measured poses of a simulated session as the model frame sees them when the
/// tracker frame is known exactly (P, and normalize(P' - P)): what `--fit` shows
/// before ingest builds the base frame itself.
pub fn observations_known_frame(session: &Session, placement: &Placement, set: Set) -> Vec<Observation> {
    let r = placement.rotation();
    let t = Vector3::from(placement.translation_mm);
    let back = |p: &Vector3<f64>| r.transpose() * (p - t);
    let find = |id: &str, role: Role| session.points.iter().find(|p| p.id == id && p.role == role);
    session
        .poses
        .iter()
        .filter(|p| p.set == set)
        .filter_map(|tp| {
            let tip = back(&find(&tp.id, Role::Tip)?.tracker);
            let ret = back(&find(&tp.id, Role::Retracted)?.tracker);
            let axis = (ret - tip).normalize();
            Some(Observation {
                q: tp.q.clone(),
                y: [tip.x, tip.y, tip.z, axis.x, axis.y, axis.z],
                std: None,
                rot: None,
                axes: None,
                cov: None,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests;

/// A truth file: the true parameter values (those not named keep their nominal
/// value) and, optionally, the tracker placement.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthFile {
    #[serde(default)]
    pub parameters: std::collections::BTreeMap<String, f64>,
    pub tracker: Option<Placement>,
    /// What a session's own truth.toml records of how it was written (the machine,
    /// the seed, the noise, the retraction, the dialect): read so that it can be given
    /// back to `--truth`, and not used (the command's flags set them).
    #[serde(default, skip_serializing, rename = "machine")]
    _machine: Option<serde::de::IgnoredAny>,
    #[serde(default, skip_serializing, rename = "seed")]
    _seed: Option<serde::de::IgnoredAny>,
    #[serde(default, skip_serializing, rename = "noise_mm")]
    _noise_mm: Option<serde::de::IgnoredAny>,
    #[serde(default, skip_serializing, rename = "retract_mm")]
    _retract_mm: Option<serde::de::IgnoredAny>,
    #[serde(default, skip_serializing, rename = "dialect")]
    _dialect: Option<serde::de::IgnoredAny>,
}

impl TruthFile {
    pub fn parse(text: &str, path: &std::path::Path) -> Result<TruthFile, String> {
        toml::from_str(text).map_err(|e| format!("{}: not a valid truth file: {e}", path.display()))
    }

    pub fn load(path: &std::path::Path) -> Result<TruthFile, String> {
        let text = crate::text::read(path)?;
        TruthFile::parse(&text, path)
    }
}
